// glTF import (docs/architecture.md §6, §9): the 2CylinderEngine GLB against
// its Draco-compressed twin, TRS hierarchies with instancing and skipped
// point primitives, our own Draco encoding, primitive modes and the real
// sample files of assimp-testmodels.
#include "import_test_support.hpp"

using namespace import_test;

namespace {

// ---- [SECTION] engine ------------------------------------------------------

// The 2CylinderEngine GLB and its Draco-compressed twin (glTF sample models,
// shipped by assimp-testmodels). Policy under test (import.hpp,
// package_writer.hpp): parsers keep every triangle; the writer drops those
// with a repeated index or zero area, and Draco drops those that collapse
// under quantisation; all of them are counted.
TEST(ImportEngine, GlbAndDracoTwinAgree) {
  const fs::path glb = model("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb");
  const fs::path drc = model("glTF2/draco/2CylinderEngine.gltf");
  TempDir dir("engine");
  std::vector<std::string> progress;
  const ImportReport a = import({glb}, dir / "glb", &progress);
  const ImportReport b = import({drc}, dir / "draco");

  // What the files hold, counted from their JSON: triangles per mesh (the
  // 75,730 vs 65,311 "before instancing") and per mesh node.
  const json ja = glb_json(read_bytes(glb));
  const json jb = json::parse(std::ifstream(drc));
  auto counts = [](const json& doc, uint64_t& per_mesh, uint64_t& instanced, size_t& nodes) {
    std::vector<uint64_t> mesh_tris;
    for (const json& m : doc["meshes"]) {
      uint64_t t = 0;
      for (const json& p : m["primitives"]) t += doc["accessors"][p["indices"].get<int>()]["count"].get<uint64_t>() / 3;
      mesh_tris.push_back(t);
    }
    per_mesh = 0;
    for (uint64_t t : mesh_tris) per_mesh += t;
    instanced = 0;
    auto nodes_list = mesh_nodes(doc);
    for (auto& [n, w] : nodes_list) instanced += mesh_tris[doc["nodes"][n]["mesh"].get<size_t>()];
    nodes = nodes_list.size();
  };
  uint64_t mesh_a, inst_a, mesh_b, inst_b;
  size_t nodes_a, nodes_b;
  counts(ja, mesh_a, inst_a, nodes_a);
  counts(jb, mesh_b, inst_b, nodes_b);
  EXPECT_EQ(mesh_a, 75730u);
  EXPECT_EQ(mesh_b, 65311u);
  EXPECT_EQ(nodes_a, 67u);
  EXPECT_EQ(nodes_b, 67u);

  // Same object count (one per mesh node), same names in the same order.
  EXPECT_EQ(a.objects, 67u);
  EXPECT_EQ(b.objects, 67u);
  EXPECT_EQ(a.triangles_in, inst_a);
  EXPECT_EQ(b.triangles_in, inst_b);
  for (const ImportReport* r : {&a, &b}) EXPECT_EQ(r->triangles_in - r->dropped_degenerate, r->triangles_written);

  // Triangle counts after the degenerate drop: the GLB's degenerate
  // triangles (11,160 after instancing) are exactly the ones the Draco
  // encoder left out — what we keep from the GLB is what the Draco file
  // holds. The Draco file then loses a few more (14 of 110,336 here):
  // triangles that its encoder's 11-bit quantisation made zero-area, which
  // the GLB's float positions keep. Bound: 0.1 %.
  EXPECT_EQ(a.triangles_written, b.triangles_in);
  EXPECT_LE(b.dropped_degenerate * 1000, b.triangles_in);
  EXPECT_GT(a.dropped_degenerate, 0u);

  // Bounds per object within the quantisation of both sides: the twin's
  // Draco encoder quantised each mesh to `bits` over a cube of side `range`
  // (read from the Draco data), i.e. up to half a step per local axis, which
  // the node's world matrix scales by at most its Frobenius norm; plus our
  // own chunk bounds on both packages.
  const std::vector<uint8_t> bin = read_bytes(drc.parent_path() / jb["buffers"][0]["uri"].get<std::string>());
  std::vector<double> mesh_err(jb["meshes"].size(), 0.0);
  for (size_t m = 0; m < jb["meshes"].size(); ++m)
    for (const json& p : jb["meshes"][m]["primitives"]) {
      const json& ext = p["extensions"]["KHR_draco_mesh_compression"];
      const json& view = jb["bufferViews"][ext["bufferView"].get<int>()];
      draco::DecoderBuffer buffer;
      buffer.Init(reinterpret_cast<const char*>(bin.data()) + view.value("byteOffset", 0),
                  view["byteLength"].get<size_t>());
      draco::Decoder decoder;
      decoder.SetSkipAttributeTransform(draco::GeometryAttribute::POSITION);
      auto mesh = std::move(decoder.DecodeMeshFromBuffer(&buffer)).value();
      draco::AttributeQuantizationTransform q;
      ASSERT_TRUE(q.InitFromAttribute(*mesh->GetAttributeByUniqueId(ext["attributes"]["POSITION"].get<int>())));
      const double half_step = 0.5 * q.range() / double((1u << q.quantization_bits()) - 1);
      mesh_err[m] = std::max(mesh_err[m], std::sqrt(3.0) * half_step);
    }
  vgr::Package pa = vgr::Package::open(dir / "glb"), pb = vgr::Package::open(dir / "draco");
  const auto nodes = mesh_nodes(jb);
  ASSERT_EQ(pa.manifest().objects.size(), nodes.size());
  ASSERT_EQ(pb.manifest().objects.size(), nodes.size());
  const double ours = pa.manifest().max_error_m + pb.manifest().max_error_m;
  int equal_counts = 0;
  for (size_t i = 0; i < nodes.size(); ++i) {
    const vgr::ObjectInfo& oa = pa.manifest().objects[i];
    const vgr::ObjectInfo& ob = pb.manifest().objects[i];
    EXPECT_EQ(oa.name, ob.name);
    const glm::dmat4& w = nodes[i].second;
    double frob = 0;
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) frob += w[c][r] * w[c][r];
    const double tol = mesh_err[jb["nodes"][nodes[i].first]["mesh"].get<size_t>()] * std::sqrt(frob) + ours + 1e-4;
    expect_box(oa.bounds, ob.bounds.min, ob.bounds.max, float(tol), oa.name);
    equal_counts += oa.triangles == ob.triangles;
    EXPECT_LE(ob.triangles, oa.triangles) << oa.name;
  }
  EXPECT_GE(equal_counts, 60);  // only objects with quantisation-collapsed triangles differ
  expect_box(pa.manifest().bounds, pb.manifest().bounds.min, pb.manifest().bounds.max, 0.1f, "scene");

