// Exact triangle and mesh distances (vgr/mesh_distance.hpp): analytic cases,
// random triangles against dense sampling, and the BVH descent against every
// triangle pair. GL-free.
#include <vgr/mesh_distance.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using glm::dvec3;

// 12-triangle box [lo, hi] mapped by m, appended to a mesh.
void append_box(std::vector<float>& p, std::vector<uint32_t>& idx, glm::vec3 lo, glm::vec3 hi,
                const glm::mat4& m = glm::mat4(1.0f)) {
  const uint32_t base = uint32_t(p.size() / 3);
  for (int k = 0; k < 8; ++k) {
    const glm::vec3 c((k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z);
    const glm::vec4 w = m * glm::vec4(c, 1.0f);
    p.insert(p.end(), {w.x, w.y, w.z});
  }
  const uint32_t faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces)
    idx.insert(idx.end(), {base + f[0], base + f[1], base + f[2], base + f[0], base + f[2], base + f[3]});
}

vgr::TriangleBvh box_bvh(glm::vec3 lo, glm::vec3 hi, const glm::mat4& m = glm::mat4(1.0f)) {
  std::vector<float> p;
  std::vector<uint32_t> idx;
  append_box(p, idx, lo, hi, m);
  return vgr::TriangleBvh(p, idx);
}

// Distance from q to triangle t, by the closest point of triangle_distance
// against a degenerate triangle (all three corners q).
double point_triangle(const dvec3& q, const dvec3 t[3]) {
  const dvec3 pt[3] = {q, q, q};
  return vgr::triangle_distance(pt, t).distance;
}

TEST(TriangleDistance, ParallelFacesAtAKnownGap) {
  const dvec3 a[3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const dvec3 b[3] = {{0.2, 0.2, 0.25}, {1.2, 0.2, 0.25}, {0.2, 1.2, 0.25}};
  const auto d = vgr::triangle_distance(a, b);
  EXPECT_NEAR(d.distance, 0.25, 1e-15);
  EXPECT_NEAR(glm::length(d.on_a - d.on_b), 0.25, 1e-15);
  EXPECT_NEAR(d.on_a.z, 0.0, 1e-15);
  EXPECT_NEAR(d.on_b.z, 0.25, 1e-15);
  EXPECT_FALSE(d.crossing);
}

TEST(TriangleDistance, SkewEdgesMeetAtTheirCommonPerpendicular) {
  // Edge of a along x at z = 0, edge of b along y at z = 0.5, crossing above (0.5, 0).
  const dvec3 a[3] = {{0, 0, 0}, {1, 0, 0}, {0.5, -1, -1}};
  const dvec3 b[3] = {{0.5, -0.5, 0.5}, {0.5, 0.5, 0.5}, {1.5, 0, 1.5}};
  const auto d = vgr::triangle_distance(a, b);
  EXPECT_NEAR(d.distance, 0.5, 1e-12);
  EXPECT_NEAR(glm::length(d.on_a - dvec3(0.5, 0, 0)), 0.0, 1e-12);
  EXPECT_NEAR(glm::length(d.on_b - dvec3(0.5, 0, 0.5)), 0.0, 1e-12);
}

TEST(TriangleDistance, CrossingTrianglesAreAtDistanceZeroOnTheirIntersection) {
  const dvec3 a[3] = {{-1, 0, -1}, {1, 0, -1}, {0, 0, 1}};      // in the plane y = 0
  const dvec3 b[3] = {{0, -1, 0}, {0, 1, 0}, {0.2, 0, 3}};      // pierces it
  const auto d = vgr::triangle_distance(a, b);
  EXPECT_EQ(d.distance, 0.0);
  EXPECT_TRUE(d.crossing);
  EXPECT_NEAR(point_triangle(d.on_a, a), 0.0, 1e-12);
  EXPECT_NEAR(point_triangle(d.on_a, b), 0.0, 1e-12);
  EXPECT_TRUE(vgr::triangles_penetrate(a, b, 0.01));
  EXPECT_FALSE(vgr::triangles_penetrate(a, b, 1.5));  // b reaches only 1 below a's plane
}

TEST(TriangleDistance, CoplanarContactIsTouchingNotPenetrating) {
  const dvec3 a[3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const dvec3 b[3] = {{0.1, 0.1, 0}, {2, 0.1, 0}, {0.1, 2, 0}};
  const auto d = vgr::triangle_distance(a, b);
  EXPECT_EQ(d.distance, 0.0);
  EXPECT_FALSE(vgr::triangles_penetrate(a, b, 0.0));
}

TEST(TriangleDistance, RandomPairsAgreeWithDenseSampling) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto sample = [](const dvec3 t[3], int n, std::vector<dvec3>& out) {
    out.clear();
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n - i; ++j) {
        const double s = double(i) / n, r = double(j) / n;
        out.push_back(t[0] + (t[1] - t[0]) * s + (t[2] - t[0]) * r);
      }
  };
  std::vector<dvec3> sa, sb;
  for (int trial = 0; trial < 150; ++trial) {
    dvec3 a[3], b[3];
    const dvec3 shift(u(rng) * 1.5, u(rng) * 1.5, u(rng) * 1.5);
    for (int k = 0; k < 3; ++k) a[k] = {u(rng), u(rng), u(rng)};
    for (int k = 0; k < 3; ++k) b[k] = dvec3(u(rng), u(rng), u(rng)) + shift;
    const auto d = vgr::triangle_distance(a, b);
    // The witnesses lie on their triangles and are distance apart.
    EXPECT_NEAR(point_triangle(d.on_a, a), 0.0, 1e-9) << trial;
    EXPECT_NEAR(point_triangle(d.on_b, b), 0.0, 1e-9) << trial;
    EXPECT_NEAR(glm::length(d.on_a - d.on_b), d.distance, 1e-12) << trial;
    // Nothing sampled is closer; the closest sample is within the sampling step.
    sample(a, 40, sa);
    sample(b, 40, sb);
    double sampled = 1e300;
    for (const dvec3& p : sa)
      for (const dvec3& q : sb) sampled = std::min(sampled, glm::length(p - q));
    EXPECT_LE(d.distance, sampled + 1e-12) << trial;
    double step = 0.0;
    for (int k = 0; k < 3; ++k)
      step = std::max({step, glm::length(a[k] - a[(k + 1) % 3]), glm::length(b[k] - b[(k + 1) % 3])});
    EXPECT_LE(sampled - d.distance, 2.0 * step / 40.0 + 1e-12) << trial;
  }
}

