// test_kernels.cpp — SSDF distance kernels (docs/architecture.md §2, §4) on llvmpipe.
//
// Scenes are built analytically on the CPU: a ray per buffer pixel through
// quads, spheres and boxes in view space (the camera sits at the origin and
// looks down -Z, so view space = world space and a ray hit at parameter t
// has linear depth t), every intersection one fragment. The distances are
// then checked against closed forms, a brute-force CPU reference over all
// fragments, and each other (grid == exact-image bit for bit).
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

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

TEST(FragmentBuffer, RoundTripAcrossBindings) {
  ssdf_test::gl_context();
  ViewParams view = make_test_view(48, 32);
  FragmentBufferData d = build_scene(view, random_scene(7, 30));
  ASSERT_GT(d.fragments.size(), 100u);
  // 64-byte bindings: 8 records each, many bindings -> too many: must throw.
  EXPECT_THROW(upload_fragment_buffer(d, 64), std::invalid_argument);
  long long per_binding = 8;
  while (per_binding * 4 < (long long)d.fragments.size()) per_binding *= 2;
  FragmentBuffer fb = upload_fragment_buffer(d, per_binding * 8);
  EXPECT_GE(fb.fragment_bindings, 2);
  EXPECT_EQ(fb.fragment_count, d.fragments.size());
  FragmentBufferData e = download_fragment_buffer(fb);
  EXPECT_EQ(e.offsets, d.offsets);
  ASSERT_EQ(e.fragments.size(), d.fragments.size());
  for (size_t i = 0; i < d.fragments.size(); ++i) {
    EXPECT_TRUE(same_bits(e.fragments[i].depth, d.fragments[i].depth));
    EXPECT_EQ(e.fragments[i].id_flags, d.fragments[i].id_flags);
  }
  EXPECT_EQ(e.visible_id, d.visible_id);
  for (size_t i = 0; i < d.visible_depth.size(); ++i) EXPECT_TRUE(same_bits(e.visible_depth[i], d.visible_depth[i]));

  // Kernels read through every binding (the SSBO variants) the same numbers
  // as through the texture-buffer views of a single binding (common.glsl).
  FragmentBuffer one = upload_fragment_buffer(d);
  EXPECT_EQ(one.fragment_bindings, 1);
  for (KernelType k : {KernelType::ExactImage, KernelType::Grid, KernelType::Halton, KernelType::XRay,
                       KernelType::Directed}) {
    KernelParams p = params(k, 0.8f, 16);
    if (k == KernelType::Grid) p.subpixel = true;
    Result a = run(fb, view, p);
    Result b = run(one, view, p);
    int finite = 0;
    for (size_t i = 0; i < a.d.size(); ++i) {
      EXPECT_TRUE(same_bits(a.d[i], b.d[i])) << to_string(k) << " pixel " << i;
      EXPECT_EQ(a.id[i], b.id[i]) << to_string(k) << " pixel " << i;
      finite += std::isfinite(a.d[i]);
    }
    EXPECT_GT(finite, 20) << to_string(k);
  }
}

TEST(FragmentBuffer, RejectsInconsistentData) {
  ssdf_test::gl_context();
  FragmentBufferData d;
  d.width = 2;
  d.height = 2;
  d.offsets = {0, 1, 1, 2, 3};
  d.fragments = {{1.0f, 1u}, {2.0f, 2u}};  // offsets claim 3
  derive_visible_surface(d);
  EXPECT_THROW(upload_fragment_buffer(d), std::invalid_argument);
  d.offsets = {0, 2, 1, 2, 2};  // decreasing
  EXPECT_THROW(upload_fragment_buffer(d), std::invalid_argument);
}

TEST(Kernels, NamesRoundTrip) {
  for (auto k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                 KernelType::Directed, KernelType::XRay, KernelType::XRayBack})
    EXPECT_EQ(kernel_from_string(to_string(k)), k);
  EXPECT_THROW(kernel_from_string("nope"), std::invalid_argument);
}

