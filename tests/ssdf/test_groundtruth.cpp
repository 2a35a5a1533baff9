// Embree ground truth (ssdf/reference/groundtruth.hpp) against closed forms and brute
// force. No GL needed.
#include <ssdf/reference/groundtruth.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/constants.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>

#include "test_meshes.hpp"

namespace {

using ssdf::Camera;
using ssdf::GroundTruthImage;
using ssdf::GroundTruthScene;
using ssdf::KernelParams;
using ssdf::KernelType;

constexpr float kInf = std::numeric_limits<float>::infinity();

using Mesh = ssdf_test::MeshBuilder;

void add(GroundTruthScene& s, uint32_t id, const Mesh& m, const glm::mat4& model = glm::mat4(1.0f)) {
  s.add_mesh(id, m.pos, m.idx, model);
}

Camera camera(glm::vec3 pos, glm::vec3 target, int w, int h, float fov = 60.0f) {
  Camera c;
  c.position = pos;
  c.target = target;
  c.width = w;
  c.height = h;
  c.fov_y_deg = fov;
  c.near = 0.05f;
  c.far = 1000.0f;
  return c;
}

// World-space visible point of a pixel from the truth's own depth, by the
// same reconstruction the kernels use.
glm::vec3 world_point(const ssdf::ViewParams& v, int x, int y, float depth) {
  glm::vec3 pv = v.view_position(float(x + v.guard_px), float(y + v.guard_px), depth);
  return glm::vec3(glm::inverse(v.view) * glm::vec4(pv, 1.0f));
}

// Ray direction (world, view-space z = -1) and origin of a pixel, in double.
void pixel_ray(const ssdf::ViewParams& v, int x, int y, glm::dvec3& o, glm::dvec3& d) {
  glm::dmat4 inv = glm::inverse(glm::dmat4(v.view));
  double nx = (x + 0.5) / v.width * 2.0 - 1.0, ny = (y + 0.5) / v.height * 2.0 - 1.0;
  glm::dvec3 dv(nx * double(v.tan_half_fov_y) * double(v.aspect), ny * double(v.tan_half_fov_y), -1.0);
  o = glm::dvec3(inv[3]);
  d = glm::dmat3(inv) * dv;
}

// Slab test: entry/exit parameters of a ray through an axis-aligned box.
bool slab(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& lo, const glm::dvec3& hi, double& t0,
          double& t1) {
  t0 = -1e300;
  t1 = 1e300;
  for (int a = 0; a < 3; ++a) {
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

// Independent closest point on triangle (double): projection onto the plane
// if inside (barycentric), else the nearest of the three edge segments.
glm::dvec3 brute_closest(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  glm::dvec3 n = glm::cross(b - a, c - a);
  double n2 = glm::dot(n, n);
  if (n2 > 0) {
    glm::dvec3 q = p - n * (glm::dot(p - a, n) / n2);
    double u = glm::dot(glm::cross(c - b, q - b), n) / n2;
    double v = glm::dot(glm::cross(a - c, q - c), n) / n2;
    double w = 1.0 - u - v;
    if (u >= 0 && v >= 0 && w >= 0) return q;
  }
  auto seg = [&](const glm::dvec3& s0, const glm::dvec3& s1) {
    glm::dvec3 e = s1 - s0;
    double l2 = glm::dot(e, e);
    double t = l2 > 0 ? std::clamp(glm::dot(p - s0, e) / l2, 0.0, 1.0) : 0.0;
    return s0 + t * e;
  };
  glm::dvec3 best = seg(a, b);
  for (glm::dvec3 q : {seg(b, c), seg(c, a)})
    if (glm::length(q - p) < glm::length(best - p)) best = q;
  return best;
}

KernelParams params(KernelType k, float D) {
  KernelParams p;
  p.kernel = k;
  p.radius_m = D;
  return p;
}

// ---------------------------------------------------------------------------

TEST(GroundTruth, ClosestPointOnTriangleMatchesIndependentMethod) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  for (int i = 0; i < 20000; ++i) {
    glm::vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng)), p(u(rng), u(rng), u(rng));
    if (i % 100 == 0) c = a + 0.5f * (b - a);  // degenerate: collinear
    glm::vec3 q = ssdf::closest_point_on_triangle(p, a, b, c);
    glm::dvec3 r = brute_closest(p, a, b, c);
    ASSERT_NEAR(glm::length(glm::dvec3(p) - glm::dvec3(q)), glm::length(glm::dvec3(p) - r), 2e-5) << i;
  }
}

