"""IFC -> triangle stream for `ssdf-data import model.ifc` (docs/architecture.md §6).

Run by the C++ importer (data_tools/src/import_ifc.cpp), which embeds this
file at build time and starts it with the project's virtual environment
(scripts/install-deps.sh installs ifcopenshell there):

    python3 -c <this file> MODEL.ifc LINEAR_DEFLECTION_M ANGULAR_DEFLECTION_RAD THREADS

It opens the model with IfcOpenShell, runs its geometry iterator in world
coordinates (metres: the iterator applies the file's length unit) and writes
one record per product to stdout, as it goes, so neither side ever holds the
whole tessellated model:

    record  = uint32 LE n, n bytes of JSON header, payload
    header  {"type":"header","schema","units","unit_scale","products":N}
    declare {"type":"declare","step_id","guid","name","class","path"}, N of
             them: every product with a body representation, in file order
             (the object ids; the iterator runs on several threads and
             delivers in no fixed order)
    product {"type":"product","step_id","guid","name","class","path",
             "verts":V,"tris":T} + V*3 float32 LE + T*3 uint32 LE
    end     {"type":"end","products":count of product records}

A declared product without a product record has no geometry (the importer
names it).

Coordinates stay as IFC has them (+Z up); the importer turns them +Y up.
A fatal error prints one line "ifc_export: <reason>" on stderr and exits 3.
"""
import json
import re
import struct
import sys


def fail(message):
    sys.stderr.write("ifc_export: " + " ".join(str(message).split()) + "\n")
    sys.exit(3)


try:
    import numpy as np
    import ifcopenshell
    import ifcopenshell.geom
    import ifcopenshell.util.element
    import ifcopenshell.util.unit
except Exception as e:  # noqa: BLE001 - any import problem means "not installed"
    fail("cannot import ifcopenshell (%s); run scripts/install-deps.sh" % e)

# Products that are never objects: voids, spaces and annotations have
# representations but no material (the iterator skips them too).
NOT_SOLID = ("IfcOpeningElement", "IfcSpace", "IfcVirtualElement", "IfcAnnotation", "IfcGrid",
             "IfcFeatureElementSubtraction")

out = sys.stdout.buffer


def emit(header, *payload):
    data = json.dumps(header, ensure_ascii=False, separators=(",", ":")).encode("utf-8")
    out.write(struct.pack("<I", len(data)))
    out.write(data)
    for p in payload:
        out.write(p)


def spatial_path(product, cache):
    """Site/Building/Storey names of the product's container chain."""
    container = ifcopenshell.util.element.get_container(product)
    if container is None:
        parent = ifcopenshell.util.element.get_aggregate(product)  # a part of an assembly
        container = ifcopenshell.util.element.get_container(parent) if parent is not None else None
    if container is None:
        return ""
    key = container.id()
    if key not in cache:
        names = []
        node = container
        while node is not None and not node.is_a("IfcProject") and len(names) < 32:
            names.append(node.Name or node.is_a())
            node = ifcopenshell.util.element.get_aggregate(node)
        cache[key] = "/".join(n.replace("/", "|") for n in reversed(names))
    return cache[key]


def check_complete(path, model):
    """IfcOpenShell stops parsing at a malformed entity and keeps what it got
    before it, silently: compare with the entities the file declares."""
    declared = []
    entity = re.compile(rb"^\s*#(\d+)\s*=")
    with open(path, "rb") as f:
        for line in f:
            m = entity.match(line)
            if m:
                declared.append(int(m.group(1)))
    loaded = sum(1 for _ in model)
    if loaded >= len(declared):
        return
    first = None
    for i in declared:
        try:
            model.by_id(i)
        except RuntimeError:
            first = i
            break
    log = [ln for ln in (ifcopenshell.get_log() or "").splitlines() if "error" in ln.lower()]
    why = (": " + re.sub(r"^\[error\]\s*(\[\w+\]\s*)?\[[^]]*\]\s*", "", log[0])[:160]) if log else ""
    fail("%s: parsing stopped at entity #%s, the defect is there or just before it (IfcOpenShell read %d of %d "
         "entities)%s"
         % (path, first if first is not None else "?", loaded, len(declared), why))


def has_body(product):
    rep = getattr(product, "Representation", None)
    if rep is None:
        return False
    for r in rep.Representations or ():
        ctx = r.ContextOfItems
        if (r.RepresentationIdentifier or "") == "Body" or (ctx is not None and ctx.ContextType == "Model"
                                                             and (r.RepresentationIdentifier or "") not in
                                                             ("Axis", "FootPrint", "Box", "Annotation", "Profile")):
            return True
    return False


def main():
    if len(sys.argv) != 5:
        fail("usage: ifc_export.py MODEL.ifc LINEAR_DEFLECTION_M ANGULAR_DEFLECTION_RAD THREADS")
    path, linear, angular, threads = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    try:
        model = ifcopenshell.open(path)
    except Exception as e:  # noqa: BLE001 - IfcOpenShell raises several types
        fail("%s: IfcOpenShell cannot read it: %s" % (path, e))
    check_complete(path, model)
    schema = model.schema_identifier if hasattr(model, "schema_identifier") else model.schema
    unit = ifcopenshell.util.unit.get_project_unit(model, "LENGTHUNIT")
    try:
        scale = ifcopenshell.util.unit.calculate_unit_scale(model)
    except Exception:  # noqa: BLE001 - a file without units is metres by IFC's default
        scale = 1.0
    units = "metre"
    if unit is not None:
        prefix = getattr(unit, "Prefix", None)
        units = ((prefix.lower() if prefix else "") + (getattr(unit, "Name", None) or "unit").lower()) \
            if unit.is_a("IfcSIUnit") else (getattr(unit, "Name", None) or "unit").lower()
    expected = sorted((p for p in model.by_type("IfcProduct") if not any(p.is_a(c) for c in NOT_SOLID) and has_body(p)),
                      key=lambda p: p.id())
    emit({"type": "header", "schema": schema, "units": units, "unit_scale": scale, "products": len(expected)})
    paths = {}

    def describe(product):
        return {"step_id": product.id(), "guid": product.GlobalId, "name": product.Name or "",
                "class": product.is_a(), "path": spatial_path(product, paths)}

    for product in expected:
        emit(dict(describe(product), type="declare"))

    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    settings.set("weld-vertices", True)
    settings.set("mesher-linear-deflection", linear)
    settings.set("mesher-angular-deflection", angular)
    count = 0
    it = ifcopenshell.geom.iterator(settings, model, max(1, threads))
    if it.initialize():
        while True:
            shape = it.get()
            product = model.by_id(shape.id)
            verts = np.asarray(shape.geometry.verts, dtype="<f4")
            faces = np.asarray(shape.geometry.faces, dtype="<u4")
            if faces.size:
                emit(dict(describe(product), type="product", verts=verts.size // 3, tris=faces.size // 3),
                     verts.tobytes(), faces.tobytes())
                count += 1
            if not it.next():
                break
    emit({"type": "end", "products": count})
    out.flush()


if __name__ == "__main__":
    try:
        main()
    except BrokenPipeError:
        sys.exit(3)  # the importer stopped reading (it failed first and says why)
    except SystemExit:
        raise
    except Exception as e:  # noqa: BLE001 - one line, not a traceback
        fail("%s: %s" % (type(e).__name__, e))
