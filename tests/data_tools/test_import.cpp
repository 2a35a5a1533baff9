// Importers of `ssdf-data import` (docs/architecture.md §6, §9): real third-party
// files from Debian's assimp-testmodels, synthetic files for what that
// package lacks (big-endian PLY, TRS hierarchies, instancing, Draco written
// by our own encoder), hostile input, the CLI contract, and a mutation loop.
//
// [SECTION] index
//   helpers       temp dirs, GLB builder, package readers
//   engine        2CylinderEngine GLB vs its Draco twin
//   gltf          hierarchy/TRS/instancing, primitive modes, real sample files
//   obj/ply/stl   assimp models, groups, cross-format agreement
//   bad input     each throws ImportError naming the file, leaves nothing
//   cli           exit codes and the one-line error
//   mutation      byte-flipped variants either import or throw ImportError
#include "../../data_tools/src/import_internal.hpp"

#include <data_tools/check.hpp>
#include <data_tools/import.hpp>
#include <vgr/format/package.hpp>

#include <draco/attributes/attribute_quantization_transform.h>
#include <draco/compression/decode.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <typeinfo>

namespace fs = std::filesystem;
using data_tools::ImportError;
using data_tools::ImportOptions;
using data_tools::ImportReport;
using nlohmann::json;

namespace {

// ---- [SECTION] helpers -----------------------------------------------------

std::string model(const std::string& rel) { return std::string(SSDF_TESTMODELS_DIR) + "/" + rel; }

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) {
    static int counter = 0;
    path = fs::temp_directory_path() /
           ("ssdf_test_import_" + name + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path operator/(const std::string& s) const { return path / s; }
  // Entries left in the directory (packages and the writer's .tmp dirs).
  std::vector<std::string> entries() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(path)) out.push_back(e.path().filename().string());
    return out;
  }
};

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), {});
}
void write_bytes(const fs::path& p, std::span<const uint8_t> b) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}
void write_text(const fs::path& p, const std::string& s) {
  write_bytes(p, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size()));
}

ImportReport import(const std::vector<fs::path>& in, const fs::path& out, std::vector<std::string>* progress = nullptr) {
  ImportOptions opt;
  return data_tools::import_files(in, out, opt, [&](const std::string& m) {
    if (progress) progress->push_back(m);
  });
}

// Imports a file expected to be bad: ImportError naming the file, and the
// directory that would have held the package stays empty (no package, no
// temporary directory). Returns the message.
std::string expect_rejected(const fs::path& input, const std::string& must_contain = "") {
  TempDir dir("rejected");
  std::string message;
  try {
    import({input}, dir / "pkg");
    ADD_FAILURE() << input << ": imported, expected ImportError";
  } catch (const ImportError& e) {
    message = e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << input << ": threw a non-ImportError: " << e.what();
  }
  EXPECT_NE(message.find(input.filename().string()), std::string::npos) << message;
  if (!must_contain.empty()) {
    EXPECT_NE(message.find(must_contain), std::string::npos) << message;
  }
  EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
  EXPECT_TRUE(dir.entries().empty()) << input << ": left " << dir.entries().size() << " entries behind";
  return message;
}

// GLB container (spec §4.4) around a JSON document and a binary chunk.
std::vector<uint8_t> make_glb(const json& doc, std::vector<uint8_t> bin) {
  std::string text = doc.dump();
  while (text.size() % 4) text += ' ';
  while (bin.size() % 4) bin.push_back(0);
  std::vector<uint8_t> out;
  auto u32 = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(uint8_t(v >> (8 * i)));
  };
  const uint32_t total = 12 + 8 + uint32_t(text.size()) + (bin.empty() ? 0 : 8 + uint32_t(bin.size()));
  u32(0x46546C67); u32(2); u32(total);
  u32(uint32_t(text.size())); u32(0x4E4F534A);
  out.insert(out.end(), text.begin(), text.end());
  if (!bin.empty()) {
    u32(uint32_t(bin.size())); u32(0x004E4942);
    out.insert(out.end(), bin.begin(), bin.end());
  }
  return out;
}

template <class T>
void append(std::vector<uint8_t>& b, const std::vector<T>& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(v.data());
  b.insert(b.end(), p, p + v.size() * sizeof(T));
}

// Unit cube [0,1]^3: 8 vertices, 12 triangles.
const std::vector<float> kCubePos = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
const std::vector<uint32_t> kCubeIdx = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                        2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3};