TEST(GroundTruth, ParallelQuadsSeenObliquely) {
  // Quad 1 (small) in z = 0, quad 2 (large) in z = -d: every pixel sees one
  // of them. On quad 1 the nearest point of quad 2 is the foot (distance d);
  // on quad 2 it is sqrt(d^2 + (2-D distance to quad 1's square)^2).
  const float d = 0.37f;
  Mesh q1, q2;
  q1.quad({-2, -2, 0}, {4, 0, 0}, {0, 4, 0});
  q2.quad({-30, -30, -d}, {60, 0, 0}, {0, 60, 0});
  GroundTruthScene scene;
  add(scene, 1, q1);
  add(scene, 2, q2);
  scene.commit();
  EXPECT_EQ(scene.triangle_count(), 4u);

  for (int guard : {0, 3}) {
    ssdf::ViewParams v = ssdf::make_view(camera({3, 2, 8}, {0, 0, 0}, 64, 48), guard);
    GroundTruthImage img = scene.render(v, params(KernelType::Grid, 100.0f));
    ASSERT_EQ(img.distance.size(), size_t(64 * 48));
    int seen[3] = {0, 0, 0};
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 64; ++x) {
        size_t i = size_t(y) * 64 + x;
        uint32_t A = img.visible_id[i];
        ASSERT_TRUE(A == 1 || A == 2) << x << "," << y;
        ++seen[A];
        glm::vec3 p = world_point(v, x, y, img.visible_depth[i]);
        if (A == 1) {
          EXPECT_NEAR(p.z, 0.0f, 2e-5f);
          EXPECT_NEAR(img.distance[i], d, 1e-5f) << x << "," << y;
          EXPECT_EQ(img.nearest_id[i], 2u);
        } else {
          EXPECT_NEAR(p.z, -d, 2e-5f);
          float ex = std::max(0.0f, std::abs(p.x) - 2.0f), ey = std::max(0.0f, std::abs(p.y) - 2.0f);
          float expect = std::sqrt(d * d + ex * ex + ey * ey);
          EXPECT_NEAR(img.distance[i], expect, 2e-5f * std::max(1.0f, expect)) << x << "," << y;
          EXPECT_EQ(img.nearest_id[i], 1u);
        }
      }
    EXPECT_GT(seen[1], 200);
    EXPECT_GT(seen[2], 200);
  }

  // D below d: everything is clear (+inf, id 0); the visible ids stay.
  ssdf::ViewParams v = ssdf::make_view(camera({3, 2, 8}, {0, 0, 0}, 32, 24));
  GroundTruthImage clear = scene.render(v, params(KernelType::Halton, 0.9f * d));
  for (size_t i = 0; i < clear.distance.size(); ++i) {
    EXPECT_EQ(clear.distance[i], kInf);
    EXPECT_EQ(clear.nearest_id[i], 0u);
  }
  // Query set {2}: quad-1 pixels are NaN; environment set {1} from quad 2
  // is object 1 itself, so nothing changes there.
  KernelParams qp = params(KernelType::Grid, 100.0f);
  qp.query_set = {2};
  qp.environment_set = {1};
  GroundTruthImage q = scene.render(v, qp);
  for (size_t i = 0; i < q.distance.size(); ++i) {
    if (q.visible_id[i] == 1) {
      EXPECT_TRUE(std::isnan(q.distance[i]));
    } else {
      EXPECT_EQ(q.nearest_id[i], 1u);
    }
  }
  // Environment {3} (no such object): nothing is a partner -> clear.
  qp.query_set.clear();
  qp.environment_set = {3};
  GroundTruthImage e = scene.render(v, qp);
  for (float x : e.distance) EXPECT_EQ(x, kInf);
}

