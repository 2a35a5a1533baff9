// IFC import (data_tools/src/import_ifc.cpp + data_tools/python/ifc_export.py):
// models authored with ifcopenshell.api (tests/data_tools/ifc_author.py):
// walls, columns, a pipe run; names, GlobalIds, classes, the spatial
// hierarchy, units, +Z -> +Y, the gaps between imported objects against the
// authored ones, and bad input. Needs the project's virtual environment
// (scripts/install-deps.sh makes it; CI runs that script): without it these
// tests fail, loudly, rather than pass.
#include "cad_test_support.hpp"

using namespace cad_test;

namespace {

void author_ifc(const fs::path& out, const std::string& args = "") {
  const std::string python = venv_python();
  ASSERT_TRUE(fs::exists(python)) << python << " missing: run scripts/install-deps.sh (it makes the virtual "
                                              "environment with ifcopenshell)";
  const std::string cmd = python + " " + SSDF_SOURCE_DIR + "/tests/data_tools/ifc_author.py " + out.string() + " " +
                          args + " </dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

// IFC metres, +Z up -> the package's +Y up.
glm::vec3 world(float x, float y, float z) { return {x, z, -y}; }

void expect_world_box(const vgr::ObjectInfo& o, glm::vec3 lo, glm::vec3 hi, float tol) {
  glm::vec3 a = world(lo.x, lo.y, lo.z), b = world(hi.x, hi.y, hi.z);
  expect_box(o.bounds, glm::min(a, b), glm::max(a, b), tol, o.name);
}

TEST(ImportIfc, ProductsHierarchyUnitsAndGaps) {
  TempDir dir("ifc_scene");
  author_ifc(dir / "scene.ifc");
  std::vector<std::string> progress;
  ImportReport r = import({dir / "scene.ifc"}, dir / "pkg", &progress);
  EXPECT_EQ(r.objects, 6u);
  EXPECT_EQ(r.source_faces, 6u);
  EXPECT_GT(r.helper_peak_rss_bytes, 0u);
  vgr::Package pkg = vgr::Package::open(dir / "pkg");
  const vgr::Manifest& m = pkg.manifest();
  ASSERT_EQ(m.objects.size(), 6u);
  EXPECT_NO_THROW(data_tools::check_package(dir / "pkg"));
  EXPECT_EQ(m.source_format, "IFC4");
  EXPECT_EQ(m.source_units, "millimetre");
  EXPECT_EQ(m.up_axis_conversion, vgr::UpAxisConversion::ZUpToYUp);
  EXPECT_FLOAT_EQ(m.tessellation_error_m, 1e-4f);

  const std::vector<std::string> names = {"W1", "C1", "C2", "P1", "P2", "P3"};
  const std::vector<std::string> classes = {"IfcWall", "IfcColumn", "IfcColumn", "IfcPipeSegment", "IfcPipeSegment",
                                            "IfcPipeSegment"};
  for (size_t i = 0; i < 6; ++i) {
    const vgr::ObjectInfo& o = m.objects[i];
    EXPECT_EQ(o.source.name, names[i]);
    EXPECT_EQ(o.source.cls, classes[i]);
    EXPECT_EQ(o.source.id.size(), 22u) << "an IFC GlobalId has 22 characters: " << o.source.id;
    EXPECT_EQ(o.name, names[i] + " [" + o.source.id + "]");
    EXPECT_EQ(o.source.path, i < 3 ? "Site/Hall 1/Level 0" : "Site/Hall 1/Level 1");
  }
  const float tol = m.tessellation_error_m + m.max_error_m + 1e-6f;
  expect_world_box(m.objects[0], {0, 0, 0}, {4, 0.2f, 3}, tol);
  expect_world_box(m.objects[1], {0.85f, 0.7f, 0}, {1.15f, 1.0f, 3}, tol);
  expect_world_box(m.objects[3], {0, 1.95f, 0.95f}, {1, 2.05f, 1.05f}, tol);
  EXPECT_NEAR(min_distance(pkg, 1, 2), 0.5, tol);   // wall - column
  EXPECT_NEAR(min_distance(pkg, 2, 3), 0.25, tol);  // column - column
  EXPECT_NEAR(min_distance(pkg, 4, 5), 0.02, tol);  // pipe run: end caps 20 mm apart
  EXPECT_NEAR(min_distance(pkg, 5, 6), 0.02, tol);
  EXPECT_NEAR(min_distance(pkg, 1, 4), 1.75, tol);  // wall face y 0.2 to the pipe's side at y 1.95
  bool bar = false;
  for (const std::string& p : progress) bar = bar || p.find("] 100% products 6/6") != std::string::npos;
  EXPECT_TRUE(bar) << "no final progress bar line";

  json info = json::parse(data_tools::info_json(m));
  EXPECT_EQ(info["objects"][0]["source_id"], m.objects[0].source.id);
  EXPECT_EQ(info["objects"][0]["source_class"], "IfcWall");
}

TEST(ImportIfc, Ifc2x3InMetresGivesTheSameGeometry) {
  TempDir dir("ifc_2x3");
  author_ifc(dir / "mm.ifc");
  author_ifc(dir / "m.ifc", "--schema IFC2X3 --units m");
  import({dir / "mm.ifc"}, dir / "mm");
  import({dir / "m.ifc"}, dir / "m");
  const vgr::Manifest a = vgr::Package::open(dir / "mm").manifest(), b = vgr::Package::open(dir / "m").manifest();
  EXPECT_EQ(b.source_format, "IFC2X3");
  EXPECT_EQ(b.source_units, "metre");
  EXPECT_EQ(b.objects[3].source.cls, "IfcFlowSegment");
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i)
    expect_box(b.objects[i].bounds, a.objects[i].bounds.min, a.objects[i].bounds.max, 3e-4f, b.objects[i].name);
}

TEST(ImportIfc, BadInputIsRejectedWithTheReason) {
  TempDir dir("ifc_bad");
  author_ifc(dir / "broken.ifc", "--broken");
  // A product whose body yields no geometry: named, or left out on request.
  std::string msg = expect_rejected(dir / "broken.ifc", "IfcWall 'Broken'");
  EXPECT_NE(msg.find("no geometry"), std::string::npos) << msg;
  ImportOptions skip;
  skip.skip_empty = true;
  ImportReport r = data_tools::import_files({dir / "broken.ifc"}, dir / "skipped", skip);
  EXPECT_EQ(r.objects, 6u);
  ASSERT_EQ(r.notes.size(), 1u);
  EXPECT_NE(r.notes[0].find("'Broken'"), std::string::npos) << r.notes[0];
  fs::remove_all(dir / "skipped");

  author_ifc(dir / "good.ifc");
  const std::vector<uint8_t> good = read_bytes(dir / "good.ifc");
  const std::string text(good.begin(), good.end());
  write_bytes(dir / "truncated.ifc", std::span(good).first(good.size() * 2 / 3));
  expect_rejected(dir / "truncated.ifc", "truncated");

  // A malformed entity: IfcOpenShell would keep the entities before it only.
  std::string bad = text;
  const size_t col = bad.find("=IFCCOLUMN(");
  ASSERT_NE(col, std::string::npos);
  bad.replace(col, 11, "=IFCCOLUMN((((");
  write_text(dir / "malformed.ifc", bad);
  msg = expect_rejected(dir / "malformed.ifc", "parsing stopped at entity #");

  std::string step = text;
  step.replace(step.find("'IFC4'"), 6, "'AUTOMOTIVE_DESIGN'");
  write_text(dir / "step_schema.ifc", step);
  expect_rejected(dir / "step_schema.ifc", "unsupported schema 'AUTOMOTIVE_DESIGN'");

  // No interpreter: the reason says how to get one.
  TempDir out("ifc_no_python");
  ImportOptions nopy;
  nopy.ifc_python = "/nonexistent/python3";
  try {
    data_tools::import_files({dir / "good.ifc"}, out / "pkg", nopy);
    ADD_FAILURE() << "imported without an interpreter";
  } catch (const ImportError& e) {
    EXPECT_NE(std::string(e.what()).find("install-deps.sh"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(out.entries().empty());
}

}  // namespace
