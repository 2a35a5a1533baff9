// The source-model fields of the manifest (vgr::ObjectSource, tessellation
// error, units, up-axis conversion; docs/architecture.md §6): written by the
// PackageWriter, parsed back, validated, and absent from older packages.
#include "import_test_support.hpp"

using namespace import_test;

namespace {

// A one-object package with source fields, written through the writer.
vgr::Manifest write_with_sources(const fs::path& out) {
  data_tools::PackageWriter w(out, data_tools::WriterOptions{});
  uint32_t a = w.add_object("wall");
  uint32_t empty = w.add_object("no geometry");
  uint32_t b = w.add_object("column");
  w.add_mesh(a, kCubePos, kCubeIdx);
  w.add_mesh(b, kCubePos, kCubeIdx);
  w.set_source(a, {"2O2Fr$t4X7Zf8NOew3FLOH", "Wall\x01 A", "IfcWall", "Site/Building/Level 1"});
  w.set_source(b, {"Asm/Col:2", "Col", "STEP solid", std::string(5000, 'x')});
  w.set_source(empty, {"gone", "", "", ""});
  w.set_source_model("IFC4", "millimetre", vgr::UpAxisConversion::ZUpToYUp, 0.0002f);
  EXPECT_EQ(w.drop_empty_objects(), std::vector<uint32_t>{empty});
  return w.commit();
}

TEST(ManifestSourceFields, RoundTripThroughWriterAndReader) {
  TempDir dir("source_fields");
  write_with_sources(dir / "pkg");
  const vgr::Manifest m = vgr::Package::open(dir / "pkg").manifest();
  ASSERT_EQ(m.objects.size(), 2u);  // the empty object was dropped, ids renumbered
  EXPECT_EQ(m.objects[1].id, 2u);
  EXPECT_EQ(m.objects[1].name, "column");
  EXPECT_EQ(m.chunks.back().object_id, 2u);
  EXPECT_EQ(m.objects[0].source.id, "2O2Fr$t4X7Zf8NOew3FLOH");
  EXPECT_EQ(m.objects[0].source.name, "Wall  A");  // control character made a space
  EXPECT_EQ(m.objects[0].source.cls, "IfcWall");
  EXPECT_EQ(m.objects[0].source.path, "Site/Building/Level 1");
  EXPECT_EQ(m.objects[1].source.path.size(), 4096u);  // cut to the reader's bound
  EXPECT_EQ(m.source_format, "IFC4");
  EXPECT_EQ(m.source_units, "millimetre");
  EXPECT_EQ(m.up_axis_conversion, vgr::UpAxisConversion::ZUpToYUp);
  EXPECT_FLOAT_EQ(m.tessellation_error_m, 0.0002f);
  EXPECT_NO_THROW(data_tools::check_package(dir / "pkg"));

  json info = json::parse(data_tools::info_json(m));
  EXPECT_EQ(info["objects"][0]["source_id"], "2O2Fr$t4X7Zf8NOew3FLOH");
  EXPECT_EQ(info["objects"][0]["source_class"], "IfcWall");
  EXPECT_EQ(info["up_axis_conversion"], "z_up_to_y_up");
  EXPECT_EQ(info["source_format"], "IFC4");
  const std::string text = data_tools::info_text("pkg", m);
  EXPECT_NE(text.find("+Z up turned to +Y up"), std::string::npos) << text;
  EXPECT_NE(text.find("tessellation 0.2 mm"), std::string::npos) << text;
  EXPECT_NE(text.find("[IfcWall 2O2Fr$t4X7Zf8NOew3FLOH in Site/Building/Level 1]"), std::string::npos) << text;
}

TEST(ManifestSourceFields, OlderPackagesWithoutThemStillParse) {
  TempDir dir("source_fields_old");
  data_tools::PackageWriter w(dir / "pkg", data_tools::WriterOptions{});
  w.add_mesh(w.add_object("cube"), kCubePos, kCubeIdx);
  w.commit();
  const std::string text = vgr::read_text_file(dir / "pkg" / "scene.json");
  for (const char* key : {"source_id", "source_name", "source_class", "source_path", "tessellation_error_m",
                          "source_format", "source_units", "up_axis_conversion"})
    EXPECT_EQ(text.find(key), std::string::npos) << key << " written for a mesh import";
  const vgr::Manifest m = vgr::parse_manifest(text);
  EXPECT_TRUE(m.objects[0].source.empty());
  EXPECT_EQ(m.tessellation_error_m, 0.0f);
  EXPECT_EQ(m.up_axis_conversion, vgr::UpAxisConversion::None);
}

TEST(ManifestSourceFields, InvalidValuesNameTheField) {
  TempDir dir("source_fields_bad");
  write_with_sources(dir / "pkg");
  const json good = json::parse(vgr::read_text_file(dir / "pkg" / "scene.json"));
  auto rejected = [&](const std::function<void(json&)>& edit, const std::string& field) {
    json doc = good;
    edit(doc);
    try {
      vgr::parse_manifest(doc.dump(), "scene.json");
      ADD_FAILURE() << "accepted a bad " << field;
    } catch (const vgr::PackageError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  rejected([](json& d) { d["objects"][0]["source_id"] = 5; }, "objects[0].source_id");
  rejected([](json& d) { d["objects"][0]["source_name"] = "a\nb"; }, "objects[0].source_name");
  rejected([](json& d) { d["objects"][1]["source_path"] = std::string(5000, 'y'); }, "objects[1].source_path");
  rejected([](json& d) { d["tessellation_error_m"] = -1; }, "tessellation_error_m");
  rejected([](json& d) { d["up_axis_conversion"] = "x_up"; }, "up_axis_conversion");
  rejected([](json& d) { d["source_units"] = json::array(); }, "source_units");
}

}  // namespace