TEST(GroundTruth, NoSurfaceIsNaNAndNearPlaneClips) {
  Mesh q;
  q.quad({-1, -1, 0}, {2, 0, 0}, {0, 2, 0});
  GroundTruthScene scene;
  add(scene, 5, q);
  scene.commit();
  ssdf::ViewParams v = ssdf::make_view(camera({0, 0, 3}, {0, 0, 0}, 40, 40, 90.0f));
  GroundTruthImage img = scene.render(v, params(KernelType::Grid, 1.0f));
  int nan = 0, inf = 0;
  for (size_t i = 0; i < img.distance.size(); ++i) {
    if (img.visible_id[i] == 0) {
      EXPECT_TRUE(std::isnan(img.distance[i]));
      EXPECT_EQ(img.visible_depth[i], kInf);
      ++nan;
    } else {
      EXPECT_EQ(img.visible_id[i], 5u);
      EXPECT_EQ(img.distance[i], kInf);  // no other object
      EXPECT_NEAR(img.visible_depth[i], 3.0f, 1e-5f);
      ++inf;
    }
  }
  EXPECT_GT(nan, 0);
  EXPECT_GT(inf, 0);
  // Far plane in front of the quad: nothing visible.
  Camera c = camera({0, 0, 3}, {0, 0, 0}, 8, 8);
  c.far = 2.5f;
  GroundTruthImage none = scene.render(ssdf::make_view(c), params(KernelType::Grid, 1.0f));
  for (uint32_t id : none.visible_id) EXPECT_EQ(id, 0u);
}

TEST(GroundTruth, SphereAbovePlane) {
  // Plane y = 0 (id 1), sphere of radius r at height h (id 2). Sphere pixels:
  // the distance to the plane is p.y exactly. Plane pixels: |p - c| - r for
  // the true sphere, plus at most the tessellation's sagitta.
  const float r = 0.8f, h = 1.5f;
  const int nlat = 64, nlon = 128;
  Mesh plane, sphere;
  plane.quad({-50, 0, 50}, {100, 0, 0}, {0, 0, -100});  // CCW up
  sphere.uv_sphere({0, h, 0}, r, nlat, nlon);
  GroundTruthScene scene;
  add(scene, 1, plane);
  add(scene, 2, sphere);
  scene.commit();
  const double delta = std::max(glm::pi<double>() / nlat, 2.0 * glm::pi<double>() / nlon);
  const float sagitta = float(r * (1.0 - std::cos(delta)));

  ssdf::ViewParams v = ssdf::make_view(camera({2.5f, 3.0f, 4.0f}, {0, 0.8f, 0}, 80, 60));
  GroundTruthImage img = scene.render(v, params(KernelType::ExactImage, 10.0f));
  int seen[3] = {0, 0, 0};
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) {
      size_t i = size_t(y) * 80 + x;
      uint32_t A = img.visible_id[i];
      if (A == 0) continue;
      ++seen[A];
      glm::vec3 p = world_point(v, x, y, img.visible_depth[i]);
      if (A == 2) {
        EXPECT_NEAR(img.distance[i], p.y, 2e-5f) << x << "," << y;
        EXPECT_EQ(img.nearest_id[i], 1u);
      } else {
        float exact = glm::length(p - glm::vec3(0, h, 0)) - r;
        if (exact >= 10.0f) continue;
        EXPECT_GE(img.distance[i], exact - 2e-5f) << x << "," << y;
        EXPECT_LE(img.distance[i], exact + sagitta + 2e-5f) << x << "," << y;
        EXPECT_EQ(img.nearest_id[i], 2u);
      }
    }
  EXPECT_GT(seen[1], 500);
  EXPECT_GT(seen[2], 150);
}

