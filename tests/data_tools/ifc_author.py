"""Authors IFC models with ifcopenshell.api for the IFC importer's tests and
benchmark (tests/data_tools/test_import_ifc.cpp, bench/bench_import_cad.cpp).

    ifc_author.py OUT.ifc [--schema IFC4|IFC2X3] [--units mm|m] [--broken]
    ifc_author.py OUT.ifc --grid N      # N x N pipe segments (the benchmark)

The test scene (IFC is +Z up; metres below whatever the file's unit):
    Site / Hall 1 / Level 0:
      W1  IfcWall          x 0..4, y 0..0.2, z 0..3
      C1  IfcColumn        0.3 x 0.3, centre (1.0, 0.85), z 0..3   -> 0.5 m from W1
      C2  IfcColumn        0.3 x 0.3, centre (1.55, 0.85), z 0..3  -> 0.25 m from C1
    Site / Hall 1 / Level 1:
      P1..P3 IfcPipeSegment  (IfcFlowSegment in IFC2X3) r 0.05, along +x at y 2, z 1: x 0..1, 1.02..2.02,
                             2.04..3.04                          -> 0.02 m apart
    --broken adds "Broken", an IfcWall whose body is an extrusion of depth 0.
"""
import argparse
import sys

import numpy as np
import ifcopenshell
import ifcopenshell.api

run = ifcopenshell.api.run


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--schema", default="IFC4")
    ap.add_argument("--units", default="mm", choices=["mm", "m"])
    ap.add_argument("--broken", action="store_true")
    ap.add_argument("--grid", type=int, default=0)
    a = ap.parse_args()

    f = ifcopenshell.file(schema=a.schema)
    if a.schema == "IFC2X3":  # owner history is mandatory there
        import ifcopenshell.api.owner.settings as owner
        org = run("owner.add_organisation", f)
        user = run("owner.add_person_and_organisation", f, person=run("owner.add_person", f), organisation=org)
        app = run("owner.add_application", f)
        owner.get_user = lambda _f: user
        owner.get_application = lambda _f: app
    project = run("root.create_entity", f, ifc_class="IfcProject", name="Test project")
    unit = run("unit.add_si_unit", f, unit_type="LENGTHUNIT", prefix="MILLI" if a.units == "mm" else None)
    run("unit.assign_unit", f, units=[unit])
    scale = 1e-3 if a.units == "mm" else 1.0
    L = lambda metres: metres / scale  # noqa: E731 - values given to raw entities are in file units
    model = run("context.add_context", f, context_type="Model")
    body = run("context.add_context", f, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW",
               parent=model)
    site = run("root.create_entity", f, ifc_class="IfcSite", name="Site")
    hall = run("root.create_entity", f, ifc_class="IfcBuilding", name="Hall 1")
    level0 = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="Level 0")
    level1 = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="Level 1")
    run("aggregate.assign_object", f, relating_object=project, products=[site])
    run("aggregate.assign_object", f, relating_object=site, products=[hall])
    run("aggregate.assign_object", f, relating_object=hall, products=[level0, level1])

    def place(product, storey, matrix):
        run("geometry.edit_object_placement", f, product=product, matrix=matrix)  # SI metres
        run("spatial.assign_container", f, relating_structure=storey, products=[product])

    def extruded(ifc_class, name, profile, depth_m, matrix, storey):
        p = run("root.create_entity", f, ifc_class=ifc_class, name=name)
        rep = run("geometry.add_profile_representation", f, context=body, profile=profile, depth=depth_m)
        run("geometry.assign_representation", f, product=p, representation=rep)
        place(p, storey, matrix)
        return p

    def at(x, y, z, along_x=False):
        m = np.eye(4)
        if along_x:  # local +Z (the extrusion) along world +X
            m[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
        m[:3, 3] = [x, y, z]
        return m

    def origin2d():  # mandatory in IFC2X3 profiles
        return f.create_entity("IfcAxis2Placement2D", Location=f.create_entity("IfcCartesianPoint", Coordinates=(0.0, 0.0)))

    pipe = "IfcFlowSegment" if a.schema == "IFC2X3" else "IfcPipeSegment"  # IFC2X3 has no pipe class
    circle = lambda r: f.create_entity("IfcCircleProfileDef", ProfileType="AREA", Position=origin2d(), Radius=L(r))  # noqa: E731
    if a.grid:
        # The benchmark: a hall of vertical pipe segments, 1 m apart.
        for i in range(a.grid):
            for j in range(a.grid):
                extruded(pipe, "pipe %d-%d" % (i, j), circle(0.05), 3.0, at(i, j, 0), level0)
    else:
        wall = run("root.create_entity", f, ifc_class="IfcWall", name="W1")
        rep = run("geometry.add_wall_representation", f, context=body, length=4.0, height=3.0, thickness=0.2)
        run("geometry.assign_representation", f, product=wall, representation=rep)
        place(wall, level0, at(0, 0, 0))
        square = lambda: f.create_entity("IfcRectangleProfileDef", ProfileType="AREA", Position=origin2d(),
                                        XDim=L(0.3), YDim=L(0.3))  # noqa
        extruded("IfcColumn", "C1", square(), 3.0, at(1.0, 0.85, 0), level0)
        extruded("IfcColumn", "C2", square(), 3.0, at(1.55, 0.85, 0), level0)
        for k, x in enumerate([0.0, 1.02, 2.04]):
            extruded(pipe, "P%d" % (k + 1), circle(0.05), 1.0, at(x, 2.0, 1.0, along_x=True), level1)
        if a.broken:
            broken = run("root.create_entity", f, ifc_class="IfcWall", name="Broken")
            solid = f.create_entity("IfcExtrudedAreaSolid", SweptArea=square(),
                                    ExtrudedDirection=f.create_entity("IfcDirection", DirectionRatios=(0.0, 0.0, 1.0)),
                                    Depth=0.0)
            shape = f.create_entity("IfcShapeRepresentation", ContextOfItems=body, RepresentationIdentifier="Body",
                                    RepresentationType="SweptSolid", Items=[solid])
            broken.Representation = f.create_entity("IfcProductDefinitionShape", Representations=[shape])
            place(broken, level0, at(3.0, 3.0, 0))
    f.write(a.out)


if __name__ == "__main__":
    sys.exit(main())