// Two parallel quads d apart, tilted 40 degrees: every pixel of one quad
// whose foot point on the other lies well inside it sees exactly d (up to
// the fragment spacing on the other quad).
TEST(Kernels, ParallelQuadsOblique) {
  ViewParams view = make_test_view(96, 96);
  const float gap = 0.25f, radius = 1.0f;
  glm::vec3 n = glm::normalize(glm::vec3(std::sin(glm::radians(40.0f)), 0.0f, std::cos(glm::radians(40.0f))));
  glm::vec3 c(0.0f, 0.0f, -3.0f);
  Shape qa = quad(1, c, n, glm::vec3(1, 0, 0), 0.9f, 0.9f);
  Shape qb = quad(2, c - gap * n, n, glm::vec3(1, 0, 0), 1.6f, 1.6f);
  FragmentBufferData d = build_scene(view, {qa, qb});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  Result gr = run(fb, view, params(KernelType::Grid, radius));
  int checked = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t a = d.visible_id[o];
      if (a == 0) {
        EXPECT_TRUE(std::isnan(ex.d[o]));
        continue;
      }
      glm::vec3 p = view.view_position(float(x), float(y), d.visible_depth[o]);
      const Shape& other = a == 1 ? qb : qa;
      glm::vec3 foot = p - glm::dot(p - other.c, other.n) * other.n;
      glm::vec3 rel = foot - other.c;
      // Fragment spacing on the other quad near the foot point (a pixel's
      // footprint divided by the obliquity), with a margin from its edges.
      float z = -foot.z;
      float spacing = 1.0f / (view.pixels_per_metre(z) * std::fabs(glm::dot(glm::normalize(foot), other.n)));
      if (std::fabs(glm::dot(rel, other.u)) > other.hu - 2 * spacing ||
          std::fabs(glm::dot(rel, other.v)) > other.hv - 2 * spacing)
        continue;
      float hi = std::sqrt(gap * gap + spacing * spacing) + 1e-4f;
      EXPECT_GE(ex.d[o], gap - 1e-4f) << x << "," << y;
      EXPECT_LE(ex.d[o], hi) << x << "," << y;
      EXPECT_EQ(ex.id[o], a == 1 ? 2u : 1u);
      ++checked;
    }
  EXPECT_GT(checked, 1500);
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i << ": " << ex.d[i] << " vs " << gr.d[i];
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
  }
}

// Sphere above a plane: a visible sphere point s is (s.y - plane) from the
// plane (its foot point is captured: inside the frustum); a visible plane
// point q is |q - c| - r from the sphere. Fragments are exact surface points,
// so no result may be below the true distance; above it by at most the local
// fragment spacing.
TEST(Kernels, SphereAbovePlane) {
  ViewParams view = make_test_view(96, 96);
  const float radius = 1.5f, plane_y = -1.0f, r = 0.6f;
  glm::vec3 c(0.2f, -0.1f, -4.0f);  // gap to the plane: 0.3
  Shape pl = quad(1, glm::vec3(0, plane_y, -5), glm::vec3(0, 1, 0), glm::vec3(1, 0, 0), 6.0f, 6.0f);
  Shape sp = sphere(2, c, r);
  FragmentBufferData d = build_scene(view, {pl, sp});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  Result gr = run(fb, view, params(KernelType::Grid, radius));
  int checked_sphere = 0, checked_plane = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t a = d.visible_id[o];
      if (a == 0) continue;
      glm::vec3 p = view.view_position(float(x), float(y), d.visible_depth[o]);
      float truth, tol;
      if (a == 2) {
        truth = p.y - plane_y;
        glm::vec3 foot(p.x, plane_y, p.z);
        float cosg = std::fabs(glm::normalize(foot).y);  // grazing view of the plane
        tol = 1.5f / (view.pixels_per_metre(-foot.z) * cosg);
        ++checked_sphere;
      } else {
        truth = glm::length(p - c) - r;
        glm::vec3 s = c + r * glm::normalize(p - c);
        float cosg = std::fabs(glm::dot(glm::normalize(s), glm::normalize(s - c)));
        if (cosg < 0.2f) continue;  // the sphere's foot point is near its silhouette: sparse samples
        tol = 1.5f / (view.pixels_per_metre(-s.z) * cosg);
        ++checked_plane;
      }
      if (truth + tol >= radius) continue;
      EXPECT_GE(ex.d[o], truth - 1e-4f) << x << "," << y << " id " << a;
      EXPECT_LE(ex.d[o], truth + tol) << x << "," << y << " id " << a;
    }
  EXPECT_GT(checked_sphere, 300);
  EXPECT_GT(checked_plane, 1000);
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i;
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
  }
}