TEST(GroundTruth, XRayAndXRayBackInABoxInARoom) {
  // Camera inside a room (id 1, a box seen from inside: back faces), looking
  // at a box (id 2); a plate (id 3, facing +z) behind part of it.
  const glm::dvec3 room_lo(-10, -10, -10), room_hi(10, 10, 10);
  const glm::dvec3 box_lo(-1, -1, -1), box_hi(1, 1, 1);
  const double plate_z = -5.0;
  Mesh room, box, plate;
  room.box(room_lo, room_hi);
  box.box(box_lo, box_hi);
  plate.quad({0, -5, float(plate_z)}, {5, 0, 0}, {0, 10, 0});
  GroundTruthScene scene;
  add(scene, 1, room);
  add(scene, 2, box);
  add(scene, 3, plate);
  scene.commit();

  ssdf::ViewParams v = ssdf::make_view(camera({0.4f, 0.7f, 6.0f}, {0, 0, 0}, 64, 64, 50.0f));
  const float D = 100.0f;
  GroundTruthImage xr = scene.render(v, params(KernelType::XRay, D));
  GroundTruthImage xb = scene.render(v, params(KernelType::XRayBack, D));
  int seen[4] = {0, 0, 0, 0};
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      size_t i = size_t(y) * 64 + x;
      glm::dvec3 o, d;
      pixel_ray(v, x, y, o, d);
      const double len = glm::length(d);
      double r0, r1, b0, b1;
      slab(o, d, room_lo, room_hi, r0, r1);  // r1: where the ray leaves the room
      const bool hits_box = slab(o, d, box_lo, box_hi, b0, b1) && b0 > 0;
      const double tp = (plate_z - o.z) / d.z;
      const glm::dvec3 pp = o + tp * d;
      const bool hits_plate = tp > 0 && pp.x >= 0 && pp.x <= 5 && pp.y >= -5 && pp.y <= 5;
      const uint32_t A = xr.visible_id[i];
      ++seen[A];
      if (hits_box) {
        ASSERT_EQ(A, 2u) << x << "," << y;
        // First other object behind the entry / the exit: plate or room.
        double t_other = hits_plate ? tp : r1;
        uint32_t other = hits_plate ? 3u : 1u;
        EXPECT_NEAR(xr.distance[i], (t_other - b0) * len, 1e-4) << x << "," << y;
        EXPECT_EQ(xr.nearest_id[i], other);
        EXPECT_NEAR(xb.distance[i], (t_other - b1) * len, 1e-4) << x << "," << y;
        EXPECT_EQ(xb.nearest_id[i], other);
      } else if (hits_plate) {
        ASSERT_EQ(A, 3u) << x << "," << y;
        // An open sheet is its own back side: both measure from the plate.
        EXPECT_NEAR(xr.distance[i], (r1 - tp) * len, 1e-4);
        EXPECT_NEAR(xb.distance[i], (r1 - tp) * len, 1e-4);
        EXPECT_EQ(xr.nearest_id[i], 1u);
      } else {
        ASSERT_EQ(A, 1u);
        EXPECT_NEAR(xr.visible_depth[i], r1, 1e-4 * r1);
        EXPECT_EQ(xr.distance[i], kInf);  // nothing behind the room wall
        EXPECT_EQ(xb.distance[i], kInf);
      }
    }
  EXPECT_GT(seen[1], 100);
  EXPECT_GT(seen[2], 100);
  EXPECT_GT(seen[3], 100);

  // D cuts: xray shorter than D survive, longer ones are clear.
  GroundTruthImage cut = scene.render(v, params(KernelType::XRay, 6.0f));
  for (size_t i = 0; i < cut.distance.size(); ++i) {
    if (xr.distance[i] < 6.0f) {
      EXPECT_FLOAT_EQ(cut.distance[i], xr.distance[i]);
    } else {
      EXPECT_EQ(cut.distance[i], kInf);
    }
  }
}

TEST(GroundTruth, DirectedBetweenParallelPlanes) {
  // Plane 1 at y = 0 facing up, plane 2 at y = d facing down; the camera sits
  // between them. Along the normal (and the minimum over a cone around it,
  // which contains the normal) the first hit is the other plane at d.
  const float d = 0.6f;
  Mesh p1, p2;
  p1.quad({-500, 0, 500}, {1000, 0, 0}, {0, 0, -1000});
  p2.quad({-500, d, -500}, {1000, 0, 0}, {0, 0, 1000});
  GroundTruthScene scene;
  add(scene, 1, p1);
  add(scene, 2, p2);
  scene.commit();
  ssdf::ViewParams v = ssdf::make_view(camera({0, 0.3f, 0}, {3, 0.25f, -4}, 48, 48, 100.0f));
  KernelParams one = params(KernelType::Directed, 5.0f);
  KernelParams cone = one;
  cone.directed_cone = true;
  cone.samples = 16;
  cone.cone_half_angle_deg = 40.0f;
  GroundTruthImage a = scene.render(v, one), b = scene.render(v, cone);
  int seen[3] = {0, 0, 0};
  for (size_t i = 0; i < a.distance.size(); ++i) {
    ++seen[a.visible_id[i]];
    if (a.visible_id[i] == 0) continue;
    EXPECT_NEAR(a.distance[i], d, 1e-5f) << i;
    EXPECT_NEAR(b.distance[i], d, 1e-5f) << i;
    EXPECT_EQ(a.nearest_id[i], 3u - a.visible_id[i]);
  }
  EXPECT_GT(seen[1], 100);
  EXPECT_GT(seen[2], 100);
  GroundTruthImage c = scene.render(v, params(KernelType::Directed, 0.5f * d));
  for (size_t i = 0; i < c.distance.size(); ++i)
    if (c.visible_id[i]) {
      EXPECT_EQ(c.distance[i], kInf);
    }
}

