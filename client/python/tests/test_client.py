"""ssdf_client against a real ssdfd: info, render (== the C++ ssdf-client's
files, bit for bit), point queries, the fly-through helper (same cameras as
ssdf-client flythrough), bad input."""
import json
import os
import subprocess

import numpy as np
import pytest

from ssdf_client import Client, SsdfError, path_frames

CAMERA = {"position": [0.65, 2.0, 4.0], "target": [0.65, 0.0, 0.0], "near": 0.05, "far": 100.0,
          "width": 48, "height": 40}


def test_info(server):
    with Client(server.address) as c:
        info = c.scene_info()
    assert [o["name"] for o in info["objects"]] == ["box_a", "box_b"]
    assert info["triangles"] == 24


def test_stats_reports_the_memory_budgets(server, bin_dir):
    """Each budget, what it holds after a render (within it) and its source; the same figures as ssdf-client
    stats prints."""
    with Client(server.address) as c:
        c.render(CAMERA, kernel="grid", radius=0.5)
        st = c.stats()
    mem = st["memory"]
    assert set(mem["budgets"]) == {"gpu", "chunk_cache", "ray_bvh", "clearance_cache"}
    for name, b in mem["budgets"].items():
        assert b["budget_bytes"] > 0 and b["source"], name
        assert b["used_bytes"] <= b["budget_bytes"], name
    assert mem["budgets"]["gpu"]["used_bytes"] > 0
    assert mem["rss_bytes"] > 0 and mem["limit_bytes"] > 0 and mem["limit_source"]
    assert st["json"]["memory"]["budgets"]["chunk_cache"]["budget_bytes"] == mem["budgets"]["chunk_cache"]["budget_bytes"]
    out = subprocess.run([os.path.join(bin_dir, "ssdf-client"), "--server", server.address, "stats"], check=True,
                         capture_output=True, text=True)
    cli = json.loads(out.stdout)["memory"]
    assert {k: v["budget_bytes"] for k, v in cli["budgets"].items()} == \
        {k: v["budget_bytes"] for k, v in mem["budgets"].items()}
    assert "chunk_cache" in out.stderr and "MiB" in out.stderr


def test_render_returns_the_per_pixel_truth(server):
    """Protocol version 2: the visible object, its depth and the witness point per pixel as numpy arrays; the
    witness lies d(x) from the visible point; the error bound is stated for the grid kernel."""
    with Client(server.address) as c:
        assert c.version == 2
        plain = c.render(CAMERA, kernel="grid", radius=0.5)
        r = c.render(CAMERA, kernel="grid", radius=0.5, truth=True, error_bound=True)
    assert plain.visible_id is None and plain.witness is None
    assert r.visible_id.shape == (40, 48) and r.visible_id.dtype == np.uint32
    assert r.depth.shape == (40, 48) and r.witness.shape == (40, 48, 3) and r.error_bound.shape == (40, 48)
    assert r.distance.tobytes() == plain.distance.tobytes()
    finite = np.isfinite(r.distance)
    assert finite.any()
    assert set(np.unique(r.visible_id[finite])) <= {1, 2}
    assert np.all(r.visible_id[finite] != r.nearest_id[finite])
    # p(x) from the pixel ray at the visible depth; |p(x) - witness| = d(x) up to the refinement's rounding.
    pos, tgt = (np.array(CAMERA[k], dtype=np.float64) for k in ("position", "target"))
    up = np.array([0.0, 1.0, 0.0])
    f = (tgt - pos) / np.linalg.norm(tgt - pos)
    s_ = np.cross(f, up) / np.linalg.norm(np.cross(f, up))
    u = np.cross(s_, f)
    t = np.tan(np.radians(60.0) / 2)
    ys, xs = np.nonzero(finite)
    ndc_x = (xs + 0.5) / 48 * 2 - 1
    ndc_y = 1 - (ys + 0.5) / 40 * 2
    dirs = s_[None, :] * (ndc_x * t * 48 / 40)[:, None] + u[None, :] * (ndc_y * t)[:, None] + f[None, :]
    p = pos[None, :] + dirs * r.depth[ys, xs][:, None]
    sep = np.linalg.norm(p - r.witness[ys, xs], axis=1)
    assert np.max(np.abs(sep - r.distance[ys, xs])) < 2e-3
    assert r.error_bound_m > 0 and np.all(r.error_bound[finite] <= r.error_bound_m + 1e-7)
    assert r.stats["error_bound"]["stated"] is True


