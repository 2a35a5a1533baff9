// Box meshes of the vgr tests: 8 corners, 12 triangles wound outward, corner
// c at (x, y, z) = (c & 1, c >> 1 & 1, c >> 2 & 1) of the box. The unit cube
// [o, o + 1]^3 is the object of the CPU-only scenes (test_vgr_planner.cpp,
// test_culling.cpp); any box serves the ground-truth refit test
// (test_dynamics.cpp). Header-only test code; no GL.
#pragma once

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace vgr_test {

struct BoxMesh {
  std::vector<float> positions;   // xyz per corner
  std::vector<uint32_t> indices;  // three per triangle
};

inline std::vector<uint32_t> box_triangles() {
  return {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
}

// [lo, hi]: each corner takes lo's or hi's coordinates as they are.
inline BoxMesh box_mesh(glm::vec3 lo, glm::vec3 hi) {
  BoxMesh m;
  for (int c = 0; c < 8; ++c)
    m.positions.insert(m.positions.end(), {c & 1 ? hi.x : lo.x, c & 2 ? hi.y : lo.y, c & 4 ? hi.z : lo.z});
  m.indices = box_triangles();
  return m;
}

// [o, o + 1]^3, corners o + (0 or 1) per axis.
inline BoxMesh unit_box_mesh(glm::vec3 o) {
  BoxMesh m;
  for (int c = 0; c < 8; ++c) {
    const glm::vec3 v = o + glm::vec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    m.positions.insert(m.positions.end(), {v.x, v.y, v.z});
  }
  m.indices = box_triangles();
  return m;
}

}  // namespace vgr_test
