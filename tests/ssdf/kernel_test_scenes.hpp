// kernel_test_scenes.hpp — shared by the kernel tests (test_kernels*.cpp):
// analytic scenes ray cast on the CPU into a fragment buffer (one fragment per
// intersection, view space = world space), the kernels under test, and a
// brute-force CPU reference over all fragments.
#pragma once

#include "gl_test_context.hpp"

#include <ssdf/abuffer.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/kernels.hpp>

#include <gtest/gtest.h>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace ssdf;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

DistanceKernels& kernels() {
  static DistanceKernels k(ssdf_test::gl_context());
  return k;
}

// ---------------------------------------------------------------------------
// Analytic scenes
// ---------------------------------------------------------------------------

struct Shape {
  enum Kind { Quad, Sphere, Box } kind = Quad;
  uint32_t id = 1;
  glm::vec3 c{0.0f};                 // quad centre / sphere centre
  glm::vec3 n{0, 0, 1}, u{1, 0, 0}, v{0, 1, 0};  // quad normal and in-plane axes
  float hu = 1, hv = 1;              // quad half extents
  float r = 1;                       // sphere radius
  glm::vec3 lo{-1.0f}, hi{1.0f};     // axis-aligned box
};

Shape quad(uint32_t id, glm::vec3 c, glm::vec3 n, glm::vec3 u, float hu, float hv) {
  Shape s;
  s.kind = Shape::Quad;
  s.id = id;
  s.c = c;
  s.n = glm::normalize(n);
  s.u = glm::normalize(u - glm::dot(u, s.n) * s.n);
  s.v = glm::cross(s.n, s.u);
  s.hu = hu;
  s.hv = hv;
  return s;
}
Shape sphere(uint32_t id, glm::vec3 c, float r) {
  Shape s;
  s.kind = Shape::Sphere;
  s.id = id;
  s.c = c;
  s.r = r;
  return s;
}
Shape box(uint32_t id, glm::vec3 lo, glm::vec3 hi) {
  Shape s;
  s.kind = Shape::Box;
  s.id = id;
  s.lo = lo;
  s.hi = hi;
  return s;
}

struct Hit {
  double t;
  glm::dvec3 normal;  // outward (quads: s.n)
};

void intersect(const Shape& s, glm::dvec3 d, std::vector<Hit>& hits) {
  if (s.kind == Shape::Quad) {
    glm::dvec3 n(s.n), c(s.c);
    double dn = glm::dot(d, n);
    if (std::fabs(dn) < 1e-12) return;
    double t = glm::dot(c, n) / dn;
    glm::dvec3 h = t * d - c;
    if (std::fabs(glm::dot(h, glm::dvec3(s.u))) <= s.hu && std::fabs(glm::dot(h, glm::dvec3(s.v))) <= s.hv)
      hits.push_back({t, n});
  } else if (s.kind == Shape::Sphere) {
    glm::dvec3 c(s.c);
    double a = glm::dot(d, d), b = -2.0 * glm::dot(d, c), cc = glm::dot(c, c) - double(s.r) * s.r;
    double disc = b * b - 4 * a * cc;
    if (disc <= 0) return;
    for (double sg : {-1.0, 1.0}) {
      double t = (-b + sg * std::sqrt(disc)) / (2 * a);
      hits.push_back({t, glm::normalize(t * d - c)});
    }
  } else {
    double t0 = -1e30, t1 = 1e30;
    int a0 = 0, a1 = 0;
    double s0 = 0, s1 = 0;
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(d[a]) < 1e-15) {
        if (0.0 < s.lo[a] || 0.0 > s.hi[a]) return;
        continue;
      }
      double ta = s.lo[a] / d[a], tb = s.hi[a] / d[a];
      double na = -1, nb = 1;
      if (ta > tb) {
        std::swap(ta, tb);
        std::swap(na, nb);
      }
      if (ta > t0) { t0 = ta; a0 = a; s0 = na; }
      if (tb < t1) { t1 = tb; a1 = a; s1 = nb; }
    }
    if (t0 >= t1) return;
    glm::dvec3 n0(0.0), n1(0.0);
    n0[a0] = s0;
    n1[a1] = s1;
    hits.push_back({t0, n0});
    hits.push_back({t1, n1});
  }
}

ViewParams make_test_view(int w, int h, int guard = 0, float fov = 60.0f) {
  Camera cam;
  cam.position = {0, 0, 0};
  cam.target = {0, 0, -1};
  cam.up = {0, 1, 0};
  cam.fov_y_deg = fov;
  cam.near = 0.05f;
  cam.far = 100.0f;
  cam.width = w;
  cam.height = h;
  return make_view(cam, guard);
}

// Rasterises shapes at every buffer pixel centre: one fragment per hit.
FragmentBufferData build_scene(const ViewParams& view, const std::vector<Shape>& shapes) {
  FragmentBufferData d;
  d.width = view.buffer_width();
  d.height = view.buffer_height();
  d.offsets.push_back(0);
  std::vector<glm::vec4> normals(size_t(d.width) * d.height, glm::vec4(0, 0, 1, 0));
  for (int j = 0; j < d.height; ++j)
    for (int i = 0; i < d.width; ++i) {
      glm::dvec3 dir(view.view_position(float(i), float(j), 1.0f));
      double best_t = 1e30;
      glm::dvec3 best_n(0, 0, 1);
      for (const Shape& s : shapes) {
        std::vector<Hit> hits;
        intersect(s, dir, hits);
        for (const Hit& h : hits) {
          if (h.t < view.near || h.t > view.far) continue;
          bool front = glm::dot(h.normal, dir) < 0.0;
          d.fragments.push_back({float(h.t), s.id | (front ? kFrontFacingBit : 0u)});
          if (h.t < best_t) {
            best_t = h.t;
            best_n = front ? h.normal : -h.normal;
          }
        }
      }
      normals[size_t(j) * d.width + i] = glm::vec4(glm::vec3(best_n), 0.0f);
      d.offsets.push_back(uint32_t(d.fragments.size()));
    }
  derive_visible_surface(d);
  d.visible_normal = normals;
  return d;
}

