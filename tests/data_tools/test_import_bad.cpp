// Hostile and broken import input (docs/architecture.md §6): each file throws
// ImportError naming the file and leaves nothing behind.
#include "import_test_support.hpp"

using namespace import_test;

namespace {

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

}  // namespace