TEST(MeshDistance, BoxesAtAKnownGapGiveTheGapAndFaceWitnesses) {
  const auto a = box_bvh({0, 0, 0}, {1, 1, 1});
  const auto b = box_bvh({1.25f, 0.2f, 0.3f}, {2, 0.8f, 0.6f});
  vgr::MeshDistance d;
  vgr::mesh_distance(a, b, 1e-6, d);
  ASSERT_TRUE(d.found);
  EXPECT_NEAR(d.distance, 0.25, 1e-6);
  EXPECT_NEAR(d.on_a.x, 1.0, 1e-6);
  EXPECT_NEAR(d.on_b.x, 1.25, 1e-6);
  EXPECT_FALSE(d.penetrating);
}

TEST(MeshDistance, RotatedBoxEdgeAtAKnownGap) {
  // b: a unit cube turned 45 degrees about y, its near edge (parallel to y)
  // 0.1 beyond a's +x face.
  const float half_diag = std::sqrt(2.0f) / 2.0f;
  const glm::mat4 m = glm::translate(glm::mat4(1.0f), glm::vec3(1.1f + half_diag, 0.5f, 0.5f)) *
                      glm::rotate(glm::mat4(1.0f), glm::radians(45.0f), glm::vec3(0, 1, 0));
  const auto a = box_bvh({0, 0, 0}, {1, 1, 1});
  const auto b = box_bvh(glm::vec3(-0.5f), glm::vec3(0.5f), m);
  vgr::MeshDistance d;
  vgr::mesh_distance(a, b, 1e-6, d);
  ASSERT_TRUE(d.found);
  EXPECT_NEAR(d.distance, 0.1, 1e-6);
  EXPECT_NEAR(d.on_a.x, 1.0, 1e-6);
  EXPECT_NEAR(d.on_b.x, 1.1, 1e-6);
  EXPECT_NEAR(d.on_b.z, 0.5, 1e-6);
}