TEST(GroundTruth, DistanceBoundsDirectedAndXRay) {
  // Property on a cluttered scene: the distance is a minimum over all
  // directions, so distance <= directed cone <= directed normal, and
  // distance <= xray; and render() agrees with query_points() at p(x).
  GroundTruthScene scene;
  Mesh floor;
  floor.quad({-20, 0, 20}, {40, 0, 0}, {0, 0, -40});
  add(scene, 1, floor);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f), s(0.2f, 0.8f);
  for (uint32_t id = 2; id < 10; ++id) {
    Mesh m;
    if (id % 2) m.uv_sphere({u(rng), s(rng) + 0.3f, u(rng)}, s(rng), 12, 24);
    else {
      glm::vec3 lo(u(rng), 0.05f + 0.5f * s(rng), u(rng));
      m.box(lo, lo + glm::vec3(s(rng), s(rng), s(rng)));
    }
    glm::mat4 model = glm::rotate(glm::mat4(1.0f), u(rng), glm::vec3(0, 1, 0));
    add(scene, id, m, model);
  }
  scene.commit();
  ssdf::ViewParams v = ssdf::make_view(camera({5, 4, 5}, {0, 0.5f, 0}, 48, 40));
  const float D = 3.0f;
  KernelParams cone = params(KernelType::Directed, D);
  cone.directed_cone = true;
  cone.samples = 32;
  GroundTruthImage dist = scene.render(v, params(KernelType::Grid, D));
  GroundTruthImage dn = scene.render(v, params(KernelType::Directed, D));
  GroundTruthImage dc = scene.render(v, cone);
  GroundTruthImage xr = scene.render(v, params(KernelType::XRay, D));
  std::vector<glm::vec3> pts;
  std::vector<size_t> where;
  int finite = 0;
  for (size_t i = 0; i < dist.distance.size(); ++i) {
    if (!dist.visible_id[i]) continue;
    EXPECT_LE(dist.distance[i], dc.distance[i] + 1e-5f);
    EXPECT_LE(dc.distance[i], dn.distance[i] + 1e-6f);
    EXPECT_LE(dist.distance[i], xr.distance[i] + 1e-5f);
    finite += std::isfinite(dist.distance[i]);
    int x = int(i % 48), y = int(i / 48);
    pts.push_back(world_point(v, x, y, dist.visible_depth[i]));
    where.push_back(i);
  }
  EXPECT_GT(finite, 200);
  // Same points, per-pixel exclusion: compare pixel by pixel.
  for (size_t k = 0; k < pts.size(); ++k) {
    size_t i = where[k];
    auto r = scene.query_points(std::span(&pts[k], 1), D, dist.visible_id[i]);
    if (std::isfinite(r[0].distance)) {
      EXPECT_NEAR(r[0].distance, dist.distance[i], 2e-5f) << i;
      EXPECT_EQ(r[0].object_id, dist.nearest_id[i]);
    } else {
      EXPECT_EQ(dist.distance[i], kInf) << i;
    }
  }
}