  // Both packages pass `check`; progress named the nodes.
  EXPECT_NO_THROW(data_tools::check_package(dir / "glb"));
  EXPECT_NO_THROW(data_tools::check_package(dir / "draco"));
  ASSERT_FALSE(progress.empty());
  EXPECT_NE(std::find(progress.begin(), progress.end(), "2CylinderEngine.glb: node 67/67"), progress.end());
  std::printf("[ engine ] GLB: in %llu, dropped %llu, written %llu; Draco: in %llu, dropped %llu, written %llu\n",
              (unsigned long long)a.triangles_in, (unsigned long long)a.dropped_degenerate,
              (unsigned long long)a.triangles_written, (unsigned long long)b.triangles_in,
              (unsigned long long)b.dropped_degenerate, (unsigned long long)b.triangles_written);
}

// ---- [SECTION] gltf --------------------------------------------------------

TEST(ImportGltf, HierarchyTrsMatrixInstancingAndSkippedPoints) {
  TempDir dir("hier");
  write_bytes(dir / "h.glb", hierarchy_glb());
  const ImportReport r = import({dir / "h.glb"}, dir / "pkg");
  // B and the unnamed node 2 have triangles; D has only points (no object).
  EXPECT_EQ(r.objects, 2u);
  EXPECT_EQ(r.triangles_in, 24u);
  EXPECT_EQ(r.triangles_written, 24u);
  EXPECT_EQ(r.skipped_primitives, 3u);  // mesh 0's points twice, mesh 1's once
  vgr::Package pkg = vgr::Package::open(dir / "pkg");
  const auto& objs = pkg.manifest().objects;
  ASSERT_EQ(objs.size(), 2u);
  const float tol = pkg.manifest().max_error_m + 1e-5f;
  // B: T(10,0,0) * Rz(90°) * S(2) of the unit cube.
  EXPECT_EQ(objs[0].name, "B");
  expect_box(objs[0].bounds, {8, 0, 0}, {10, 2, 2}, tol, "B");
  // Node 2: no name, so the mesh's; a matrix translation (0,5,0).
  EXPECT_EQ(objs[1].name, "cube");
  expect_box(objs[1].bounds, {0, 5, 0}, {1, 6, 1}, tol, "node 2");
  EXPECT_EQ(objs[0].transform, glm::mat4(1.0f));  // geometry is baked into world space
  EXPECT_NEAR(triangle_area_sum(pkg), 6.0 * 4 + 6.0, 1e-3);
}