// ---------------------------------------------------------------------------
// Runs and references
// ---------------------------------------------------------------------------

struct Result {
  std::vector<float> d;
  std::vector<uint32_t> id;
};

Result run(const FragmentBuffer& fb, const ViewParams& view, KernelParams p, bool refine = false) {
  kernels().run(fb, view, p, refine);
  return {kernels().read_distance(), kernels().read_nearest_id()};
}

// The references here are the image-space minimum of docs/architecture.md §2, so the
// sub-pixel refinement (on by default for exact-image/grid) is off;
// tests/ssdf/test_subpixel.cpp checks it.
KernelParams params(KernelType k, float radius, int samples = 64) {
  KernelParams p;
  p.kernel = k;
  p.subpixel = false;
  p.radius_m = radius;
  p.samples = samples;
  return p;
}

bool in_set(const std::vector<uint32_t>& set, uint32_t id) {
  return set.empty() || std::find(set.begin(), set.end(), id) != set.end();
}

// Brute force over every fragment of the buffer, in double (docs/architecture.md §2).
Result reference(const FragmentBufferData& d, const ViewParams& view, float radius,
                 const std::vector<uint32_t>& query = {}, const std::vector<uint32_t>& env = {}) {
  Result r;
  r.d.assign(size_t(view.width) * view.height, std::numeric_limits<float>::quiet_NaN());
  r.id.assign(r.d.size(), 0);
  std::vector<glm::dvec3> pts(d.fragments.size());
  std::vector<uint32_t> ids(d.fragments.size());
  for (int j = 0; j < d.height; ++j)
    for (int i = 0; i < d.width; ++i) {
      size_t p = size_t(j) * d.width + i;
      for (uint32_t k = d.offsets[p]; k < d.offsets[p + 1]; ++k) {
        glm::dvec3 dir(view.view_position(float(i), float(j), 1.0f));
        pts[k] = dir * double(d.fragments[k].depth);
        ids[k] = d.fragments[k].id_flags & kObjectIdMask;
      }
    }
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t bp = size_t(y + view.guard_px) * d.width + (x + view.guard_px);
      size_t o = size_t(y) * view.width + x;
      uint32_t a = d.visible_id[bp];
      if (a == 0 || !in_set(query, a)) continue;
      glm::dvec3 pv = glm::dvec3(view.view_position(float(x + view.guard_px), float(y + view.guard_px), 1.0f)) *
                      double(d.visible_depth[bp]);
      double best = radius;
      uint32_t bid = 0;
      for (size_t k = 0; k < pts.size(); ++k) {
        if (ids[k] == a || !in_set(env, ids[k])) continue;
        double dist = glm::length(pts[k] - pv);
        if (dist < best) {
          best = dist;
          bid = ids[k];
        }
      }
      r.d[o] = bid ? float(best) : kInf;
      r.id[o] = bid;
    }
  return r;
}

bool same_bits(float a, float b) { return std::memcmp(&a, &b, 4) == 0; }

// GPU vs CPU reference: same NaN/inf pattern, finite values close.
void expect_matches_reference(const Result& got, const Result& ref, const char* what) {
  ASSERT_EQ(got.d.size(), ref.d.size());
  int bad = 0;
  for (size_t i = 0; i < got.d.size() && bad < 5; ++i) {
    float g = got.d[i], r = ref.d[i];
    bool ok = (std::isnan(g) && std::isnan(r)) || (std::isinf(g) && std::isinf(r)) ||
              (std::isfinite(g) && std::isfinite(r) && std::fabs(g - r) <= 2e-5f * (1.0f + r));
    // Nearly-equidistant candidates of two ids may flip in float: only a
    // differing id at a clearly different distance is wrong.
    if (!ok) {
      ++bad;
      ADD_FAILURE() << what << ": pixel " << i << " got " << g << " (id " << got.id[i] << "), reference " << r
                    << " (id " << ref.id[i] << ")";
    }
  }
}

// Many small random objects (spheres, boxes, quads), several layers deep.
std::vector<Shape> random_scene(uint32_t seed, int count) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> ux(-1.6f, 1.6f), uz(-5.0f, -2.5f), us(0.08f, 0.35f), ua(-1.0f, 1.0f);
  std::vector<Shape> shapes;
  for (int k = 0; k < count; ++k) {
    glm::vec3 c(ux(rng), ux(rng) * 0.9f, uz(rng));
    float s = us(rng);
    uint32_t id = uint32_t(k + 1);
    switch (k % 3) {
      case 0: shapes.push_back(sphere(id, c, s)); break;
      case 1: shapes.push_back(box(id, c - s, c + glm::vec3(s, 0.7f * s, 1.3f * s))); break;
      default:
        shapes.push_back(quad(id, c, glm::vec3(ua(rng), ua(rng), 1.0f), glm::vec3(1, ua(rng), 0), s * 1.5f, s));
    }
  }
  return shapes;
}

}  // namespace