TEST(GroundTruth, PointQueriesMatchBruteForce) {
  // Two objects: a transformed UV sphere and a perturbed ("bumpy") sphere.
  GroundTruthScene scene;
  Mesh a, b;
  a.uv_sphere({0, 0, 0}, 1.0f, 16, 32);
  b.uv_sphere({0, 0, 0}, 0.7f, 12, 20);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> jitter(-0.08f, 0.08f);
  for (float& x : b.pos) x += jitter(rng);
  glm::mat4 ma = glm::scale(glm::translate(glm::mat4(1.0f), {1.2f, 0.1f, -0.3f}), {1.0f, 0.6f, 1.3f});
  glm::mat4 mb = glm::rotate(glm::translate(glm::mat4(1.0f), {-1.0f, 0.4f, 0.2f}), 0.7f, glm::vec3(1, 1, 0));
  add(scene, 1, a, ma);
  add(scene, 2, b, mb);
  scene.commit();

  // Brute force over world triangles, double precision, independent method.
  struct Tri { glm::dvec3 a, b, c; uint32_t id; };
  std::vector<Tri> tris;
  for (auto [m, model, id] : {std::tuple{&a, ma, 1u}, std::tuple{&b, mb, 2u}})
    for (size_t t = 0; t < m->idx.size(); t += 3) {
      glm::dvec3 v[3];
      for (int k = 0; k < 3; ++k) {
        const float* p = &m->pos[3 * m->idx[t + k]];
        v[k] = glm::dvec3(model * glm::vec4(p[0], p[1], p[2], 1.0f));
      }
      tris.push_back({v[0], v[1], v[2], id});
    }

  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::vector<glm::vec3> pts(3000);
  for (auto& p : pts) p = glm::vec3(u(rng), u(rng), u(rng));
  int ties = 0;
  for (uint32_t exclude : {0u, 1u}) {
    auto res = scene.query_points(pts, kInf, exclude);
    for (size_t i = 0; i < pts.size(); ++i) {
      double best = 1e300;
      glm::dvec3 bq(0.0);
      uint32_t bid = 0;
      for (const Tri& t : tris) {
        if (t.id == exclude) continue;
        glm::dvec3 q = brute_closest(glm::dvec3(pts[i]), t.a, t.b, t.c);
        double dd = glm::length(q - glm::dvec3(pts[i]));
        if (dd < best) { best = dd; bq = q; bid = t.id; }
      }
      ASSERT_NEAR(res[i].distance, best, 1e-5 * std::max(1.0, best)) << i;
      // The closest point is at the reported distance and on the surface
      // (near-ties may pick another, equally close point or object).
      EXPECT_NEAR(glm::length(glm::dvec3(res[i].closest) - glm::dvec3(pts[i])), best, 1e-5 * std::max(1.0, best));
      double on_surface = 1e300;
      for (const Tri& t : tris)
        if (t.id == res[i].object_id)
          on_surface = std::min(on_surface, glm::length(brute_closest(glm::dvec3(res[i].closest), t.a, t.b, t.c) -
                                                        glm::dvec3(res[i].closest)));
      EXPECT_LT(on_surface, 1e-5) << i;
      if (glm::length(glm::dvec3(res[i].closest) - bq) < 1e-4) {
        EXPECT_EQ(res[i].object_id, bid) << i;
      } else {
        ++ties;
      }
    }
  }
  EXPECT_LT(ties, 30);  // near-equidistant points only
  // A radius bound: beyond it +inf, id 0.
  auto bounded = scene.query_points(pts, 0.25f);
  auto full = scene.query_points(pts);
  for (size_t i = 0; i < pts.size(); ++i) {
    if (full[i].distance < 0.25f) {
      EXPECT_FLOAT_EQ(bounded[i].distance, full[i].distance);
    } else {
      EXPECT_EQ(bounded[i].distance, kInf);
      EXPECT_EQ(bounded[i].object_id, 0u);
    }
  }
  // Environment set {2} == exclude 1.
  std::vector<uint32_t> env = {2};
  auto e = scene.query_points(pts, kInf, 0, env);
  auto x = scene.query_points(pts, kInf, 1);
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(e[i].distance, x[i].distance);
}

TEST(GroundTruth, BadInputIsRejected) {
  GroundTruthScene scene;
  std::vector<float> pos = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::vector<uint32_t> bad = {0, 1, 3};
  EXPECT_THROW(scene.add_mesh(1, pos, bad), std::invalid_argument);
  std::vector<uint32_t> ok = {0, 1, 2};
  EXPECT_THROW(scene.add_mesh(0, pos, ok), std::invalid_argument);
  std::vector<float> nan = pos;
  nan[4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(scene.add_mesh(1, nan, ok), std::invalid_argument);
  ssdf::ViewParams v = ssdf::make_view(camera({0, 0, 3}, {0, 0, 0}, 4, 4));
  EXPECT_THROW(scene.render(v, params(KernelType::Grid, 1.0f)), ssdf::GroundTruthError);  // not committed
  scene.add_mesh(1, pos, ok);
  scene.commit();
  EXPECT_THROW(scene.add_mesh(1, pos, ok), ssdf::GroundTruthError);
  EXPECT_NO_THROW(scene.render(v, params(KernelType::Grid, 1.0f)));
}

}  // namespace