def test_render_equals_cpp_client(server, bin_dir, tmp_path):
    with Client(server.address) as c:
        r = c.render(CAMERA, kernel="grid", radius=0.5, threshold=0.4)
    assert r.distance.shape == (40, 48) and r.distance.dtype == np.float32
    assert r.nearest_id.dtype == np.uint32
    assert r.color_png[:8] == b"\x89PNG\r\n\x1a\n"
    finite = np.isfinite(r.distance)
    assert finite.any() and np.all(r.distance[finite] < 0.5)
    assert set(np.unique(r.nearest_id[finite])) <= {1, 2}
    assert r.stats["pixels_under_threshold"] == int(np.sum(r.distance[finite] < 0.4))
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps(CAMERA))
    out = tmp_path / "cpp"
    subprocess.run([os.path.join(bin_dir, "ssdf-client"), "--quiet", "--server", server.address, "render",
                    "--camera", str(cam), "--radius", "0.5", "--threshold", "400", "--no-clearance", "--out",
                    str(out)], check=True, stdout=subprocess.DEVNULL)
    assert np.load(out / "distance.npy").tobytes() == r.distance.tobytes()
    assert np.array_equal(np.load(out / "nearest_id.npy"), r.nearest_id)
    r.save(tmp_path / "py")
    assert (tmp_path / "py" / "distance.npy").read_bytes() == (out / "distance.npy").read_bytes()


def test_point_query(server):
    with Client(server.address) as c:
        d, ids, closest = c.point_query([[0.7, 0, 0], [0, 0, 0]])
        assert d[0] == pytest.approx(0.1, abs=1e-4) and ids[0] == 2
        assert closest[0][0] == pytest.approx(0.8, abs=1e-4)
        assert d[1] == pytest.approx(0.5, abs=1e-4) and ids[1] == 1
        d, ids, _ = c.point_query([[0.7, 0, 0]], exclude=2)
        assert d[0] == pytest.approx(0.2, abs=1e-4) and ids[0] == 1