TEST(ImportGltf, OwnDracoEncoderRoundTrip) {
  TempDir dir("draco");
  write_bytes(dir / "d.glb", draco_glb());
  const ImportReport r = import({dir / "d.glb"}, dir / "pkg");
  EXPECT_EQ(r.objects, 1u);
  EXPECT_EQ(r.triangles_written, 12u);
  vgr::Package pkg = vgr::Package::open(dir / "pkg");
  EXPECT_EQ(pkg.manifest().objects[0].name, "dracocube");
  expect_box(pkg.manifest().objects[0].bounds, {1, 2, 3}, {2, 3, 4}, 1e-3f, "dracocube");
}

// glTF-Asset-Generator's primitive modes: TRIANGLES (04), TRIANGLE_STRIP
// (05) and TRIANGLE_FAN (06) draw the same square; POINTS/LINES (00-03) are
// skipped, leaving nothing to import.
TEST(ImportGltf, PrimitiveModesFromTheAssetGenerator) {
  TempDir dir("modes");
  double area[3];
  vgr::Aabb bounds[3];
  for (int i = 0; i < 3; ++i) {
    const std::string name = "Mesh_PrimitiveMode_0" + std::to_string(4 + i);
    const ImportReport r = import({model("glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/" + name + ".gltf")},
                                  dir / name);
    EXPECT_EQ(r.triangles_written, 2u) << name;
    vgr::Package pkg = vgr::Package::open(dir / name);
    area[i] = triangle_area_sum(pkg);
    bounds[i] = pkg.manifest().bounds;
  }
  EXPECT_NEAR(area[1], area[0], 1e-4);
  EXPECT_NEAR(area[2], area[0], 1e-4);
  expect_box(bounds[1], bounds[0].min, bounds[0].max, 1e-4f, "strip");
  expect_box(bounds[2], bounds[0].min, bounds[0].max, 1e-4f, "fan");
  for (int m = 0; m <= 3; ++m)
    expect_rejected(model("glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/Mesh_PrimitiveMode_0" +
                          std::to_string(m) + ".gltf"),
                    "point/line primitives skipped");
}

TEST(ImportGltf, SampleFilesImport) {
  TempDir dir("samples");
  struct Case { const char* rel; uint32_t objects; uint64_t triangles; };
  int n = 0;
  for (const Case& c : {Case{"glTF2/BoxTextured-glTF/BoxTextured.gltf", 1, 12},
                        Case{"glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf", 1, 12},  // data URIs
                        Case{"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", 1, 12},
                        Case{"glTF2/textureTransform/TextureTransformTest.gltf", 12, 24}}) {
    const ImportReport r = import({model(c.rel)}, dir / ("pkg" + std::to_string(n++)));
    EXPECT_EQ(r.objects, c.objects) << c.rel;
    EXPECT_EQ(r.triangles_written, c.triangles) << c.rel;
  }
}

}  // namespace
