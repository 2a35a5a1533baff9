// Round trip through STEP (docs/architecture.md §6): the 2CylinderEngine
// glTF imported, its objects exported by OpenCASCADE as STEP parts (one
// shell of planar triangular faces each, named after the object), and
// imported back: the same objects, in the same order, with the same bounds
// within the tessellation error (zero for planar faces) plus both
// quantisations. The smallest objects, up to 3000 triangles: OCCT writes a
// triangle as about 20 STEP entities (~3.4 kB) and reads ~1.5k of them per
// second here, so the whole engine (110k triangles, 376 MB of STEP, minutes
// and 3 GB to read back) is no default test.
#include "cad_test_support.hpp"

#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRepBuilderAPI_MakePolygon.hxx>
#include <BRep_Builder.hxx>
#include <TopoDS_Shell.hxx>

using namespace cad_test;

namespace {

// One object's stored triangles as a shell of planar faces, millimetres
// (OCCT's session unit) from the package's metres.
TopoDS_Shape object_shell(const vgr::Package& pkg, const vgr::ObjectInfo& o, uint64_t& faces) {
  BRep_Builder builder;
  TopoDS_Shell shell;
  builder.MakeShell(shell);
  for (uint32_t c : o.chunks) {
    const vgr::ChunkMesh m = pkg.load_chunk(c);
    auto p = [&](uint32_t i) {
      glm::vec3 w = glm::vec3(o.transform * glm::vec4(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2], 1));
      return gp_Pnt(double(w.x) * 1e3, double(w.y) * 1e3, double(w.z) * 1e3);
    };
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      BRepBuilderAPI_MakePolygon poly(p(m.indices[3 * t]), p(m.indices[3 * t + 1]), p(m.indices[3 * t + 2]), true);
      if (!poly.IsDone()) continue;  // collapsed at OCCT's tolerance
      BRepBuilderAPI_MakeFace face(poly.Wire(), Standard_True);
      if (!face.IsDone()) continue;
      builder.Add(shell, face.Face());
      ++faces;
    }
  }
  return shell;
}

TEST(ImportStepRoundTrip, EngineThroughStepKeepsObjectsAndBounds) {
  TempDir dir("step_roundtrip");
  import({model("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb")}, dir / "engine");
  const vgr::Package engine = vgr::Package::open(dir / "engine");
  const vgr::Manifest& a = engine.manifest();

  std::vector<uint32_t> by_size;
  for (const vgr::ObjectInfo& o : a.objects) by_size.push_back(o.id);
  std::stable_sort(by_size.begin(), by_size.end(),
                   [&](uint32_t x, uint32_t y) { return a.objects[x - 1].triangles < a.objects[y - 1].triangles; });
  std::vector<uint32_t> chosen;
  uint64_t budget = 0;
  for (uint32_t id : by_size)
    if ((budget += a.objects[id - 1].triangles) <= 3000) chosen.push_back(id);
  std::sort(chosen.begin(), chosen.end());  // engine order
  ASSERT_GE(chosen.size(), 10u);

  StepAuthor author;
  TDF_Label root = author.assembly("2CylinderEngine");
  uint64_t faces = 0;
  for (uint32_t id : chosen) {
    const vgr::ObjectInfo& o = a.objects[id - 1];
    author.instance(root, author.part(o.name, object_shell(engine, o, faces)), gp_Trsf());
  }
  author.write(dir / "engine.step", "M");  // written in metres

  ImportOptions keep_axes;  // the engine is +Y up already
  keep_axes.step_up = data_tools::StepUpAxis::Y;
  ImportReport r = data_tools::import_files({dir / "engine.step"}, dir / "back", keep_axes);
  const vgr::Manifest b = vgr::Package::open(dir / "back").manifest();
  EXPECT_EQ(b.source_units, "metre");
  EXPECT_EQ(b.up_axis_conversion, vgr::UpAxisConversion::None);
  EXPECT_EQ(r.source_faces, faces);
  ASSERT_EQ(b.objects.size(), chosen.size());
  const float tol = a.max_error_m + b.max_error_m + b.tessellation_error_m + 1e-5f;
  for (size_t i = 0; i < chosen.size(); ++i) {
    const vgr::ObjectInfo& o = a.objects[chosen[i] - 1];
    EXPECT_EQ(b.objects[i].source.name, o.name) << i;
    EXPECT_EQ(b.objects[i].source.cls.rfind("STEP shell", 0), 0u) << b.objects[i].source.cls;  // shell or shells
    // Planar faces tessellate to the same triangles: the counts match but
    // for the triangles that collapse at OCCT's tolerance.
    EXPECT_NEAR(double(b.objects[i].triangles), double(o.triangles), 0.01 * double(o.triangles) + 2) << o.name;
    expect_box(b.objects[i].bounds, o.bounds.min, o.bounds.max, tol + 1e-6f * glm::length(o.bounds.extent()), o.name);
  }
}

}  // namespace
