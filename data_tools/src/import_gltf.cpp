// glTF 2.0 importer (.gltf and .glb): tinygltf for the container and the
// buffers, our own validation of every reference the geometry path follows,
// libdraco for KHR_draco_mesh_compression. Spec: Khronos glTF 2.0
// (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html), §3.5 (nodes
// and hierarchy, TRS = T * R * S), §3.6.2 (accessors, byteStride, sparse),
// §3.7.2.1 (primitive modes); KHR_draco_mesh_compression README (the
// primitive's accessors carry no bufferView; the Draco bufferView holds the
// mesh, attributes are found by Draco unique id).
//
// [SECTION] index
//   container   import_gltf_container.cpp: GLB header checks, JSON pre-pass
//   accessors   import_gltf_mesh.cpp: bounds-checked reads (strides, sparse,
//               normalised ints)
//   primitives  import_gltf_mesh.cpp: POSITION + indices, modes -> triangle
//               lists; import_gltf_draco.cpp: Draco
//   hierarchy   here: scene roots, depth-first, world matrices, one object
//               per node
#include "import_gltf_internal.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <cmath>
#include <map>
#include <set>

namespace data_tools::import_detail {

namespace {

namespace fs = std::filesystem;
using gltf::Ctx;
using gltf::LocalMesh;

// ---- [SECTION] hierarchy ---------------------------------------------------

glm::dmat4 local_matrix(const Ctx& c, int n) {
  const tinygltf::Node& node = c.model.nodes[size_t(n)];
  const std::string where = "node " + std::to_string(n);
  auto finite = [&](const std::vector<double>& v, const char* what) {
    for (double d : v)
      if (!std::isfinite(d)) fail(c.file, where + ": " + what + " has a non-finite value");
  };
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16)
      fail(c.file, where + ": matrix has " + std::to_string(node.matrix.size()) + " values, expected 16");
    finite(node.matrix, "matrix");
    return glm::make_mat4(node.matrix.data());  // column-major, as glTF
  }
  glm::dmat4 m(1.0);
  if (!node.translation.empty()) {
    if (node.translation.size() != 3) fail(c.file, where + ": translation must have 3 values");
    finite(node.translation, "translation");
    m = glm::translate(glm::dmat4(1.0), glm::dvec3(node.translation[0], node.translation[1], node.translation[2]));
  }
  if (!node.rotation.empty()) {
    if (node.rotation.size() != 4) fail(c.file, where + ": rotation must have 4 values");
    finite(node.rotation, "rotation");
    glm::dquat q(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);  // glTF: x, y, z, w
    const double len = glm::length(q);
    if (!(len > 1e-12)) fail(c.file, where + ": rotation quaternion has zero length");
    m = m * glm::mat4_cast(q / len);
  }
  if (!node.scale.empty()) {
    if (node.scale.size() != 3) fail(c.file, where + ": scale must have 3 values");
    finite(node.scale, "scale");
    m = glm::scale(m, glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
  }
  return m;
}

}  // namespace

