// Shared by the importer tests (test_import_*.cpp): temp dirs, file I/O,
// import-and-expect-rejection, a GLB builder, synthetic glTF documents (a TRS
// hierarchy, our own Draco encoding) and package readers.
#pragma once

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

namespace import_test {

namespace fs = std::filesystem;
using data_tools::ImportError;
using data_tools::ImportOptions;
using data_tools::ImportReport;
using nlohmann::json;

inline std::string model(const std::string& rel) { return std::string(SSDF_TESTMODELS_DIR) + "/" + rel; }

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

inline std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), {});
}
inline void write_bytes(const fs::path& p, std::span<const uint8_t> b) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}
inline void write_text(const fs::path& p, const std::string& s) {
  write_bytes(p, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size()));
}

inline ImportReport import(const std::vector<fs::path>& in, const fs::path& out,
                           std::vector<std::string>* progress = nullptr) {
  ImportOptions opt;
  return data_tools::import_files(in, out, opt, [&](const std::string& m) {
    if (progress) progress->push_back(m);
  });
}

// Imports a file expected to be bad: ImportError naming the file, and the
// directory that would have held the package stays empty (no package, no
// temporary directory). Returns the message.
inline std::string expect_rejected(const fs::path& input, const std::string& must_contain = "") {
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
inline std::vector<uint8_t> make_glb(const json& doc, std::vector<uint8_t> bin) {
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
inline void append(std::vector<uint8_t>& b, const std::vector<T>& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(v.data());
  b.insert(b.end(), p, p + v.size() * sizeof(T));
}

// Unit cube [0,1]^3: 8 vertices, 12 triangles.
inline const std::vector<float> kCubePos = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
inline const std::vector<uint32_t> kCubeIdx = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                        2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3};

// A GLB with a hierarchy: A (translation 10,0,0) -> B (rotation 90° about
// +Z, scale 2, mesh 0 "cube"), C (matrix: translation 0,5,0, mesh 0 again:
// instancing), D (mesh 1: a POINTS primitive only, plus nothing else).
// Mesh 0 also carries a POINTS primitive that must be skipped.
inline json hierarchy_doc(size_t pos_bytes, size_t idx_bytes) {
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

inline std::vector<uint8_t> hierarchy_glb() {
  std::vector<uint8_t> bin;
  append(bin, kCubePos);
  append(bin, kCubeIdx);
  return make_glb(hierarchy_doc(kCubePos.size() * 4, kCubeIdx.size() * 4), bin);
}

// A GLB whose only primitive is KHR_draco_mesh_compression, encoded by our
// own codec (vgr::encode_chunk: POSITION is Draco attribute unique id 0).
inline std::vector<uint8_t> draco_glb() {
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
inline json glb_json(const std::vector<uint8_t>& glb) {
  uint32_t len;
  std::memcpy(&len, glb.data() + 12, 4);
  return json::parse(glb.begin() + 20, glb.begin() + 20 + len);
}

// Local matrix of a glTF node (matrix or TRS), for the expectations.
inline glm::dmat4 node_matrix(const json& node) {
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
inline std::vector<std::pair<int, glm::dmat4>> mesh_nodes(const json& doc) {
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

inline double triangle_area_sum(const vgr::Package& pkg) {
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

inline void expect_box(const vgr::Aabb& b, glm::vec3 lo, glm::vec3 hi, float tol, const std::string& what) {
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(b.min[k], lo[k], tol) << what << " min[" << k << "]";
    EXPECT_NEAR(b.max[k], hi[k], tol) << what << " max[" << k << "]";
  }
}

}  // namespace import_test
