// Shared by the CAD importer tests (test_import_step*.cpp, test_import_ifc.cpp):
// STEP authoring (step_author.hpp), the minimum distance between two
// imported objects (Embree closest points, ssdf::reference), and the
// interpreter of the project's virtual environment.
#pragma once

#include "import_test_support.hpp"

#include <ssdf/reference/groundtruth.hpp>

#include "step_author.hpp"

namespace cad_test {

using namespace import_test;
using namespace step_author;

// Minimum distance between objects a and b of a package: every stored
// vertex of one against the other's triangles, both ways (exact closest
// points on triangles, Embree). Vertices lie on the tessellated surfaces, so
// this is the distance of the stored meshes up to the vertex sampling; for
// the flat faces and cylinder sides of the tests the closest points are
// vertices or lie on a face of the other mesh.
inline double min_distance(const vgr::Package& pkg, uint32_t a, uint32_t b) {
  auto vertices_and_scene = [&](uint32_t from, uint32_t to, std::vector<glm::vec3>& points) {
    ssdf::GroundTruthScene scene(1);
    for (uint32_t c : pkg.manifest().objects[to - 1].chunks) {
      vgr::ChunkMesh m = pkg.load_chunk(c);
      scene.add_mesh(to, m.positions, m.indices, pkg.manifest().objects[to - 1].transform);
    }
    for (uint32_t c : pkg.manifest().objects[from - 1].chunks) {
      vgr::ChunkMesh m = pkg.load_chunk(c);
      const glm::mat4& t = pkg.manifest().objects[from - 1].transform;
      for (size_t v = 0; v < m.vertex_count(); ++v)
        points.push_back(glm::vec3(t * glm::vec4(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2], 1)));
    }
    scene.commit();
    return scene;
  };
  double best = std::numeric_limits<double>::infinity();
  for (auto [from, to] : {std::pair{a, b}, std::pair{b, a}}) {
    std::vector<glm::vec3> points;
    ssdf::GroundTruthScene scene = vertices_and_scene(from, to, points);
    for (const ssdf::PointQueryResult& r : scene.query_points(points, std::numeric_limits<float>::infinity(), 0, {}, 1))
      best = std::min(best, double(r.distance));
  }
  return best;
}

inline uint32_t object_named(const vgr::Manifest& m, const std::string& name) {
  for (const vgr::ObjectInfo& o : m.objects)
    if (o.name == name) return o.id;
  ADD_FAILURE() << "no object named '" << name << "'";
  return 1;
}

// The project's virtual environment with ifcopenshell (scripts/install-deps.sh).
inline std::string venv_python() {
  if (const char* p = std::getenv("SSDF_IFC_PYTHON")) return p;
  return std::string(SSDF_SOURCE_DIR) + "/.venv/bin/python3";
}

}  // namespace cad_test
