#!/usr/bin/env python3
"""Reads a BCF zip written by `ssdf-client clearance --bcf` with an
independent reader, IfcOpenShell's BCF-XML handler (PyPI bcf-client, import
name bcf), and checks it field by field against the clearance.json written
beside it.

usage: check_bcf.py FILE.bcfzip clearance.json VERSION   (VERSION 2.1 or 3.0)
Exit 0 and "OK ..." when every check holds; 1 with the failed check.
"""
import io
import json
import math
import sys
import zipfile

from bcf import bcfxml


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def to_bcf(v):  # the scene's +Y up frame -> BCF's +Z up frame
    return (v[0], -v[2], v[1])


def main():
    path, report_path, version = sys.argv[1], sys.argv[2], sys.argv[3]
    report = json.load(open(report_path))
    pairs = [p for p in report["pairs"] if p["status"] != "resolved"]
    groups = report["groups"]
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        check("bcf.version" in names, "no bcf.version in " + str(names))
        snapshots = {n: z.read(n) for n in names if n.endswith("snapshot.png")}
    doc = bcfxml.load(path)
    check(doc is not None, "bcfxml.load returned nothing")
    check(doc.version.version_id == version, "version %s, expected %s" % (doc.version.version_id, version))
    topics = doc.topics
    check(len(topics) == len(groups), "%d topics for %d groups" % (len(topics), len(groups)))
    seen_pairs = 0
    for guid, handler in topics.items():
        t = handler.markup.topic
        check(t.guid == guid, "topic folder %s holds topic %s" % (guid, t.guid))
        check(t.title, "topic %s has no title" % guid)
        check(t.topic_status in ("Open", "Active", "Closed"), "status %r" % t.topic_status)
        check(t.creation_author == "ssdf-client", "author %r" % t.creation_author)
        check(t.creation_date is not None, "no creation date")
        labels = list(t.labels.label) if version == "3.0" else list(t.labels)
        check("clearance" in labels, "labels %r" % labels)
        # The group of this topic: its name opens the title.
        group = [g for g in groups if t.title.startswith(g["name"] + ": ")]
        check(len(group) == 1, "title %r names no group of the report" % t.title)
        group = group[0]
        check(t.title == "%s: %.4g mm (%s)" % (group["name"], group["min_distance_m"] * 1000,
                                                "%d pairs" % group["pairs"] if group["pairs"] > 1
                                                else [p for p in pairs if p["group"] == group["id"]][0]["kind"]),
              "title %r does not give the group's names and distance" % t.title)
        members = [p for p in pairs if p["group"] == group["id"]]
        seen_pairs += len(members)
        vp = handler.viewpoints
        check(len(vp) == 1, "topic %s: %d viewpoints" % (guid, len(vp)))
        vh = list(vp.values())[0]
        vi = vh.visualization_info
        cam = vi.perspective_camera
        check(cam is not None, "no perspective camera")
        pos = (cam.camera_view_point.x, cam.camera_view_point.y, cam.camera_view_point.z)
        d = (cam.camera_direction.x, cam.camera_direction.y, cam.camera_direction.z)
        check(abs(math.sqrt(sum(c * c for c in d)) - 1.0) < 1e-3, "camera direction not unit: %r" % (d,))
        check(0 < cam.field_of_view < 180, "field of view %r" % cam.field_of_view)
        if version == "3.0":
            check(cam.aspect_ratio > 0, "aspect ratio %r" % cam.aspect_ratio)
        # It looks at the closest finding's witness segment: the midpoint
        # lies on the view axis.
        rep = min(members, key=lambda p: p["distance_m"])
        mid = to_bcf([(a + b) / 2 for a, b in zip(rep["witness_a"], rep["witness_b"])])
        to_mid = [m - p for m, p in zip(mid, pos)]
        along = sum(a * b for a, b in zip(to_mid, d))
        off = math.sqrt(max(0.0, sum(c * c for c in to_mid) - along * along))
        check(along > 0 and off < 1e-3 * max(1.0, along), "camera does not look at the witness midpoint")
        # Components: the pair's objects by name, from this tool.
        comps = vi.components.selection.component
        tool_ids = sorted(c.authoring_tool_id for c in comps)
        names_expected = sorted({n for p in members for n in p["object_names"]})
        check(tool_ids == names_expected, "components %r, expected %r" % (tool_ids, names_expected))
        check(all(c.originating_system == "ssdf" for c in comps), "originating system")
        # Lines: the witness segments in the BCF frame.
        lines = vi.lines.line
        check(len(lines) == len(members), "%d lines for %d pairs" % (len(lines), len(members)))
        for line, p in zip(lines, sorted(members, key=lambda p: (p["distance_m"], p["objects"]))):
            s = (line.start_point.x, line.start_point.y, line.start_point.z)
            e = (line.end_point.x, line.end_point.y, line.end_point.z)
            for got, want in ((s, to_bcf(p["witness_a"])), (e, to_bcf(p["witness_b"]))):
                check(all(abs(g - w) < 1e-5 for g, w in zip(got, want)), "line %r vs witness %r" % (got, want))
        # The snapshot, as the reader found it through the markup: a PNG.
        snap = vh.snapshot
        check(snap is not None and snap[:8] == b"\x89PNG\r\n\x1a\n", "topic %s: no PNG snapshot" % guid)
        check(snap == snapshots.get(guid + "/snapshot.png"), "snapshot is not the topic's snapshot.png")
    check(seen_pairs == len(pairs), "%d of %d pairs in topics" % (seen_pairs, len(pairs)))
    print("OK %d topics, %d pairs, BCF %s" % (len(topics), seen_pairs, version))


main()