// A GLB with a hierarchy: A (translation 10,0,0) -> B (rotation 90° about
// +Z, scale 2, mesh 0 "cube"), C (matrix: translation 0,5,0, mesh 0 again:
// instancing), D (mesh 1: a POINTS primitive only, plus nothing else).
// Mesh 0 also carries a POINTS primitive that must be skipped.
json hierarchy_doc(size_t pos_bytes, size_t idx_bytes) {
  const double s = std::sqrt(0.5);
  return json{
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0, 2, 3}}}}},
      {"nodes",
       {{{"name", "A"}, {"translation", {10, 0, 0}}, {"children", {1}}},
        {{"name", "B"}, {"rotation", {0, 0, s, s}}, {"scale", {2, 2, 2}}, {"mesh", 0}},
        {{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 5, 0, 1}}, {"mesh", 0}},
        {{"name", "D"}, {"mesh", 1}}}},
      {"meshes",
       {{{"name", "cube"},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}, {"mode", 4}},
           {{"attributes", {{"POSITION", 0}}}, {"mode", 0}}}}},
        {{"name", "dots"}, {"primitives", {{{"attributes", {{"POSITION", 0}}}, {"mode", 0}}}}}}},
      {"accessors",
       {{{"bufferView", 0}, {"componentType", 5126}, {"count", 8}, {"type", "VEC3"},
         {"min", {0, 0, 0}}, {"max", {1, 1, 1}}},
        {{"bufferView", 1}, {"componentType", 5125}, {"count", 36}, {"type", "SCALAR"}}}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", pos_bytes}},
        {{"buffer", 0}, {"byteOffset", pos_bytes}, {"byteLength", idx_bytes}}}},
      {"buffers", {{{"byteLength", pos_bytes + idx_bytes}}}}};
}

std::vector<uint8_t> hierarchy_glb() {
  std::vector<uint8_t> bin;
  append(bin, kCubePos);
  append(bin, kCubeIdx);
  return make_glb(hierarchy_doc(kCubePos.size() * 4, kCubeIdx.size() * 4), bin);
}

// A GLB whose only primitive is KHR_draco_mesh_compression, encoded by our
// own codec (vgr::encode_chunk: POSITION is Draco attribute unique id 0).
std::vector<uint8_t> draco_glb() {
  vgr::ChunkMesh cube;
  cube.positions = kCubePos;
  cube.indices = kCubeIdx;
  std::vector<uint8_t> drc = vgr::encode_chunk(cube, 14);
  json doc = {
      {"asset", {{"version", "2.0"}}},
      {"extensionsUsed", {"KHR_draco_mesh_compression"}},
      {"extensionsRequired", {"KHR_draco_mesh_compression"}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"name", "dracocube"}, {"translation", {1, 2, 3}}, {"mesh", 0}}}},
      {"meshes",
       {{{"primitives",
          {{{"attributes", {{"POSITION", 0}}},
            {"indices", 1},
            {"mode", 4},
            {"extensions",
             {{"KHR_draco_mesh_compression", {{"bufferView", 0}, {"attributes", {{"POSITION", 0}}}}}}}}}}}}},
      {"accessors",
       {{{"componentType", 5126}, {"count", 8}, {"type", "VEC3"}, {"min", {0, 0, 0}}, {"max", {1, 1, 1}}},
        {{"componentType", 5125}, {"count", 36}, {"type", "SCALAR"}}}},
      {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", drc.size()}}}},
      {"buffers", {{{"byteLength", drc.size()}}}}};
  return make_glb(doc, drc);
}

// JSON chunk of a GLB file.
json glb_json(const std::vector<uint8_t>& glb) {
  uint32_t len;
  std::memcpy(&len, glb.data() + 12, 4);
  return json::parse(glb.begin() + 20, glb.begin() + 20 + len);
}

// Local matrix of a glTF node (matrix or TRS), for the expectations.
glm::dmat4 node_matrix(const json& node) {
  if (node.contains("matrix")) {
    std::vector<double> m = node["matrix"].get<std::vector<double>>();
    return glm::make_mat4(m.data());
  }
  glm::dmat4 t(1.0), r(1.0), s(1.0);
  if (node.contains("translation")) {
    auto v = node["translation"].get<std::vector<double>>();
    t = glm::translate(glm::dmat4(1.0), glm::dvec3(v[0], v[1], v[2]));
  }
  if (node.contains("rotation")) {
    auto q = node["rotation"].get<std::vector<double>>();
    r = glm::mat4_cast(glm::dquat(q[3], q[0], q[1], q[2]));
  }
  if (node.contains("scale")) {
    auto v = node["scale"].get<std::vector<double>>();
    s = glm::scale(glm::dmat4(1.0), glm::dvec3(v[0], v[1], v[2]));
  }
  return t * r * s;
}

