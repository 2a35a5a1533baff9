// STEP import (data_tools/src/import_step*.cpp): assemblies authored with
// OpenCASCADE's writer; names, paths, nested instance transforms, units,
// the +Z -> +Y turn, and the gaps between imported objects against the
// authored ones within the stated error (docs/architecture.md §6).
#include "cad_test_support.hpp"

#include <BRepBuilderAPI_MakeVertex.hxx>

using namespace cad_test;

namespace {

// Cell (assembly):
//   BoxA  100 x 200 x 300 mm at the origin
//   BoxB  100 mm cube, 25 mm beyond BoxA in +x
//   Cyl   r 50, h 200 along +Z, 40 mm beyond BoxA in +y
//   Fixture (sub-assembly) twice: at (0, -500, 0) and, turned 90 deg about
//     +Z, at (1000, 0, 0); it holds Peg, a 20 mm cube at (10, 0, 0).
void author_cell(const fs::path& path, const char* unit = "MM", int schema = 4) {
  StepAuthor a;
  TDF_Label cell = a.assembly("Cell");
  a.instance(cell, a.part("BoxA", box(100, 200, 300)), gp_Trsf());
  a.instance(cell, a.part("BoxB", box(100, 100, 100)), translation(125, 0, 0));
  a.instance(cell, a.part("Cyl", cylinder(0, 0, 50, 200)), translation(50, 290, 0));
  TDF_Label fixture = a.assembly("Fixture");
  a.instance(fixture, a.part("Peg", box(20, 20, 20)), translation(10, 0, 0));
  a.instance(cell, fixture, translation(0, -500, 0));
  gp_Trsf turned;
  turned.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), M_PI / 2);
  a.instance(cell, fixture, translation(1000, 0, 0) * turned);
  a.write(path, unit, schema);
}

// Z-up millimetres -> Y-up metres, the importer's convention.
glm::vec3 world(double x, double y, double z) { return glm::vec3(x, z, -y) * 1e-3f; }

TEST(ImportStep, AssemblyTreeNamesTransformsAndGaps) {
  TempDir dir("step_cell");
  author_cell(dir / "cell.step");
  std::vector<std::string> progress;
  ImportReport r = import({dir / "cell.step"}, dir / "pkg", &progress);
  EXPECT_EQ(r.objects, 5u);
  EXPECT_GT(r.source_faces, 0u);
  EXPECT_GT(r.peak_rss_bytes, 0u);
  vgr::Package pkg = vgr::Package::open(dir / "pkg");
  const vgr::Manifest& m = pkg.manifest();
  ASSERT_EQ(m.objects.size(), 5u);
  EXPECT_NO_THROW(data_tools::check_package(dir / "pkg"));

  // Depth-first tree order, names from the products, paths from the tree.
  const std::vector<std::string> names = {"BoxA", "BoxB", "Cyl", "Peg", "Peg"};
  const std::vector<std::string> ids = {"Cell/BoxA", "Cell/BoxB", "Cell/Cyl", "Cell/Fixture/Peg", "Cell/Fixture:2/Peg"};
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(m.objects[i].source.name, names[i]) << i;
    EXPECT_EQ(m.objects[i].source.id, ids[i]) << i;
    EXPECT_EQ(m.objects[i].source.cls, "STEP solid") << i;
  }
  EXPECT_EQ(m.objects[3].source.path, "Cell/Fixture");
  EXPECT_EQ(m.source_format, "STEP AP214");
  EXPECT_EQ(m.source_units, "millimetre");
  EXPECT_EQ(m.up_axis_conversion, vgr::UpAxisConversion::ZUpToYUp);
  const float tol = m.tessellation_error_m + m.max_error_m + 1e-6f;
  EXPECT_FLOAT_EQ(m.tessellation_error_m, 1e-4f);  // --max-error-mm 0.1 (the default)

  // Bounds: planar boxes are exact up to quantisation; nested transforms.
  auto expect_world_box = [&](uint32_t id, glm::dvec3 lo, glm::dvec3 hi) {
    glm::vec3 a = world(lo.x, lo.y, lo.z), b = world(hi.x, hi.y, hi.z);
    expect_box(m.objects[id - 1].bounds, glm::min(a, b), glm::max(a, b), tol, m.objects[id - 1].source.id);
  };
  expect_world_box(1, {0, 0, 0}, {100, 200, 300});
  expect_world_box(2, {125, 0, 0}, {225, 100, 100});
  expect_world_box(3, {0, 240, 0}, {100, 340, 200});
  expect_world_box(4, {10, -500, 0}, {30, -480, 20});
  expect_world_box(5, {980, 10, 0}, {1000, 30, 20});  // (10..30, 0..20) turned 90 deg, then +1000 in x

  // Gaps between the imported objects equal the authored ones.
  EXPECT_NEAR(min_distance(pkg, 1, 2), 0.025, tol);
  EXPECT_NEAR(min_distance(pkg, 1, 3), 0.040, tol);
  EXPECT_NEAR(min_distance(pkg, 4, 1), 0.480, tol);  // Peg ends at y -480, BoxA starts at 0
  bool bar = false;
  for (const std::string& p : progress) bar = bar || p.find("] 100% objects 5/5") != std::string::npos;
  EXPECT_TRUE(bar) << "no final progress bar line";
}