TEST(MeshDistance, BoundPrunesFartherPairs) {
  const auto a = box_bvh({0, 0, 0}, {1, 1, 1});
  const auto b = box_bvh({1.5f, 0, 0}, {2, 1, 1});
  vgr::MeshDistance d;
  d.distance = 0.4;  // the pair is 0.5 apart
  vgr::mesh_distance(a, b, 1e-6, d);
  EXPECT_FALSE(d.found);
  EXPECT_EQ(d.distance, 0.4);
}

TEST(MeshDistance, TouchingAndInterpenetratingBoxes) {
  const auto a = box_bvh({0, 0, 0}, {1, 1, 1});
  const auto resting = box_bvh({0.2f, 1.0f, 0.2f}, {0.8f, 1.5f, 0.8f});
  vgr::MeshDistance t;
  vgr::mesh_distance(a, resting, 1e-5, t);
  ASSERT_TRUE(t.found);
  EXPECT_EQ(t.distance, 0.0);
  EXPECT_FALSE(t.penetrating);

  const auto sunk = box_bvh({0.2f, 0.9f, 0.2f}, {0.8f, 1.5f, 0.8f});
  vgr::MeshDistance h;
  vgr::mesh_distance(a, sunk, 1e-5, h);
  ASSERT_TRUE(h.found);
  EXPECT_TRUE(h.penetrating);
  EXPECT_EQ(h.distance, 0.0);
  EXPECT_NEAR(glm::length(h.on_a - h.on_b), 0.0, 1e-12);
  // 0.1 deep is not a penetration for a tolerance of 0.2.
  vgr::MeshDistance tol;
  vgr::mesh_distance(a, sunk, 0.2, tol);
  EXPECT_FALSE(tol.penetrating);
  EXPECT_EQ(tol.distance, 0.0);
}

TEST(MeshDistance, DescentEqualsEveryTrianglePair) {
  // Two irregular meshes (random triangles in two overlapping clouds): the
  // BVH result equals the minimum over all pairs, witnesses included.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto cloud = [&](glm::vec3 o, int n, std::vector<float>& p, std::vector<uint32_t>& idx) {
    for (int t = 0; t < n; ++t) {
      const glm::vec3 c = o + glm::vec3(u(rng), u(rng), u(rng)) * 3.0f;
      for (int k = 0; k < 3; ++k) {
        const glm::vec3 v = c + (glm::vec3(u(rng), u(rng), u(rng)) - 0.5f) * 0.2f;
        p.insert(p.end(), {v.x, v.y, v.z});
        idx.push_back(uint32_t(idx.size()));
      }
    }
  };
  std::vector<float> pa, pb;
  std::vector<uint32_t> ia, ib;
  cloud({0, 0, 0}, 300, pa, ia);
  cloud({3.1f, 0.5f, 0.2f}, 300, pb, ib);
  const vgr::TriangleBvh a(pa, ia), b(pb, ib);
  vgr::MeshDistance d;
  vgr::mesh_distance(a, b, -1.0, d);
  ASSERT_TRUE(d.found);
  double brute = 1e300;
  uint32_t bt_a = 0, bt_b = 0;
  for (uint32_t i = 0; i < 300; ++i)
    for (uint32_t j = 0; j < 300; ++j) {
      dvec3 ta[3], tb[3];
      for (int k = 0; k < 3; ++k) {
        ta[k] = dvec3(pa[(i * 3 + k) * 3], pa[(i * 3 + k) * 3 + 1], pa[(i * 3 + k) * 3 + 2]);
        tb[k] = dvec3(pb[(j * 3 + k) * 3], pb[(j * 3 + k) * 3 + 1], pb[(j * 3 + k) * 3 + 2]);
      }
      const double dist = vgr::triangle_distance(ta, tb).distance;
      if (dist < brute) brute = dist, bt_a = i, bt_b = j;
    }
  EXPECT_EQ(d.distance, brute);
  EXPECT_EQ(d.tri_a, bt_a);
  EXPECT_EQ(d.tri_b, bt_b);
  EXPECT_LT(d.triangle_pairs, 300u * 300u / 10u);  // the descent prunes
}

}  // namespace