// Mesh nodes of the default scene in depth-first order with world matrices
// (the importer's object order).
std::vector<std::pair<int, glm::dmat4>> mesh_nodes(const json& doc) {
  std::vector<std::pair<int, glm::dmat4>> out;
  std::function<void(int, const glm::dmat4&)> visit = [&](int n, const glm::dmat4& parent) {
    const json& node = doc["nodes"][n];
    glm::dmat4 w = parent * node_matrix(node);
    if (node.contains("mesh")) out.emplace_back(n, w);
    if (node.contains("children"))
      for (int c : node["children"]) visit(c, w);
  };
  for (int r : doc["scenes"][doc.value("scene", 0)]["nodes"]) visit(r, glm::dmat4(1.0));
  return out;
}

double triangle_area_sum(const vgr::Package& pkg) {
  double area = 0;
  for (uint32_t c = 0; c < pkg.manifest().chunks.size(); ++c) {
    vgr::ChunkMesh m = pkg.load_chunk(c);
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      auto p = [&](int k) {
        uint32_t i = m.indices[3 * t + k];
        return glm::dvec3(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]);
      };
      area += 0.5 * glm::length(glm::cross(p(1) - p(0), p(2) - p(0)));
    }
  }
  return area;
}

void expect_box(const vgr::Aabb& b, glm::vec3 lo, glm::vec3 hi, float tol, const std::string& what) {
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(b.min[k], lo[k], tol) << what << " min[" << k << "]";
    EXPECT_NEAR(b.max[k], hi[k], tol) << what << " max[" << k << "]";
  }
}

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
  // issue's 75,730 vs 65,311 "before instancing") and per mesh node.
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

// ---- [SECTION] bad input ---------------------------------------------------

TEST(ImportBad, RealBrokenFilesFromAssimpTestmodels) {
  expect_rejected(model("glTF2/IndexOutOfRange/IndexOutOfRange.gltf"), "out of range (24 vertices)");
  expect_rejected(model("glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf"), "out of range");
  expect_rejected(model("glTF2/MissingBin/BoxTextured.gltf"), "BoxTextured0.bin");
  expect_rejected(model("glTF2/RecursiveNodes/RecursiveNodes.gltf"), "trees");
  expect_rejected(model("glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb"), "not finite");
  expect_rejected(model("glTF/TwoBoxes/TwoBoxes.gltf"), "glTF version '1.0'");
  expect_rejected(model("invalid/malformed.obj"), "line 23: vertex index 12 out of range");
  expect_rejected(model("invalid/malformed2.obj"), "face with 0 vertices");
  expect_rejected(model("invalid/empty.obj"), "no triangles");
  expect_rejected(model("invalid/empty.ply"), "not a PLY file");
  expect_rejected(model("OBJ/box_UTF16BE.obj"), "UTF-16");
  // pond.0.ply is 69 bytes short of its 70,051 vertices.
  expect_rejected(model("PLY/pond.0.ply"), "file has 2171512");
  expect_rejected(model("PLY/points.ply"), "no triangles");
  // "3.1+e2" is not a number (assimp reads 3.1 and ignores the rest).
  expect_rejected(model("OBJ/number_formats.obj"), "line 11: bad number '3.1+e2'");
}

