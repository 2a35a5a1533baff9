// The grid kernel's CPU octree builder (ssdf/grid_octree.hpp): no GL. What
// the builder promises: every kept point in exactly one leaf, leaves of <=
// kOctreeLeafSize points, <= 8 children per inner node stored after their
// parent, boxes and id ranges that contain their subtree's points, points in
// Morton order, id 0 and points outside the environment set left out.
#include <ssdf/grid_octree.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <random>
#include <set>

namespace {

using ssdf::OctreeNode;
using ssdf::OctreePoint;

uint32_t id_of(const OctreePoint& p) { return std::bit_cast<uint32_t>(p[3]); }
uint32_t first_of(const OctreeNode& n) { return std::bit_cast<uint32_t>(n.hi[3]); }
uint32_t parent_of(const OctreeNode& n) { return std::bit_cast<uint32_t>(n.lo[3]); }
uint32_t count_of(const OctreeNode& n) { return n.info[0] & ~ssdf::kOctreeLeaf; }
bool is_leaf(const OctreeNode& n) { return (n.info[0] & ssdf::kOctreeLeaf) != 0; }

OctreePoint point(float x, float y, float z, uint32_t id) { return {x, y, z, std::bit_cast<float>(id)}; }

// Clustered surface-like points (a few sheets and blobs) with ids 0..9
// (0 = no point, as the GPU writes for empty slots).
std::vector<OctreePoint> make_points(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<OctreePoint> v;
  for (size_t i = 0; i < n; ++i) {
    uint32_t id = uint32_t(i % 10);
    float cx = float(id % 3) * 2.0f, cy = float(id / 3) * 1.5f;
    v.push_back(point(cx + u(rng), cy + 0.05f * u(rng), -3.0f + u(rng), id));
  }
  return v;
}

// Walks the tree from the root, checking every structural promise; returns
// how often each position of `sorted` was reached through a leaf.
std::vector<int> check_tree(const std::vector<OctreeNode>& nodes, const std::vector<OctreePoint>& sorted) {
  std::vector<int> seen(sorted.size(), 0);
  EXPECT_FALSE(nodes.empty());
  std::vector<uint32_t> stack = {0u};
  std::vector<int> visits(nodes.size(), 0);
  while (!stack.empty()) {
    const uint32_t k = stack.back();
    stack.pop_back();
    ++visits[k];
    const OctreeNode& n = nodes[k];
    const uint32_t first = first_of(n), count = count_of(n);
    if (is_leaf(n)) {
      EXPECT_LE(count, ssdf::kOctreeLeafSize) << "leaf " << k;
      EXPECT_LE(uint64_t(first) + count, sorted.size());
      for (uint32_t i = first; i < first + count && i < sorted.size(); ++i) {
        ++seen[i];
        const OctreePoint& p = sorted[i];
        for (int a = 0; a < 3; ++a) {
          EXPECT_LE(n.lo[a], p[a]) << "leaf " << k << " point " << i;
          EXPECT_GE(n.hi[a], p[a]) << "leaf " << k << " point " << i;
        }
        EXPECT_LE(n.info[1], id_of(p));
        EXPECT_GE(n.info[2], id_of(p));
      }
    } else {
      EXPECT_GE(count, 2u) << "inner node " << k << " with one child";
      EXPECT_LE(count, ssdf::kOctreeMaxChildren) << "inner node " << k;
      EXPECT_GT(first, k) << "children follow their parent";
      for (uint32_t c = first; c < first + count && c < nodes.size(); ++c) {
        const OctreeNode& ch = nodes[c];
        EXPECT_EQ(parent_of(ch), k) << "child " << c;
        for (int a = 0; a < 3; ++a) {
          EXPECT_LE(n.lo[a], ch.lo[a]) << "child box " << c;
          EXPECT_GE(n.hi[a], ch.hi[a]) << "child box " << c;
        }
        EXPECT_LE(n.info[1], ch.info[1]);
        EXPECT_GE(n.info[2], ch.info[2]);
        stack.push_back(c);
      }
    }
  }
  for (size_t k = 0; k < nodes.size(); ++k) EXPECT_EQ(visits[k], 1) << "node " << k << " reached " << visits[k];
  return seen;
}

std::multiset<std::array<uint32_t, 4>> bits_of(const std::vector<OctreePoint>& v) {
  std::multiset<std::array<uint32_t, 4>> s;
  for (const OctreePoint& p : v)
    s.insert({std::bit_cast<uint32_t>(p[0]), std::bit_cast<uint32_t>(p[1]), std::bit_cast<uint32_t>(p[2]), id_of(p)});
  return s;
}

TEST(GridOctree, EveryPointInExactlyOneLeaf) {
  const std::vector<OctreePoint> points = make_points(5000, 1);
  std::vector<OctreePoint> sorted;
  const std::vector<OctreeNode> nodes = ssdf::build_grid_octree(points, sorted, {});
  std::vector<OctreePoint> kept;
  for (const OctreePoint& p : points)
    if (id_of(p) != 0) kept.push_back(p);
  ASSERT_EQ(sorted.size(), kept.size());
  EXPECT_EQ(bits_of(sorted), bits_of(kept)) << "sorted is a permutation of the points with an id";
  const std::vector<int> seen = check_tree(nodes, sorted);
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << "sorted point " << i;
  EXPECT_GT(nodes.size(), 5000u / ssdf::kOctreeLeafSize);
}

TEST(GridOctree, PointsInMortonOrder) {
  const std::vector<OctreePoint> points = make_points(3000, 2);
  std::vector<OctreePoint> sorted;
  ssdf::build_grid_octree(points, sorted, {});
  const ssdf::OctreeMortonFrame frame = ssdf::OctreeMortonFrame::of(sorted);
  for (size_t i = 1; i < sorted.size(); ++i)
    ASSERT_LE(frame.code(sorted[i - 1].data()), frame.code(sorted[i].data())) << "at " << i;
}

TEST(GridOctree, MortonCodeInterleavesAxes) {
  // A cube from 0 to 1: the frame's cells are 1/65536 (slightly less) wide.
  const std::vector<OctreePoint> box = {point(0, 0, 0, 1), point(1, 1, 1, 1)};
  const ssdf::OctreeMortonFrame frame = ssdf::OctreeMortonFrame::of(box);
  const float origin[3] = {0, 0, 0}, x[3] = {0.9999f, 0, 0}, y[3] = {0, 0.9999f, 0}, z[3] = {0, 0, 0.9999f};
  EXPECT_EQ(frame.code(origin), 0u);
  const uint64_t cx = frame.code(x), cy = frame.code(y), cz = frame.code(z);
  EXPECT_EQ(cy, cx << 1);
  EXPECT_EQ(cz, cx << 2);
  EXPECT_EQ(cx & 0x9249249249249249ull, cx) << "x lives in bits 0, 3, 6, ...";
  EXPECT_EQ(cx >> 45, 1u) << "the top cell of 16 bits";
}

TEST(GridOctree, EnvironmentSetFiltersPoints) {
  const std::vector<OctreePoint> points = make_points(4000, 3);
  std::vector<OctreePoint> sorted;
  const std::vector<OctreeNode> nodes = ssdf::build_grid_octree(points, sorted, {2, 7});
  size_t expected = 0;
  for (const OctreePoint& p : points) expected += id_of(p) == 2 || id_of(p) == 7;
  ASSERT_EQ(sorted.size(), expected);
  for (const OctreePoint& p : sorted) EXPECT_TRUE(id_of(p) == 2 || id_of(p) == 7);
  const std::vector<int> seen = check_tree(nodes, sorted);
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1);
  EXPECT_EQ(nodes[0].info[1], 2u);
  EXPECT_EQ(nodes[0].info[2], 7u);
}