TEST(ImportStep, UnitsFromTheFileAndTheUpAxisOption) {
  TempDir dir("step_units");
  author_cell(dir / "mm.step", "MM");
  author_cell(dir / "m.stp", "M", 5);  // metres, AP242
  import({dir / "mm.step"}, dir / "mm");
  import({dir / "m.stp"}, dir / "m");
  const vgr::Manifest mm = vgr::Package::open(dir / "mm").manifest(), m = vgr::Package::open(dir / "m").manifest();
  EXPECT_EQ(m.source_units, "metre");
  EXPECT_EQ(m.source_format, "STEP AP242");
  ASSERT_EQ(m.objects.size(), mm.objects.size());
  for (size_t i = 0; i < m.objects.size(); ++i)
    expect_box(m.objects[i].bounds, mm.objects[i].bounds.min, mm.objects[i].bounds.max, 2e-4f, m.objects[i].name);

  ImportOptions keep;
  keep.step_up = data_tools::StepUpAxis::Y;
  data_tools::import_files({dir / "mm.step"}, dir / "yup", keep);
  const vgr::Manifest y = vgr::Package::open(dir / "yup").manifest();
  EXPECT_EQ(y.up_axis_conversion, vgr::UpAxisConversion::None);
  expect_box(y.objects[0].bounds, {0, 0, 0}, {0.1f, 0.2f, 0.3f}, 2e-4f, "BoxA, axes kept");
}

TEST(ImportStep, CoarserErrorMeansFewerTrianglesAndIsRecorded) {
  TempDir dir("step_error");
  author_cell(dir / "cell.step");
  ImportOptions coarse;
  coarse.writer.max_error_m = 2e-3f;
  data_tools::import_files({dir / "cell.step"}, dir / "coarse", coarse);
  import({dir / "cell.step"}, dir / "fine");
  const vgr::Manifest c = vgr::Package::open(dir / "coarse").manifest();
  const vgr::Manifest f = vgr::Package::open(dir / "fine").manifest();
  EXPECT_FLOAT_EQ(c.tessellation_error_m, 2e-3f);
  EXPECT_LT(c.objects[2].triangles, f.objects[2].triangles);  // the cylinder
  vgr::Package pkg = vgr::Package::open(dir / "coarse");
  EXPECT_NEAR(min_distance(pkg, 1, 3), 0.040, c.tessellation_error_m + c.max_error_m + 1e-6);
}

// Bad input: a message naming the file and the defect, nothing left behind.
TEST(ImportStep, BadInputIsRejectedWithTheReason) {
  TempDir dir("step_bad");
  author_cell(dir / "cell.step");
  const std::vector<uint8_t> good = read_bytes(dir / "cell.step");
  const std::string text(good.begin(), good.end());

  write_bytes(dir / "truncated.step", std::span(good).first(good.size() / 2));
  expect_rejected(dir / "truncated.step", "truncated");

  std::string ifc = text;
  ifc.replace(ifc.find("FILE_SCHEMA"), ifc.find(";", ifc.find("FILE_SCHEMA")) - ifc.find("FILE_SCHEMA"),
              "FILE_SCHEMA(('IFC4'))");
  write_text(dir / "ifc_schema.step", ifc);
  expect_rejected(dir / "ifc_schema.step", "unsupported schema 'IFC4'");

  write_text(dir / "not_step.stp", "solid x\nendsolid x\n");
  expect_rejected(dir / "not_step.stp", "not an ISO 10303-21");

  // The DATA section cut after the header: nothing to transfer.
  std::string empty = text.substr(0, text.find("DATA;") + 5) + "\nENDSEC;\nEND-ISO-10303-21;\n";
  write_text(dir / "no_data.step", empty);
  expect_rejected(dir / "no_data.step");

  // A part whose shape is a lone vertex: no geometry, named in the message.
  StepAuthor a;
  TDF_Label asm_ = a.assembly("Cell");
  a.instance(asm_, a.part("BoxA", box(10, 10, 10)), gp_Trsf());
  a.instance(asm_, a.part("Marker", BRepBuilderAPI_MakeVertex(gp_Pnt(0, 0, 0)).Shape()), gp_Trsf());
  a.write(dir / "marker.step");
  // (OCCT's writer gives a vertex-only part its own product name.)
  expect_rejected(dir / "marker.step", "no geometry");
  ImportOptions skip;
  skip.skip_empty = true;
  ImportReport r = data_tools::import_files({dir / "marker.step"}, dir / "skipped", skip);
  EXPECT_EQ(r.objects, 1u);
  ASSERT_FALSE(r.notes.empty());
  EXPECT_NE(r.notes[0].find("part 'Cell/"), std::string::npos) << r.notes[0];
}

}  // namespace