// exact-image and grid (every cell size, naive too) against the CPU brute
// force, and grid == exact-image bit for bit, on scenes of many small
// objects several layers deep.
TEST(Kernels, GridEqualsExactImageOnRandomScenes) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    ViewParams view = make_test_view(64, 48, seed == 3 ? 6 : 0);
    FragmentBufferData d = build_scene(view, random_scene(seed, 40));
    FragmentBuffer fb = upload_fragment_buffer(d);
    const float radius = seed == 2 ? 0.3f : 0.9f;
    Result ref = reference(d, view, radius);
    Result ex = run(fb, view, params(KernelType::ExactImage, radius));
    expect_matches_reference(ex, ref, "exact-image");
    for (float fraction : {0.0f, 1.0f, 0.5f, 0.25f, 0.125f, -1.0f}) {
      KernelParams p = params(KernelType::Grid, radius);
      p.grid_naive = fraction < 0.0f;
      p.grid_cell_fraction = std::max(fraction, 0.0f);
      Result gr = run(fb, view, p);
      int mismatches = 0;
      for (size_t i = 0; i < ex.d.size(); ++i)
        if (!same_bits(ex.d[i], gr.d[i]) || ex.id[i] != gr.id[i]) {
          if (++mismatches <= 3)
            ADD_FAILURE() << "seed " << seed << " fraction " << fraction << " pixel " << i << ": exact " << ex.d[i]
                          << " id " << ex.id[i] << ", grid " << gr.d[i] << " id " << gr.id[i];
        }
      EXPECT_EQ(mismatches, 0) << "seed " << seed << " fraction " << fraction;
    }
  }
}