TEST(GridOctree, EqualPointsSplitByCount) {
  // 100 copies of one point: the codes cannot separate them, the range is
  // cut into consecutive parts until every leaf holds <= 16.
  std::vector<OctreePoint> points(100, point(0.5f, -0.25f, -2.0f, 4));
  points.push_back(point(3.0f, 1.0f, 0.0f, 5));
  std::vector<OctreePoint> sorted;
  const std::vector<OctreeNode> nodes = ssdf::build_grid_octree(points, sorted, {});
  ASSERT_EQ(sorted.size(), 101u);
  const std::vector<int> seen = check_tree(nodes, sorted);
  for (int s : seen) ASSERT_EQ(s, 1);
  // Input order is kept among equal codes (a stable sort): the lone point
  // with the larger coordinates sorts last.
  EXPECT_EQ(id_of(sorted.back()), 5u);
}

TEST(GridOctree, EmptyAndTinyInputs) {
  std::vector<OctreePoint> sorted;
  std::vector<OctreeNode> nodes = ssdf::build_grid_octree({point(1, 2, 3, 0)}, sorted, {});
  ASSERT_EQ(nodes.size(), 1u) << "no point with an id: one empty leaf";
  EXPECT_TRUE(is_leaf(nodes[0]));
  EXPECT_EQ(count_of(nodes[0]), 0u);
  EXPECT_TRUE(sorted.empty());

  nodes = ssdf::build_grid_octree({point(1, 2, 3, 9), point(1, 2, 4, 8)}, sorted, {});
  ASSERT_EQ(nodes.size(), 1u) << "<= 16 points: the root is the leaf";
  EXPECT_TRUE(is_leaf(nodes[0]));
  EXPECT_EQ(count_of(nodes[0]), 2u);
  EXPECT_EQ(nodes[0].info[1], 8u);
  EXPECT_EQ(nodes[0].info[2], 9u);
  EXPECT_EQ(nodes[0].lo[2], 3.0f);
  EXPECT_EQ(nodes[0].hi[2], 4.0f);
}

TEST(GridOctree, PackedTexels) {
  const std::vector<OctreePoint> points = make_points(600, 4);
  std::vector<OctreePoint> sorted;
  const std::vector<OctreeNode> nodes = ssdf::build_grid_octree(points, sorted, {});
  const auto tex = ssdf::pack_grid_octree(nodes, sorted);
  const size_t n = nodes.size();
  ASSERT_EQ(tex.size(), 3 * n + sorted.size());
  for (size_t k = 0; k < n; ++k) {
    const OctreeNode& nd = nodes[k];
    const uint32_t meta = tex[2 * k + 1][3];
    EXPECT_EQ(tex[2 * k][3], first_of(nd));
    EXPECT_EQ(meta & 0xffu, count_of(nd));
    EXPECT_EQ((meta & ssdf::kOctreeMetaLeaf) != 0, is_leaf(nd));
    const uint32_t sole = nd.info[1] == nd.info[2] ? nd.info[1] : 0u;
    EXPECT_EQ(meta >> 9, sole) << "node " << k;
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(tex[2 * k][a], std::bit_cast<uint32_t>(nd.lo[a]));
      EXPECT_EQ(tex[2 * k + 1][a], std::bit_cast<uint32_t>(nd.hi[a]));
    }
    EXPECT_EQ(tex[2 * n + k][0], parent_of(nd));
    EXPECT_EQ(tex[2 * n + k][1], first_of(nd));
    EXPECT_EQ(tex[2 * n + k][2], meta);
  }
  for (size_t i = 0; i < sorted.size(); ++i) EXPECT_EQ(tex[3 * n + i][3], id_of(sorted[i]));
}

}  // namespace
