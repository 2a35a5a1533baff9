// OBJ, PLY and STL import (docs/architecture.md §6, §9): OBJ groups and face
// forms, the same model agreeing across formats, the assimp models, PLY in
// ASCII and both binary byte orders.
#include "import_test_support.hpp"

using namespace import_test;

namespace {

// ---- [SECTION] obj/ply/stl -------------------------------------------------

TEST(ImportObj, GroupsBecomeObjectsInOrder) {
  TempDir dir("groups");
  // regr_3429812.obj: g rectangle (a quad), g triangle1, g triangle2.
  const ImportReport r = import({model("OBJ/regr_3429812.obj")}, dir / "a");
  EXPECT_EQ(r.objects, 3u);
  vgr::Package pkg = vgr::Package::open(dir / "a");
  const auto& o = pkg.manifest().objects;
  ASSERT_EQ(o.size(), 3u);
  EXPECT_EQ(o[0].name, "rectangle");
  EXPECT_EQ(o[0].triangles, 2u);  // fan-triangulated quad
  EXPECT_EQ(o[1].name, "triangle1");
  EXPECT_EQ(o[2].name, "triangle2");
  EXPECT_EQ(o[0].id, 1u);
  EXPECT_EQ(o[2].id, 3u);

  // spider.obj: one object per distinct `g` name that has faces, counted here
  // from the file itself.
  std::ifstream in(model("OBJ/spider.obj"));
  std::vector<std::string> names;
  std::string line, current;
  bool counted = false;
  while (std::getline(in, line)) {
    if (line.rfind("g ", 0) == 0) {
      current = line.substr(2);
      while (!current.empty() && std::isspace(static_cast<unsigned char>(current.back()))) current.pop_back();
      counted = std::find(names.begin(), names.end(), current) != names.end();
    } else if (line.rfind("f ", 0) == 0 && !counted) {
      names.push_back(current);
      counted = true;
    }
  }
  const ImportReport s = import({model("OBJ/spider.obj")}, dir / "spider");
  EXPECT_EQ(s.objects, names.size());
  EXPECT_GT(names.size(), 10u);
  vgr::Package sp = vgr::Package::open(dir / "spider");
  for (size_t i = 0; i < names.size() && i < sp.manifest().objects.size(); ++i)
    EXPECT_EQ(sp.manifest().objects[i].name, names[i]);

  // No groups: one object named after the file.
  const ImportReport b = import({model("OBJ/box.obj")}, dir / "box");
  EXPECT_EQ(b.objects, 1u);  // box.obj has `o 1`
  write_text(dir / "plain.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -2 -1\n");
  const ImportReport p = import({dir / "plain.obj"}, dir / "plain");
  EXPECT_EQ(p.objects, 1u);
  EXPECT_EQ(p.triangles_in, 3u);
  EXPECT_EQ(vgr::Package::open(dir / "plain").manifest().objects[0].name, "plain");
}

TEST(ImportObj, FaceFormsNegativeIndicesContinuationsAndSkippedLines) {
  TempDir dir("forms");
  write_text(dir / "f.obj",
             "# all four reference forms\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
             "o first\nf 1/1 2/1 3/1\nf 1//1 3//1 4//1\n"
             "g second\nf -4/1/1 -3/1/1 \\\n  -2/1/1\nl 1 2\np 3\n"
             "g first\nf 1 2 4\n");
  const ImportReport r = import({dir / "f.obj"}, dir / "pkg");
  EXPECT_EQ(r.objects, 2u);  // "first" collects its later faces too
  EXPECT_EQ(r.triangles_in, 4u);
  EXPECT_EQ(r.skipped_primitives, 2u);
  vgr::Package pkg = vgr::Package::open(dir / "pkg");
  EXPECT_EQ(pkg.manifest().objects[0].name, "first");
  EXPECT_EQ(pkg.manifest().objects[0].triangles, 3u);
  EXPECT_EQ(pkg.manifest().objects[1].triangles, 1u);
}

// The same model in several formats from assimp-testmodels gives the same
// surface: the spider as OBJ, ascii STL and binary STL; "Wuson" as OBJ,
// PLY and binary STL. Counts compared after the degenerate drop (the spider
// has 56 degenerate triangles in every format). Bounds: Wuson agrees in all
// three; the spider OBJ was exported at another scale (about 29x the STLs,
// which agree with each other), so its bounds are not compared.
TEST(ImportFormats, SameModelAgreesAcrossFormats) {
  TempDir dir("cross");
  auto run = [&](const std::string& rel) {
    const std::string out = fs::path(rel).filename().string();
    ImportReport r = import({model(rel)}, dir / out);
    return std::make_pair(r, vgr::Package::open(dir / out).manifest().bounds);
  };
  struct Set { std::vector<std::string> files; size_t first_same_scale; };
  for (const Set& set : {Set{{"OBJ/spider.obj", "STL/Spider_ascii.stl", "STL/Spider_binary.stl"}, 1},
                         Set{{"OBJ/WusonOBJ.obj", "PLY/Wuson.ply", "STL/Wuson.stl"}, 0}}) {
    std::vector<std::pair<ImportReport, vgr::Aabb>> results;
    for (const std::string& f : set.files) results.push_back(run(f));
    EXPECT_GT(results[0].first.triangles_written, 1000u) << set.files[0];
    for (size_t i = 1; i < results.size(); ++i)
      EXPECT_EQ(results[i].first.triangles_written, results[0].first.triangles_written)
          << set.files[i] << " vs " << set.files[0];
    const vgr::Aabb& ref = results[set.first_same_scale].second;
    for (size_t i = set.first_same_scale + 1; i < results.size(); ++i)
      expect_box(results[i].second, ref.min, ref.max, 1e-3f * glm::length(ref.extent()), set.files[i]);
  }
}

TEST(ImportFormats, AssimpModels) {
  TempDir dir("models");
  struct Case { const char* rel; uint64_t triangles; };
  for (const Case& c : {Case{"OBJ/box.obj", 12}, Case{"OBJ/concave_polygon.obj", 64},
                        Case{"OBJ/cube_mtllib_after_g.obj", 12}, Case{"OBJ/testmixed.obj", 12},
                        Case{"PLY/cube.ply", 12}, Case{"PLY/cube_binary.ply", 12}, Case{"PLY/cube_uv.ply", 12},
                        Case{"PLY/float-color.ply", 1}, Case{"STL/triangle.stl", 1},
                        Case{"STL/triangle_with_two_solids.stl", 2}, Case{"STL/triangle_with_empty_solid.stl", 1},
                        Case{"STL/sphereWithHole.stl", 0}, Case{"STL/3DSMaxExport.STL", 0}}) {
    const std::string out = fs::path(c.rel).filename().string();
    const ImportReport r = import({model(c.rel)}, dir / out);
    EXPECT_EQ(r.objects, 1u) << c.rel;
    if (c.triangles) {
      EXPECT_EQ(r.triangles_written, c.triangles) << c.rel;
    }
    EXPECT_NO_THROW(data_tools::check_package(dir / out)) << c.rel;
  }
  // 3DSMaxExport.STL is binary with a header that does not say "solid":
  // its triangle count is its size.
  const uint64_t n = (fs::file_size(model("STL/3DSMaxExport.STL")) - 84) / 50;
  EXPECT_EQ(vgr::Package::open(dir / "3DSMaxExport.STL").manifest().triangles +
                vgr::Package::open(dir / "3DSMaxExport.STL").manifest().dropped_degenerate_triangles,
            n);
  expect_box(vgr::Package::open(dir / "box.obj").manifest().bounds, glm::vec3(-0.5f), glm::vec3(0.5f), 1e-4f, "box");
  expect_box(vgr::Package::open(dir / "cube_binary.ply").manifest().bounds,
             vgr::Package::open(dir / "cube.ply").manifest().bounds.min,
             vgr::Package::open(dir / "cube.ply").manifest().bounds.max, 1e-4f, "cube_binary");
}

// assimp-testmodels has no big-endian PLY: write the same quad-cube in
// ascii, little- and big-endian binary with doubles, int counts, extra
// properties and an extra element, and compare.
TEST(ImportPly, AsciiLittleAndBigEndianAgree) {
  TempDir dir("ply");
  const std::vector<std::array<double, 3>> v = {{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0},
                                                {1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}};
  const std::vector<std::array<int, 4>> f = {{0, 1, 2, 3}, {7, 6, 5, 4}, {0, 4, 5, 1},
                                             {1, 5, 6, 2}, {2, 6, 7, 3}, {3, 7, 4, 0}};
  auto header = [&](const char* fmt) {
    return std::string("ply\nformat ") + fmt + " 1.0\ncomment test\nelement vertex 8\n"
           "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
           "element face 6\nproperty list int int vertex_indices\nproperty list uchar float texcoord\n"
           "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  };
  std::string ascii = header("ascii");
  for (auto& p : v) ascii += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + " 255\n";
  for (auto& q : f)
    ascii += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " +
             std::to_string(q[3]) + " 2 0.5 0.5\n";
  ascii += "0 1\n";
  write_text(dir / "a.ply", ascii);
  for (bool big : {false, true}) {
    std::string s = header(big ? "binary_big_endian" : "binary_little_endian");
    auto put = [&](const void* p, size_t n) {
      std::string b(static_cast<const char*>(p), n);
      if (big) std::reverse(b.begin(), b.end());
      s += b;
    };
    for (auto& p : v) {
      for (double d : p) put(&d, 8);
      s += char(255);
    }
    for (auto& q : f) {
      int four = 4;
      put(&four, 4);
      for (int i : q) put(&i, 4);
      s += char(2);
      float h = 0.5f;
      put(&h, 4);
      put(&h, 4);
    }
    int e[2] = {0, 1};
    put(&e[0], 4);
    put(&e[1], 4);
    write_text(dir / (big ? "b.ply" : "l.ply"), s);
  }
  for (const char* name : {"a.ply", "l.ply", "b.ply"}) {
    const ImportReport r = import({dir / name}, dir / (std::string(name) + ".pkg"));
    EXPECT_EQ(r.triangles_written, 12u) << name;
    expect_box(vgr::Package::open(dir / (std::string(name) + ".pkg")).manifest().bounds, glm::vec3(0), glm::vec3(1),
               1e-4f, name);
  }
}

}  // namespace