TEST(ImportBad, TruncatedGlb) {
  TempDir dir("trunc");
  const std::vector<uint8_t> glb = read_bytes(model("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
  for (size_t len : {size_t(3), size_t(12), size_t(19), size_t(20), size_t(500), glb.size() / 2, glb.size() - 1}) {
    const fs::path p = dir / ("cut" + std::to_string(len) + ".glb");
    write_bytes(p, std::span(glb.data(), len));
    expect_rejected(p, len >= 20 ? "truncated GLB" : "");
  }
  const std::vector<uint8_t> small = hierarchy_glb();
  for (size_t len = 0; len < small.size(); len += 7) {
    const fs::path p = dir / ("small" + std::to_string(len) + ".glb");
    write_bytes(p, std::span(small.data(), len));
    expect_rejected(p);
  }
}

TEST(ImportBad, GltfDefects) {
  TempDir dir("gltfbad");
  std::vector<uint8_t> bin;
  append(bin, kCubePos);
  append(bin, kCubeIdx);
  const size_t pb = kCubePos.size() * 4, ib = kCubeIdx.size() * 4;
  auto try_doc = [&](const std::string& name, const std::function<void(json&)>& edit, const std::string& expect,
                     std::vector<uint8_t> data = {}) {
    json doc = hierarchy_doc(pb, ib);
    edit(doc);
    write_bytes(dir / (name + ".glb"), make_glb(doc, data.empty() ? bin : data));
    expect_rejected(dir / (name + ".glb"), expect);
  };
  try_doc("count", [](json& d) { d["accessors"][0]["count"] = 9; }, "run past the end of bufferView 0");
  try_doc("offset", [](json& d) { d["accessors"][1]["byteOffset"] = 8; }, "run past the end of bufferView 1");
  try_doc("view", [&](json& d) { d["bufferViews"][1]["byteLength"] = ib + 4; }, "runs past the end of buffer 0");
  try_doc("ctype", [](json& d) { d["accessors"][0]["componentType"] = 5125; }, "component type 5125");
  try_doc("itype", [](json& d) { d["accessors"][1]["componentType"] = 5126; }, "component type 5126");
  try_doc("vtype", [](json& d) { d["accessors"][0]["type"] = "VEC2"; }, "expected VEC3");
  try_doc("acc", [](json& d) { d["meshes"][0]["primitives"][0]["indices"] = 7; }, "accessor");
  try_doc("mesh", [](json& d) { d["nodes"][1]["mesh"] = 9; }, "mesh 9 does not exist");
  try_doc("child", [](json& d) { d["nodes"][0]["children"] = {42}; }, "child 42 does not exist");
  try_doc("twoparents", [](json& d) { d["nodes"][3]["children"] = {1}; }, "more than one parent");
  try_doc("stride", [](json& d) { d["bufferViews"][0]["byteStride"] = 8; }, "byteStride 8");
  try_doc("mode", [](json& d) { d["meshes"][0]["primitives"][0]["mode"] = 9; }, "unknown primitive mode 9");
  try_doc("nan", [](json& d) { d["nodes"][0]["translation"] = {0, 0, 1e308}; d["nodes"][0]["scale"] = {1e308, 1, 1}; },
          "not finite");
  try_doc("ext", [](json& d) { d["extensionsRequired"] = {"EXT_meshopt_compression"}; }, "EXT_meshopt_compression");
  try_doc("draco", [](json& d) {
    d["meshes"][0]["primitives"][0]["extensions"] = {
        {"KHR_draco_mesh_compression", {{"bufferView", 0}, {"attributes", {{"POSITION", 0}}}}}};
  }, "not a Draco triangle mesh");
  std::vector<uint8_t> nan_bin = bin;
  const float nan = std::nanf("");
  std::memcpy(nan_bin.data() + 4 * 4, &nan, 4);
  try_doc("nanpos", [](json&) {}, "POSITION of vertex 1 is not finite", nan_bin);
  // Deep nesting would overflow tinygltf's recursive JSON conversion.
  std::string deep = R"({"asset":{"version":"2.0"},"extras":)" + std::string(100000, '[') + std::string(100000, ']') + "}";
  write_text(dir / "deep.gltf", deep);
  expect_rejected(dir / "deep.gltf", "nested deeper");
  write_text(dir / "notjson.gltf", "{\"asset\": {\"version\": \"2.0\"}, oops");
  expect_rejected(dir / "notjson.gltf", "invalid JSON");
}

TEST(ImportBad, HugeCountsDoNotAllocate) {
  TempDir dir("huge");
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  write_text(dir / "v.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2147483648\n" + xyz +
                                "end_header\n" + std::string(120, '\x01'));
  expect_rejected(dir / "v.ply", "header promises at least");
  write_text(dir / "f.ply", "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
                                "element face 4000000000\nproperty list uchar int vertex_indices\nend_header\n"
                                "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_rejected(dir / "f.ply", "header promises at least");
  std::string list = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
                     "element face 1\nproperty list int int vertex_indices\nend_header\n";
  list += std::string(36, '\0');
  list += std::string("\xff\xff\xff\x7f", 4) + std::string(12, '\0');
  write_text(dir / "list.ply", list);
  expect_rejected(dir / "list.ply", "runs past the end");
  std::string faces_oob = "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n";
  write_text(dir / "oob.ply", faces_oob);
  expect_rejected(dir / "oob.ply", "vertex index 3 out of range (3 vertices)");
  // Binary STL whose count claims 2^31 triangles: size does not match and
  // it is not ascii.
  std::string stl(84 + 50, '\0');
  stl[83] = '\x80';
  write_text(dir / "big.stl", stl);
  expect_rejected(dir / "big.stl", "header counts 2147483648 triangles");
  // Binary STL with a NaN.
  std::string nanstl(84 + 50, '\0');
  nanstl[80] = 1;
  const float nan = std::nanf("");
  std::memcpy(&nanstl[84 + 12 + 4], &nan, 4);
  write_text(dir / "nan.stl", nanstl);
  expect_rejected(dir / "nan.stl", "triangle 0 vertex 0 is not finite");
  write_text(dir / "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_rejected(dir / "nan.obj", "line 2: vertex coordinate is not finite");
  write_text(dir / "trunc.stl", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n");
  expect_rejected(dir / "trunc.stl", "no endfacet");
}

TEST(ImportBad, GarbageBytesAndUnknownTypes) {
  TempDir dir("garbage");
  std::mt19937 rng(7);
  std::vector<uint8_t> junk(4096);
  for (uint8_t& b : junk) b = uint8_t(rng());
  for (const char* ext : {".glb", ".gltf", ".obj", ".ply", ".stl"}) {
    write_bytes(dir / (std::string("junk") + ext), junk);
    expect_rejected(dir / (std::string("junk") + ext));
  }
  write_text(dir / "model.fbx", "whatever");
  expect_rejected(dir / "model.fbx", "unsupported file type");
  expect_rejected(dir / "does_not_exist.obj", "cannot open");
  // A bad second input still leaves nothing behind.
  TempDir out("garbage_out");
  EXPECT_THROW(import({model("OBJ/box.obj"), dir / "junk.obj"}, out / "pkg"), ImportError);
  EXPECT_TRUE(out.entries().empty());
}

// ---- [SECTION] cli ---------------------------------------------------------

struct CliResult {
  int code;
  std::string out, err;
};
CliResult run_cli(const std::string& args) {
  TempDir tmp("cli_io");
  const std::string cmd = std::string(SSDF_BIN_DIR) + "/ssdf-data " + args + " >" + (tmp / "out").string() + " 2>" +
                          (tmp / "err").string() + " </dev/null";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream o(tmp / "out"), e(tmp / "err");
  std::stringstream so, se;
  so << o.rdbuf();
  se << e.rdbuf();
  r.out = so.str();
  r.err = se.str();
  return r;
}

TEST(ImportCli, ExitCodesAndOneLineError) {
  TempDir dir("cli");
  const std::string bad = model("glTF2/IndexOutOfRange/IndexOutOfRange.gltf");
  CliResult r = run_cli("-q import " + bad + " --out " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("ssdf-data: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("IndexOutOfRange.gltf"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(dir.entries().empty());

  // Without -q the progress lines come first; the last line is the reason.
  r = run_cli("import " + bad + " --out " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 1);
  std::string last = r.err.substr(0, r.err.size() - 1);
  last = last.substr(last.rfind('\n') == std::string::npos ? 0 : last.rfind('\n') + 1);
  EXPECT_EQ(last.rfind("ssdf-data: error: ", 0), 0u) << r.err;

  EXPECT_EQ(run_cli("import").code, 2);
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj")).code, 2);  // no --out
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj") + " --out x --no-such-flag").code, 2);
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj") + " --out x --max-error-mm -3").code, 2);

  r = run_cli("-q import " + model("OBJ/box.obj") + " --out " + (dir / "box").string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("imported 1 objects, 12 triangles"), std::string::npos) << r.out;
  EXPECT_EQ(run_cli("check " + (dir / "box").string()).code, 0);
  // An existing destination is a failed job, not a crash, and untouched.
  r = run_cli("-q import " + model("OBJ/box.obj") + " --out " + (dir / "box").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("already exists"), std::string::npos) << r.err;
}

// ---- [SECTION] mutation ----------------------------------------------------

// Byte-level mutations of small valid files of every format; each variant
// must import or throw ImportError (never crash, never another exception),
// and what a parser hands over must satisfy the writer's contract.
TEST(ImportMutation, VariantsImportOrThrowImportError) {
  using namespace data_tools::import_detail;
  TempDir dir("mutate");
  struct Seed {
    std::string name;
    std::vector<uint8_t> bytes;
  };
  std::vector<Seed> seeds;
  auto text = [](const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); };
  seeds.push_back({"s.obj", text("o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n"
                                 "g b\nf -1 -2 -3\nl 1 2\n")});
  seeds.push_back({"a.ply", read_bytes(model("PLY/cube.ply"))});
  seeds.push_back({"b.ply", read_bytes(model("PLY/cube_binary.ply"))});
  seeds.push_back({"a.stl", read_bytes(model("STL/triangle_with_two_solids.stl"))});
  {
    std::string stl(84, '\0');
    stl[80] = 12;
    for (int t = 0; t < 12; ++t) {
      stl += std::string(12, '\0');
      for (int k = 0; k < 3; ++k) stl.append(reinterpret_cast<const char*>(&kCubePos[3 * kCubeIdx[3 * t + k]]), 12);
      stl += std::string(2, '\0');
    }
    seeds.push_back({"b.stl", text(stl)});
  }
  seeds.push_back({"h.glb", hierarchy_glb()});
  seeds.push_back({"d.glb", draco_glb()});

  std::mt19937 rng(12345);
  int imported = 0, rejected = 0, through_writer = 0;
  for (const Seed& seed : seeds) {
    for (int variant = 0; variant < 60; ++variant) {
      std::vector<uint8_t> b = seed.bytes;
      switch (variant % 5) {
        case 0:  // flip a few bits
          for (int k = 0, n = 1 + int(rng() % 4); k < n; ++k) b[rng() % b.size()] ^= uint8_t(1u << (rng() % 8));
          break;
        case 1:  // truncate
          b.resize(rng() % b.size());
          break;
        case 2: {  // a 32-bit word set to an extreme
          if (b.size() >= 4) {
            const uint32_t vals[] = {0u, 0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u, uint32_t(b.size() * 3)};
            const uint32_t v = vals[rng() % 5];
            std::memcpy(&b[rng() % (b.size() - 3)], &v, 4);
          }
          break;
        }
        case 3: {  // replace a digit by another character
          std::vector<size_t> digits;
          for (size_t i = 0; i < b.size(); ++i)
            if (b[i] >= '0' && b[i] <= '9') digits.push_back(i);
          const char subst[] = "09-.e+ 5\n";
          if (!digits.empty()) b[digits[rng() % digits.size()]] = uint8_t(subst[rng() % (sizeof subst - 1)]);
          break;
        }
        default: {  // duplicate or delete a slice
          const size_t at = rng() % b.size(), n = 1 + rng() % 16;
          if (rng() % 2) {
            std::vector<uint8_t> slice(b.begin() + at, b.begin() + std::min(b.size(), at + n));
            b.insert(b.begin() + at, slice.begin(), slice.end());
          } else {
            b.erase(b.begin() + at, b.begin() + std::min(b.size(), at + n));
          }
        }
      }
      const fs::path p = dir / seed.name;
      write_bytes(p, b);
      const std::string label = seed.name + " variant " + std::to_string(variant);
      ImportSink sink;
      sink.add_object = [&](const std::string&, ParsedMesh& m) {
        ASSERT_EQ(m.positions.size() % 3, 0u) << label;
        ASSERT_EQ(m.indices.size() % 3, 0u) << label;
        for (float f : m.positions) ASSERT_TRUE(std::isfinite(f)) << label;
        for (uint32_t i : m.indices) ASSERT_LT(i, m.vertex_count()) << label;
      };
      try {
        parse_file(p, format_from_extension(p), sink);
        ++imported;
      } catch (const ImportError& e) {
        ++rejected;
        EXPECT_NE(std::string(e.what()).find(seed.name), std::string::npos) << label << ": " << e.what();
      } catch (const std::exception& e) {
        ADD_FAILURE() << label << ": " << typeid(e).name() << ": " << e.what();
      }
      // Every 6th variant all the way through the writer.
      if (variant % 6 == 0) {
        TempDir out("mutate_out");
        ++through_writer;
        try {
          import({p}, out / "pkg");
          EXPECT_NO_THROW(data_tools::check_package(out / "pkg")) << label;
        } catch (const ImportError&) {
          EXPECT_TRUE(out.entries().empty()) << label;
        } catch (const std::exception& e) {
          ADD_FAILURE() << label << " (writer): " << e.what();
        }
      }
    }
  }
  std::printf("[ mutation ] %d variants parsed, %d rejected with ImportError, %d through the writer\n", imported,
              rejected, through_writer);
  EXPECT_GT(rejected, 50);
  EXPECT_GT(imported, 20);
}

}  // namespace