// Past the texture-buffer limit the kernels fall back to the pool's SSBOs
// and the grid to the hashed cells: the same bits either way.
TEST(Kernels, TextureBufferLimitFallsBackWithTheSameResults) {
  ViewParams view = make_test_view(48, 40);
  FragmentBufferData d = build_scene(view, random_scene(13, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.7f;
  std::vector<Result> views, fallback;
  const KernelType kinds[] = {KernelType::Grid, KernelType::ExactImage, KernelType::Halton};
  for (KernelType k : kinds) {
    views.push_back(run(fb, view, params(k, radius, 16)));
    EXPECT_TRUE(kernels().stats().pool_textures);
    if (k == KernelType::Grid) {
      EXPECT_TRUE(kernels().stats().grid_octree);
    }
  }
  // Below the fragment count (pool through SSBOs) and below the octree's
  // texels (hashed grid).
  kernels().set_texture_buffer_limit(d.fragments.size() / 2);
  for (KernelType k : kinds) {
    fallback.push_back(run(fb, view, params(k, radius, 16)));
    EXPECT_FALSE(kernels().stats().pool_textures);
    EXPECT_FALSE(kernels().stats().grid_octree);
  }
  kernels().set_texture_buffer_limit(~uint64_t(0));
  for (size_t n = 0; n < views.size(); ++n) {
    int finite = 0;
    for (size_t i = 0; i < views[n].d.size(); ++i) {
      EXPECT_TRUE(same_bits(views[n].d[i], fallback[n].d[i])) << to_string(kinds[n]) << " pixel " << i;
      EXPECT_EQ(views[n].id[i], fallback[n].id[i]) << to_string(kinds[n]) << " pixel " << i;
      finite += std::isfinite(views[n].d[i]);
    }
    EXPECT_GT(finite, 100) << to_string(kinds[n]);
  }
  // Back at the driver's limit: the octree again.
  run(fb, view, params(KernelType::Grid, radius));
  EXPECT_TRUE(kernels().stats().grid_octree);
}

// Exact ties: every fragment of the odd objects doubled at the same pixel
// and depth under another id (id + 1000, stored before it), and only the even
// objects queried. Wherever an odd object is nearest, its copy is exactly as
// near, and the smaller id must win in both exact-image and grid (the
// octree's leaves hold both copies: they have the same point) — bit for
// bit, ids and witness points included.
TEST(Kernels, GridBreaksExactTiesLikeExactImage) {
  ViewParams view = make_test_view(48, 40);
  FragmentBufferData d = build_scene(view, random_scene(5, 30));
  FragmentBufferData twin = d;
  twin.fragments.clear();
  for (size_t p = 0; p + 1 < d.offsets.size(); ++p) {
    twin.offsets[p] = uint32_t(twin.fragments.size());
    for (uint32_t i = d.offsets[p]; i < d.offsets[p + 1]; ++i) {
      // The copy first: a search that kept the first of equals would pick it.
      const Fragment f = d.fragments[i];
      if ((f.id_flags & kObjectIdMask) % 2 == 1)
        twin.fragments.push_back({f.depth, (f.id_flags & kFrontFacingBit) | ((f.id_flags & kObjectIdMask) + 1000u)});
      twin.fragments.push_back(f);
    }
  }
  twin.offsets.back() = uint32_t(twin.fragments.size());
  derive_visible_surface(twin);
  FragmentBuffer fb = upload_fragment_buffer(twin);
  KernelParams p = params(KernelType::ExactImage, 0.8f);
  for (uint32_t id = 2; id <= 30; id += 2) p.query_set.push_back(id);
  Result ex = run(fb, view, p);
  std::vector<glm::vec3> ex_q = kernels().read_nearest_point();
  p.kernel = KernelType::Grid;
  Result gr = run(fb, view, p);
  std::vector<glm::vec3> gr_q = kernels().read_nearest_point();
  int finite = 0, tied = 0;
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i;
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
    if (!std::isfinite(ex.d[i])) continue;
    ++finite;
    tied += gr.id[i] % 2 == 1;
    EXPECT_LT(gr.id[i], 1000u) << "pixel " << i << ": the tie went to the copy";
    EXPECT_TRUE(same_bits(ex_q[i].x, gr_q[i].x) && same_bits(ex_q[i].y, gr_q[i].y) && same_bits(ex_q[i].z, gr_q[i].z))
        << i;
  }
  EXPECT_GT(finite, 200);
  EXPECT_GT(tied, 50);  // pixels whose nearest object is a doubled one
}

// Sampling kernels are upper bounds of exact-image on every pixel.
TEST(Kernels, SamplingIsUpperBound) {
  ViewParams view = make_test_view(64, 64);
  FragmentBufferData d = build_scene(view, random_scene(11, 40));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.7f;
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  for (KernelType k : {KernelType::Random, KernelType::Halton}) {
    for (uint32_t frame : {0u, 5u}) {
      KernelParams p = params(k, radius, 32);
      p.frame = frame;
      Result s = run(fb, view, p);
      int finite = 0;
      for (size_t i = 0; i < ex.d.size(); ++i) {
        if (std::isnan(ex.d[i])) {
          EXPECT_TRUE(std::isnan(s.d[i]));
          continue;
        }
        ASSERT_FALSE(std::isnan(s.d[i])) << i;
        EXPECT_GE(s.d[i], ex.d[i]) << to_string(k) << " pixel " << i;
        finite += std::isfinite(s.d[i]);
      }
      EXPECT_GT(finite, 200) << to_string(k);
    }
  }
}

// Refinement: frame to frame never increases, and converges to
// exact-image as samples accumulate.
TEST(Kernels, RefinementConverges) {
  ViewParams view = make_test_view(48, 48);
  FragmentBufferData d = build_scene(view, random_scene(5, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.5f;
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  size_t finite_exact = 0;
  for (float v : ex.d) finite_exact += std::isfinite(v);
  ASSERT_GT(finite_exact, 300u);
  for (KernelType k : {KernelType::Halton, KernelType::Random}) {
    Result prev;
    double first_excess = 0, last_excess = 0;
    size_t last_equal = 0;
    const int frames = 40;
    for (int f = 0; f < frames; ++f) {
      KernelParams p = params(k, radius, 16);
      p.frame = uint32_t(f);
      Result cur = run(fb, view, p, /*refine=*/f > 0);
      EXPECT_EQ(kernels().stats().frames_accumulated, f + 1);
      EXPECT_EQ(kernels().stats().accumulated_samples, uint64_t(16 * (f + 1)));
      double excess = 0;
      size_t equal = 0;
      for (size_t i = 0; i < cur.d.size(); ++i) {
        if (std::isnan(ex.d[i])) continue;
        EXPECT_GE(cur.d[i], ex.d[i]);
        if (f > 0) {
          EXPECT_LE(cur.d[i], prev.d[i]) << to_string(k) << " frame " << f << " pixel " << i;
        }
        if (std::isfinite(ex.d[i])) {
          excess += std::min(double(cur.d[i]), double(radius)) - ex.d[i];
          equal += cur.d[i] == ex.d[i];
        }
      }
      if (f == 0) first_excess = excess;
      last_excess = excess;
      last_equal = equal;
      prev = cur;
    }
    EXPECT_LT(last_excess, 0.25 * first_excess) << to_string(k);
    // Nearly every pixel reaches the exact value (some nearest fragments lie
    // outside the sampling disk r(x): those can only be found by exact-image).
    EXPECT_GE(double(last_equal), 0.85 * double(finite_exact)) << to_string(k);
  }
  // refine=false starts over.
  run(fb, view, params(KernelType::Halton, radius, 16), false);
  EXPECT_EQ(kernels().stats().frames_accumulated, 1);
}

TEST(Kernels, ClearBeyondRadiusAndNaNOnBackground) {
  ViewParams view = make_test_view(48, 48);
  Shape a = quad(1, glm::vec3(-0.8f, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 0.4f, 0.4f);
  Shape b = quad(2, glm::vec3(0.8f, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 0.4f, 0.4f);
  FragmentBufferData d = build_scene(view, {a, b});  // 0.8 m apart
  FragmentBuffer fb = upload_fragment_buffer(d);
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed, KernelType::XRay, KernelType::XRayBack}) {
    Result r = run(fb, view, params(k, 0.79f, 16));
    int surf = 0;
    for (size_t i = 0; i < r.d.size(); ++i) {
      if (d.visible_id[i] == 0) {
        EXPECT_TRUE(std::isnan(r.d[i])) << to_string(k);
        EXPECT_EQ(r.id[i], 0u);
      } else {
        EXPECT_TRUE(std::isinf(r.d[i]) && r.d[i] > 0) << to_string(k) << " " << r.d[i];
        EXPECT_EQ(r.id[i], 0u);
        ++surf;
      }
    }
    EXPECT_GT(surf, 100);
  }
  // With D above the gap the facing edges become finite.
  Result r = run(fb, view, params(KernelType::Grid, 1.0f));
  int finite = 0;
  for (float v : r.d) finite += std::isfinite(v);
  EXPECT_GT(finite, 10);
}

TEST(Kernels, QueryAndEnvironmentSets) {
  ViewParams view = make_test_view(64, 48);
  std::vector<Shape> shapes = random_scene(21, 24);
  FragmentBufferData d = build_scene(view, shapes);
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.8f;
  std::vector<uint32_t> query = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  std::vector<uint32_t> env = {3, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20};
  Result all = run(fb, view, params(KernelType::Grid, radius));
  KernelParams pq = params(KernelType::Grid, radius);
  pq.query_set = query;
  Result q = run(fb, view, pq);
  KernelParams pe = params(KernelType::Grid, radius);
  pe.environment_set = env;
  Result e = run(fb, view, pe);
  KernelParams pee = pe;
  pee.kernel = KernelType::ExactImage;
  Result ee = run(fb, view, pee);
  expect_matches_reference(e, reference(d, view, radius, {}, env), "grid with environment set");
  int queried = 0, unqueried = 0, env_changed = 0;
  for (size_t i = 0; i < all.d.size(); ++i) {
    uint32_t a = d.visible_id[i];
    if (a == 0) continue;
    if (in_set(query, a)) {
      EXPECT_TRUE(same_bits(q.d[i], all.d[i]));  // query set changes nothing else
      EXPECT_EQ(q.id[i], all.id[i]);
      ++queried;
    } else {
      EXPECT_TRUE(std::isnan(q.d[i]));
      ++unqueried;
    }
    // The environment only removes candidates: never nearer, and the
    // nearest id is an environment object.
    EXPECT_GE(e.d[i], all.d[i]);
    if (std::isfinite(e.d[i])) {
      EXPECT_TRUE(in_set(env, e.id[i])) << e.id[i];
    }
    if (e.d[i] == all.d[i]) {
      EXPECT_TRUE(!std::isfinite(all.d[i]) || in_set(env, all.id[i]));
    }
    env_changed += e.d[i] != all.d[i];
    EXPECT_TRUE(same_bits(e.d[i], ee.d[i]));
  }
  EXPECT_GT(queried, 100);
  EXPECT_GT(unqueried, 100);
  EXPECT_GT(env_changed, 100);
  KernelParams bad = pq;
  bad.query_set = {0};
  EXPECT_THROW(kernels().run(fb, view, bad, false), std::invalid_argument);
}

// An object just outside the view counts only with a guard band, and only
// near the edge it is beside.
TEST(Kernels, GuardBand) {
  const int w = 64, h = 48, guard = 12;
  const float radius = 0.5f;
  // Wall across the view at depth 3; a post just right of the frustum.
  ViewParams v0 = make_test_view(w, h, 0), vg = make_test_view(w, h, guard);
  float half_w = 3.0f * v0.tan_half_fov_y * v0.aspect;
  Shape wall = quad(1, glm::vec3(0, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 5.0f, 5.0f);
  Shape post = box(2, glm::vec3(half_w + 0.05f, -0.5f, -2.9f), glm::vec3(half_w + 0.2f, 0.5f, -2.7f));
  FragmentBufferData d0 = build_scene(v0, {wall, post}), dg = build_scene(vg, {wall, post});
  FragmentBuffer f0 = upload_fragment_buffer(d0), fg = upload_fragment_buffer(dg);
  for (KernelType k : {KernelType::ExactImage, KernelType::Grid}) {
    Result r0 = run(f0, v0, params(k, radius));
    Result rg = run(fg, vg, params(k, radius));
    int changed = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        size_t o = size_t(y) * w + x;
        EXPECT_TRUE(std::isinf(r0.d[o])) << "no guard: the post is invisible to pixel " << x << "," << y;
        if (rg.d[o] != r0.d[o]) {
          ++changed;
          EXPECT_GE(x, w - 16) << "guard band changed a pixel far from the right edge";
          EXPECT_EQ(rg.id[o], 2u);
        }
      }
    EXPECT_GT(changed, 50) << to_string(k);
  }
}

// Box inside a box, a plane behind both: X-ray measures from the visible
// (front) face to the next other-object fragment behind it on the same
// pixel; X-ray-back from the outer box's back face.
TEST(Kernels, XRayBoxInBox) {
  ViewParams view = make_test_view(64, 64, 0, 40.0f);
  Shape outer = box(1, glm::vec3(-1, -1, -6), glm::vec3(1, 1, -4));
  Shape inner = box(2, glm::vec3(-0.3f, -0.3f, -5.2f), glm::vec3(0.3f, 0.3f, -4.8f));
  Shape back = quad(3, glm::vec3(0, 0, -7), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 5.0f, 5.0f);
  FragmentBufferData d = build_scene(view, {outer, inner, back});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result xr = run(fb, view, params(KernelType::XRay, 5.0f));
  Result xb = run(fb, view, params(KernelType::XRayBack, 5.0f));
  int through_inner = 0, beside = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      if (d.visible_id[o] != 1) continue;
      glm::vec3 dir = view.view_position(float(x), float(y), 1.0f);
      float len = glm::length(dir);
      // Does the pixel's ray cross the inner box's front face?
      glm::vec3 at = dir * 4.8f;
      bool hits_inner = std::fabs(at.x) < 0.3f && std::fabs(at.y) < 0.3f;
      glm::vec3 at_back = dir * 6.0f;
      bool through_back = std::fabs(at_back.x) < 1.0f && std::fabs(at_back.y) < 1.0f;
      if (!through_back) continue;  // rays leaving by a side wall
      if (hits_inner) {
        EXPECT_NEAR(xr.d[o], 0.8f * len, 1e-4f);
        EXPECT_EQ(xr.id[o], 2u);
        ++through_inner;
      } else {
        EXPECT_NEAR(xr.d[o], 3.0f * len, 1e-4f);
        EXPECT_EQ(xr.id[o], 3u);
        ++beside;
      }
      // From the back face (depth 6) the inner box is in front: only the plane.
      EXPECT_NEAR(xb.d[o], 1.0f * len, 1e-4f);
      EXPECT_EQ(xb.id[o], 3u);
    }
  EXPECT_GT(through_inner, 50);
  EXPECT_GT(beside, 200);
}

// Directed along the normal between parallel planes: a small quad B floats d
// in front of a big tilted quad A (along A's camera-facing normal). Visible
// A pixels whose normal ray meets B's interior get d; B's own normal rays
// leave towards the camera and meet nothing.
TEST(Kernels, DirectedBetweenParallelPlanes) {
  ViewParams view = make_test_view(96, 96);
  const float gap = 0.3f, radius = 1.0f;
  glm::vec3 n = glm::normalize(glm::vec3(std::sin(glm::radians(50.0f)), 0.0f, std::cos(glm::radians(50.0f))));
  Shape a = quad(1, glm::vec3(0, 0, -3), n, glm::vec3(1, 0, 0), 1.5f, 1.5f);
  Shape b = quad(2, glm::vec3(0, 0, -3) + gap * n, n, glm::vec3(1, 0, 0), 0.5f, 0.5f);
  FragmentBufferData d = build_scene(view, {a, b});
  FragmentBuffer fb = upload_fragment_buffer(d);
  KernelParams p = params(KernelType::Directed, radius);
  Result r = run(fb, view, p);
  KernelParams pc = p;
  pc.directed_cone = true;
  pc.samples = 16;
  pc.cone_half_angle_deg = 20.0f;
  Result rc = run(fb, view, pc);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  int hit_b = 0, on_b = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t id = d.visible_id[o];
      if (id == 0) continue;
      if (!std::isnan(ex.d[o])) {
        EXPECT_GE(r.d[o], ex.d[o]);  // a hit is a real fragment: never below exact-image
        EXPECT_GE(rc.d[o], ex.d[o]);
      }
      if (id == 2) {
        EXPECT_TRUE(std::isinf(r.d[o])) << x << "," << y;
        ++on_b;
        continue;
      }
      glm::vec3 pt = view.view_position(float(x), float(y), d.visible_depth[o]);
      glm::vec3 rel = pt + gap * n - b.c;
      float z = -(pt + gap * n).z;
      float spacing = 1.0f / (view.pixels_per_metre(z) * std::fabs(glm::dot(glm::normalize(pt + gap * n), n)));
      if (std::fabs(glm::dot(rel, b.u)) > b.hu - 2 * spacing || std::fabs(glm::dot(rel, b.v)) > b.hv - 2 * spacing)
        continue;
      EXPECT_GE(r.d[o], gap - 1e-4f) << x << "," << y;
      EXPECT_LE(r.d[o], std::sqrt(gap * gap + 4 * spacing * spacing) + 1e-4f) << x << "," << y;
      EXPECT_EQ(r.id[o], 2u);
      EXPECT_LE(rc.d[o], r.d[o] + 2 * spacing);  // the cone holds (nearly) the normal direction
      ++hit_b;
    }
  EXPECT_GT(hit_b, 100);
  EXPECT_GT(on_b, 100);
}

// llvmpipe ends every loop of an invocation after 65535 iterations in total;
// the kernels work in budgeted passes instead. A tiny budget forces many
// passes: the results must be bit-identical to one-pass runs.
TEST(Kernels, ResumedPassesGiveIdenticalResults) {
  ViewParams view = make_test_view(32, 24, 2);
  FragmentBufferData d = build_scene(view, random_scene(9, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed}) {
    for (int variant = 0; variant < 2; ++variant) {
      KernelParams p = params(k, 0.6f, 8);
      if (variant == 1 && k == KernelType::Grid) p.grid_naive = true;
      if (variant == 1 && k == KernelType::Directed) p.directed_cone = true;
      if (variant == 1 && k != KernelType::Grid && k != KernelType::Directed) continue;
      Result one = run(fb, view, p);
      EXPECT_EQ(kernels().stats().passes, 1) << to_string(k);
      const uint32_t budget = kernels().iteration_budget();
      kernels().set_iteration_budget(2);
      Result many = run(fb, view, p);
      int passes = kernels().stats().passes;
      kernels().set_iteration_budget(budget);
      EXPECT_GT(passes, 2) << to_string(k);
      int finite = 0;
      for (size_t i = 0; i < one.d.size(); ++i) {
        EXPECT_TRUE(same_bits(one.d[i], many.d[i])) << to_string(k) << " variant " << variant << " pixel " << i;
        EXPECT_EQ(one.id[i], many.id[i]);
        finite += std::isfinite(one.d[i]);
      }
      EXPECT_GT(finite, k == KernelType::Directed ? 5 : 20) << to_string(k);
    }
  }
  EXPECT_THROW(kernels().set_iteration_budget(0), std::invalid_argument);
}

// Through the real A-buffer (every mode): two parallel quads of different
// objects d apart, seen obliquely. grid == exact-image bit for bit on the
// captured buffer, exact-image matches a CPU brute force over the downloaded
// fragments, and pixels whose foot point lies inside the other quad see d.
TEST(Kernels, ThroughTheABuffer) {
  ssdf_test::gl_context();
  const float gap = 0.2f, radius = 0.8f;
  // Quad in the z = 0 plane, counter-clockwise from +z; object B sits gap
  // behind A along A's normal, larger so it shows around A.
  auto quad_mesh = [](float h) {
    const float pos[] = {-h, -h, 0, h, -h, 0, h, h, 0, -h, h, 0};
    const uint32_t idx[] = {0, 1, 2, 0, 2, 3};
    return GpuMesh(pos, idx);
  };
  GpuMesh ma = quad_mesh(0.8f), mb = quad_mesh(1.4f);
  glm::mat4 tilt = glm::rotate(glm::mat4(1.0f), glm::radians(35.0f), glm::vec3(0, 1, 0));
  glm::mat4 model_b = tilt * glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -gap));
  DrawItem items[] = {{&ma, 1u, tilt}, {&mb, 2u, model_b}};
  Camera cam;
  cam.position = {0.3f, 0.2f, 4.0f};
  cam.target = {0, 0, 0};
  cam.width = 64;
  cam.height = 64;
  cam.near = 0.1f;
  cam.far = 50.0f;
  ViewParams view = make_view(cam, 0);
  glm::mat4 view_to_world = glm::inverse(view.view);
  for (ABufferMode mode : {ABufferMode::LinkedList, ABufferMode::TwoPass, ABufferMode::StencilRouted}) {
    ABufferOptions opt;
    opt.mode = mode;
    ABuffer abuf(ssdf_test::gl_context(), opt);
    const FragmentBuffer& fb = abuf.capture(view, items);
    FragmentBufferData d = download_fragment_buffer(fb);
    Result ex = run(fb, view, params(KernelType::ExactImage, radius));
    Result gr = run(fb, view, params(KernelType::Grid, radius));
    for (size_t i = 0; i < ex.d.size(); ++i) {
      ASSERT_TRUE(same_bits(ex.d[i], gr.d[i])) << to_string(mode) << " pixel " << i;
      ASSERT_EQ(ex.id[i], gr.id[i]);
    }
    if (mode == ABufferMode::StencilRouted) continue;  // edge pixels may mis-route on llvmpipe (docs/architecture.md §8)
    expect_matches_reference(ex, reference(d, view, radius), to_string(mode));
    int checked = 0;
    for (int y = 0; y < view.height; ++y)
      for (int x = 0; x < view.width; ++x) {
        size_t o = size_t(y) * view.width + x;
        uint32_t a = d.visible_id[o];
        if (a == 0) continue;
        glm::vec3 pw = glm::vec3(view_to_world * glm::vec4(view.view_position(float(x), float(y), d.visible_depth[o]), 1.0f));
        // Local coordinates in the quads' frame: (u, v) in-plane, w along n.
        glm::vec3 local = glm::vec3(glm::inverse(tilt) * glm::vec4(pw, 1.0f));
        float half_other = a == 1 ? 1.4f : 0.8f;
        float margin = 0.1f;  // a few fragment spacings at this distance
        if (std::fabs(local.x) > half_other - margin || std::fabs(local.y) > half_other - margin) continue;
        EXPECT_GE(ex.d[o], gap - 2e-3f) << to_string(mode) << " " << x << "," << y;
        EXPECT_LE(ex.d[o], gap + 0.02f) << to_string(mode) << " " << x << "," << y;
        EXPECT_EQ(ex.id[o], a == 1 ? 2u : 1u);
        ++checked;
      }
    EXPECT_GT(checked, 300) << to_string(mode);
  }
}

TEST(Kernels, RejectsBadParameters) {
  ViewParams view = make_test_view(16, 16);
  FragmentBufferData d = build_scene(view, random_scene(3, 4));
  FragmentBuffer fb = upload_fragment_buffer(d);
  EXPECT_THROW(kernels().run(fb, make_test_view(17, 16), params(KernelType::Grid, 1.0f), false),
               std::invalid_argument);
  EXPECT_THROW(kernels().run(fb, view, params(KernelType::Grid, 0.0f), false), std::invalid_argument);
  EXPECT_THROW(kernels().run(fb, view, params(KernelType::Halton, 1.0f, 0), false), std::invalid_argument);
}

}  // namespace