void parse_gltf(const std::string& file, const fs::path& path, std::span<const uint8_t> bytes, ImportSink& sink) {
  const tinygltf::Model model = gltf::load_model(file, path, bytes);
  const Ctx c{file, model, bytes.size()};

  // Extensions that change how geometry is stored must be understood.
  static const std::set<std::string> kGeometryExtensionsOk = {"KHR_draco_mesh_compression", "KHR_mesh_quantization"};
  for (const std::string& e : model.extensionsRequired) {
    const bool cosmetic = e.rfind("KHR_materials_", 0) == 0 || e.rfind("KHR_texture_", 0) == 0 ||
                          e == "KHR_lights_punctual" || e.rfind("EXT_texture_", 0) == 0;
    if (!cosmetic && !kGeometryExtensionsOk.count(e))
      fail(file, "requires extension " + e + ", which this importer does not support");
  }

  // Roots: the default scene, else every node that is nobody's child.
  const size_t nn = model.nodes.size();
  std::vector<int> parents(nn, 0);
  for (size_t n = 0; n < nn; ++n)
    for (int ch : model.nodes[n].children) {
      if (ch < 0 || size_t(ch) >= nn)
        fail(file, "node " + std::to_string(n) + ": child " + std::to_string(ch) + " does not exist (" +
                       std::to_string(nn) + " nodes)");
      if (++parents[size_t(ch)] > 1) fail(file, "node " + std::to_string(ch) + " has more than one parent");
    }
  std::vector<int> roots;
  if (model.defaultScene >= 0 || !model.scenes.empty()) {
    const int s = model.defaultScene >= 0 ? model.defaultScene : -1;
    if (s >= 0 && size_t(s) >= model.scenes.size())
      fail(file, "default scene " + std::to_string(s) + " does not exist (" + std::to_string(model.scenes.size()) +
                     " scenes)");
    if (s >= 0) roots = model.scenes[size_t(s)].nodes;
  }
  if (roots.empty() && model.defaultScene < 0)
    for (size_t n = 0; n < nn; ++n)
      if (parents[n] == 0) roots.push_back(static_cast<int>(n));
  for (int r : roots)
    if (r < 0 || size_t(r) >= nn)
      fail(file, "scene node " + std::to_string(r) + " does not exist (" + std::to_string(nn) + " nodes)");

  // Depth-first, children in order: the object order (ids) is the document
  // order of the tree. Count mesh nodes and mesh uses first (progress, cache).
  std::vector<int> order;
  {
    std::vector<char> seen(nn, 0);
    std::vector<int> stack(roots.rbegin(), roots.rend());
    while (!stack.empty()) {
      const int n = stack.back();
      stack.pop_back();
      if (seen[size_t(n)]) fail(file, "node " + std::to_string(n) + " is reached twice (glTF nodes must form trees)");
      seen[size_t(n)] = 1;
      order.push_back(n);
      const auto& ch = model.nodes[size_t(n)].children;
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
    }
  }
  std::vector<uint32_t> uses(model.meshes.size(), 0);
  uint32_t mesh_nodes = 0;
  for (int n : order) {
    const int m = model.nodes[size_t(n)].mesh;
    if (m < 0) continue;
    if (size_t(m) >= model.meshes.size())
      fail(file, "node " + std::to_string(n) + ": mesh " + std::to_string(m) + " does not exist (" +
                     std::to_string(model.meshes.size()) + " meshes)");
    ++uses[size_t(m)];
    ++mesh_nodes;
  }

  // World matrices in the same depth-first order, then one object per node
  // with a mesh. Meshes used by several nodes are decoded once and kept
  // until their last use.
  std::vector<glm::dmat4> world(nn, glm::dmat4(1.0));
  std::vector<int> parent_of(nn, -1);
  for (size_t n = 0; n < nn; ++n)
    for (int ch : model.nodes[n].children) parent_of[size_t(ch)] = static_cast<int>(n);
  std::map<int, LocalMesh> cache;
  ProgressThrottle progress(sink);
  const std::string short_name = path.filename().string();
  uint32_t done = 0;
  for (int n : order) {
    const int p = parent_of[size_t(n)];
    world[size_t(n)] = (p >= 0 ? world[size_t(p)] : glm::dmat4(1.0)) * local_matrix(c, n);
    const tinygltf::Node& node = model.nodes[size_t(n)];
    if (node.mesh < 0) continue;
    ++done;
    if (progress.due() || done == mesh_nodes)
      progress(short_name + ": node " + std::to_string(done) + "/" + std::to_string(mesh_nodes), done == mesh_nodes);

    auto it = cache.find(node.mesh);
    if (it == cache.end()) it = cache.emplace(node.mesh, gltf::build_mesh(c, node.mesh)).first;
    const LocalMesh& local = it->second;
    sink.skipped_primitives += local.skipped;

    const glm::dmat4& M = world[size_t(n)];
    ParsedMesh mesh;
    mesh.positions.resize(local.positions.size());
    for (size_t v = 0; v < local.positions.size() / 3; ++v) {
      const glm::dvec4 w = M * glm::dvec4(local.positions[3 * v], local.positions[3 * v + 1],
                                          local.positions[3 * v + 2], 1.0);
      for (int k = 0; k < 3; ++k) {
        const float f = static_cast<float>(w[k]);
        if (!std::isfinite(f))
          fail(file, "node " + std::to_string(n) + ": vertex " + std::to_string(v) +
                         " is not finite after the node transform");
        mesh.positions[3 * v + k] = f;
      }
    }
    mesh.indices = local.indices;
    if (--uses[size_t(node.mesh)] == 0) cache.erase(it);

    std::string name = node.name;
    if (name.empty()) name = model.meshes[size_t(node.mesh)].name;
    if (name.empty()) name = "node" + std::to_string(n);
    if (mesh.indices.empty()) {
      sink.notes.push_back("node " + std::to_string(n) + " (" + name + "): mesh without triangles, no object");
      continue;
    }
    sink.add_object(name, mesh);
  }
  if (roots.empty() && nn > 0) sink.notes.push_back("the default scene has no nodes");
}

}  // namespace data_tools::import_detail