def test_flythrough_helper_matches_cpp_cameras(server, bin_dir, tmp_path):
    path = {"fps": 2, "keyframes": [
        {"t": 0.0, "camera": dict(CAMERA)},
        {"t": 1.0, "camera": dict(CAMERA, position=[1.5, 2.0, 3.0])},
        {"t": 1.5, "camera": dict(CAMERA, position=[2.0, 1.5, 3.0], target=[0.8, 0.0, 0.0])}]}
    pf = tmp_path / "path.json"
    pf.write_text(json.dumps(path))
    frames = path_frames(str(pf))
    assert len(frames) == 4
    out = tmp_path / "cpp_fly"
    subprocess.run([os.path.join(bin_dir, "ssdf-client"), "--quiet", "--server", server.address, "flythrough",
                    "--path", str(pf), "--radius", "0.5", "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
    with Client(server.address) as c:
        results = list(c.flythrough(path, out_dir=str(tmp_path / "py_fly"), radius=0.5))
    assert len(results) == 4
    for k, f in enumerate(frames):
        cpp = json.loads((out / f"frame_{k:05d}" / "frame.json").read_text())["camera"]
        for key in ("position", "target", "up"):
            assert np.allclose(cpp[key], f["camera"][key], atol=1e-4), (k, key, cpp[key], f["camera"][key])
        assert (tmp_path / "py_fly" / f"frame_{k:05d}" / "distance.npy").exists()
    rows = (out / "frames.csv").read_text().splitlines()
    assert rows[0].startswith("frame,ms,min_distance_m") and len(rows) == 5


def test_bad_input(token_server):
    with pytest.raises(SsdfError, match="refused the token \\(wrong token\\)"):
        Client(token_server.address, token="nope")
    with pytest.raises(SsdfError, match="refused the token \\(none given\\)"):
        Client(token_server.address)
    with Client(token_server.address, token="open sesame") as c:
        with pytest.raises(SsdfError, match="InvalidValue"):
            c.render(dict(CAMERA, width=0))
        with pytest.raises(SsdfError, match="UnknownObject"):
            c.render(CAMERA, query=[99])
        assert c.render(dict(CAMERA, width=8, height=8)).distance.shape == (8, 8)  # session still healthy
    with pytest.raises(ValueError, match="camera.target"):
        Client.render(None, {"position": [0, 0, 1]})


def test_unreachable():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(SsdfError, match=f"cannot connect to 127.0.0.1:{port}: connection refused"):
        Client(f"127.0.0.1:{port}")


def test_object_transform_and_time_are_per_session(server):
    """Moving box B 0.1 m towards A in one session: point queries there follow it, another session
    still sees the rest pose, and None puts B back."""
    moved = np.eye(4)
    moved[0, 3] = -0.1
    with Client(server.address) as c, Client(server.address) as other:
        c.set_animation_time(0.5)
        c.set_object_transform(2, moved)
        d, ids, closest = c.point_query([[0.6, 0, 0]], exclude=1)
        assert d[0] == pytest.approx(0.1, abs=1e-4) and ids[0] == 2
        assert closest[0][0] == pytest.approx(0.7, abs=1e-4)
        d, _, _ = other.point_query([[0.6, 0, 0]], exclude=1)
        assert d[0] == pytest.approx(0.2, abs=1e-4)
        rest = other.render(CAMERA, kernel="grid", radius=0.5)
        assert c.render(CAMERA, kernel="grid", radius=0.5).distance.tobytes() != rest.distance.tobytes()
        c.set_object_transform(2, None)
        assert c.render(CAMERA, kernel="grid", radius=0.5).distance.tobytes() == rest.distance.tobytes()
        with pytest.raises(SsdfError, match="affine"):
            bad = np.eye(4)
            bad[3, 0] = 1.0
            c.set_object_transform(2, bad)
        with pytest.raises(SsdfError, match="not in the scene"):
            c.set_object_transform(9, np.eye(4))


def test_path_frames_carry_object_poses():
    frames = path_frames({"fps": 2, "keyframes": [
        {"t": 0.0, "camera": dict(CAMERA), "objects": [{"id": 2, "translation": [0, 0, 0]}]},
        {"t": 1.0, "camera": dict(CAMERA), "objects": [{"id": 2, "translation": [1, 2, 0],
                                                       "rotation": [0.7071067811865476, 0, 0, 0.7071067811865476]}]}]})
    assert len(frames) == 3
    m = frames[1]["objects"][2]
    assert m[0, 3] == pytest.approx(0.5) and m[1, 3] == pytest.approx(1.0)
    assert m[0, 0] == pytest.approx(np.cos(np.pi / 4), abs=1e-6) and m[1, 0] == pytest.approx(np.sin(np.pi / 4), abs=1e-6)
    explicit = path_frames({"frames": [{"camera": dict(CAMERA), "objects": [
        {"id": 3, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 4, 5, 6, 1]}]}, {"camera": dict(CAMERA)}]})
    assert explicit[0]["objects"][3][2, 3] == 6 and explicit[1]["objects"] == {}
    assert not explicit[0]["has_time"]
    with pytest.raises(SsdfError, match="same objects"):
        path_frames({"fps": 1, "keyframes": [{"t": 0, "camera": dict(CAMERA), "objects": [{"id": 2, "translation": [0, 0, 0]}]},
                                              {"t": 1, "camera": dict(CAMERA)}]})


def test_reconnect_replays_the_session_state(bin_dir, scene, tmp_path):
    """reconnect > 0: killing the server mid-session moves the client to the next address of the list with its
    pose and time replayed, so the same render gives the same bytes; without it a lost connection raises."""
    from conftest import Server
    from ssdf_client import ConnectionLost
    a, b = Server(bin_dir, scene), Server(bin_dir, scene)
    try:
        moved = np.eye(4)
        moved[0, 3] = -0.12
        c = Client(f"{a.address},{b.address}", reconnect=3, reconnect_backoff=0.01)
        c.set_animation_time(0.25)
        c.set_object_transform(2, moved)
        before = c.render(CAMERA, kernel="grid", radius=0.5)
        with Client(b.address) as plain:
            assert plain.render(CAMERA, kernel="grid", radius=0.5).distance.tobytes() != before.distance.tobytes()
        a.proc.kill()
        a.proc.wait()
        after = c.render(CAMERA, kernel="grid", radius=0.5)
        assert after.distance.tobytes() == before.distance.tobytes()
        assert np.array_equal(after.nearest_id, before.nearest_id)
        assert c.reconnects == 1 and c.address == b.address
        # The files of a frame are published atomically (no .part left).
        after.save(str(tmp_path / "f"))
        assert sorted(os.listdir(tmp_path / "f")) == ["color.png", "distance.npy", "nearest_id.npy", "stats.json"]
        c.close()
        once = Client(b.address)
        b.proc.kill()
        b.proc.wait()
        with pytest.raises(ConnectionLost, match="lost"):
            once.render(CAMERA, kernel="grid", radius=0.5)
    finally:
        for s in (a, b):
            if s.proc.poll() is None:
                s.proc.kill()
                s.proc.wait()
