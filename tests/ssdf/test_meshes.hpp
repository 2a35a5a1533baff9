// Analytic test geometry shared by the ssdf tests (ground truth, sub-pixel
// refinement): a growing triangle soup with quads, boxes and UV spheres,
// wound so that the front (CCW) side faces outward, plus the square test
// camera. Header-only, test code.
#pragma once

#include <ssdf/camera.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/constants.hpp>

#include <cmath>
#include <cstdint>
#include <vector>

namespace ssdf_test {

struct MeshBuilder {
  std::vector<float> pos;       // xyz per vertex
  std::vector<uint32_t> idx;    // three per triangle

  uint32_t vertex(const glm::vec3& p) {
    pos.insert(pos.end(), {p.x, p.y, p.z});
    return uint32_t(pos.size() / 3 - 1);
  }
  // Corner, corner+u, corner+u+v, corner+v; the front side is u x v.
  void quad(const glm::vec3& c, const glm::vec3& u, const glm::vec3& v) {
    uint32_t a = vertex(c), b = vertex(c + u), d = vertex(c + u + v), e = vertex(c + v);
    idx.insert(idx.end(), {a, b, d, a, d, e});
  }
  // Axis-aligned box [lo, hi], faces outward.
  void box(const glm::vec3& lo, const glm::vec3& hi) {
    const glm::vec3 s = hi - lo, X(s.x, 0, 0), Y(0, s.y, 0), Z(0, 0, s.z);
    quad(lo, Y, X);      // z = lo (normal -z)
    quad(lo + Z, X, Y);  // z = hi
    quad(lo, Z, Y);      // x = lo
    quad(lo + X, Y, Z);  // x = hi
    quad(lo, X, Z);      // y = lo
    quad(lo + Y, Z, X);  // y = hi
  }
  // nlat x nlon UV sphere, poles on the y axis.
  void uv_sphere(const glm::vec3& c, float r, int nlat, int nlon) {
    uint32_t base = uint32_t(pos.size() / 3);
    for (int i = 0; i <= nlat; ++i) {
      float th = glm::pi<float>() * float(i) / float(nlat);
      for (int j = 0; j <= nlon; ++j) {
        float ph = 2.0f * glm::pi<float>() * float(j) / float(nlon);
        vertex(c + r * glm::vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
      }
    }
    auto at = [&](int i, int j) { return base + uint32_t(i * (nlon + 1) + j); };
    for (int i = 0; i < nlat; ++i)
      for (int j = 0; j < nlon; ++j) {
        // Outward CCW: (i,j) -> (i,j+1) -> (i+1,j) seen from outside.
        idx.insert(idx.end(), {at(i, j), at(i, j + 1), at(i + 1, j)});
        idx.insert(idx.end(), {at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)});
      }
  }
};

// A w x h camera (square when h = 0) at pos looking at target, near 0.05, far 100.
inline ssdf::Camera camera(glm::vec3 pos, glm::vec3 target, int w, int h = 0, float fov = 60.0f) {
  ssdf::Camera c;
  c.position = pos;
  c.target = target;
  c.width = w;
  c.height = h > 0 ? h : w;
  c.fov_y_deg = fov;
  c.near = 0.05f;
  c.far = 100.0f;
  return c;
}

}  // namespace ssdf_test
