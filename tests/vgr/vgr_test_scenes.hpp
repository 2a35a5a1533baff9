// Shared scenes and helpers of the renderer's GL tests (test_vgr_conservative,
// test_vgr_streaming, test_vgr_dynamic): generated packages (pillars, the
// factory), cameras, requests and image comparisons.
#pragma once

#include "ssdf/gl_test_context.hpp"

#include <data_tools/factory.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/camera.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>
#include <unistd.h>

namespace vgr_test {

namespace fs = std::filesystem;

inline fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("ssdf_vgr_" + name + "_" + std::to_string(::getpid()));
}

// Box [lo, hi] with each face split into n x n quads (2 n^2 triangles per
// face), outward winding.
inline void add_box(std::vector<float>& p, std::vector<uint32_t>& idx, glm::vec3 lo, glm::vec3 hi, int n) {
  auto face = [&](glm::vec3 o, glm::vec3 u, glm::vec3 v) {
    const uint32_t base = uint32_t(p.size() / 3);
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        glm::vec3 q = o + u * (float(i) / n) + v * (float(j) / n);
        p.insert(p.end(), {q.x, q.y, q.z});
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        uint32_t a = base + uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
        idx.insert(idx.end(), {a, b, d, a, d, c});
      }
  };
  const glm::vec3 e = hi - lo;
  const glm::vec3 X(e.x, 0, 0), Y(0, e.y, 0), Z(0, 0, e.z);
  face(lo, Y, X);                  // -z
  face(lo + Z, X, Y);              // +z
  face(lo, Z, Y);                  // -x
  face(lo + X, Y, Z);              // +x
  face(lo, X, Z);                  // -y
  face(lo + Y, Z, X);              // +y
}

// `rows` x `cols` pillars 0.6 x 2 x 0.6 m, 2 m apart on the floor plane, one
// object (and, at subdivision n, one chunk) each.
inline fs::path pillar_package(const std::string& name, int rows, int cols, int n) {
  fs::path dir = temp_path(name);
  fs::remove_all(dir);
  data_tools::PackageWriter w(dir, {});
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      std::vector<float> p;
      std::vector<uint32_t> idx;
      glm::vec3 o(2.0f * c, 0.0f, -2.0f * r);
      add_box(p, idx, o, o + glm::vec3(0.6f, 2.0f, 0.6f), n);
      w.add_mesh(w.add_object("pillar_" + std::to_string(r) + "_" + std::to_string(c)), p, idx);
    }
  w.commit();
  return dir;
}

struct Dir {
  fs::path path;
  ~Dir() { fs::remove_all(path); }
};

inline bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

inline size_t count_finite(const std::vector<float>& d) {
  size_t n = 0;
  for (float v : d) n += std::isfinite(v);
  return n;
}

inline vgr::RenderRequest grid_request(const ssdf::Camera& cam, float radius) {
  vgr::RenderRequest r;
  r.camera = cam;
  r.params.kernel = ssdf::KernelType::Grid;
  r.params.radius_m = radius;
  r.abuffer = ssdf::ABufferMode::TwoPass;
  return r;
}

inline ssdf::Camera camera(glm::vec3 pos, glm::vec3 target, int w, int h, float far = 200.0f, float fov = 60.0f) {
  ssdf::Camera c;
  c.position = pos;
  c.target = target;
  c.width = w;
  c.height = h;
  c.far = far;
  c.fov_y_deg = fov;
  c.near = 0.05f;
  return c;
}

// One generated factory shared by the tests that only read it (~40k triangles).
class VgrFactory : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new Dir{temp_path("factory")};
    fs::remove_all(dir_->path);
    data_tools::FactoryOptions opt;
    opt.target_triangles = 40000;
    opt.seed = 7;
    data_tools::generate_factory(dir_->path, opt);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  inline static Dir* dir_ = nullptr;
};

}  // namespace vgr_test
