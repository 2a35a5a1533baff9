// grid_octree.cpp — the grid kernel's octree, built on the CPU
// (ssdf/grid_octree.hpp; queried by shaders/kernel_grid_tree.comp).
#include <ssdf/grid_octree.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <unordered_set>
#include <utility>

namespace ssdf {

namespace {

uint64_t spread_bits3(uint32_t v) {  // 21 bits -> every third bit of 63
  uint64_t x = v & 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffull;
  x = (x | x << 16) & 0x1f0000ff0000ffull;
  x = (x | x << 8) & 0x100f00f00f00f00full;
  x = (x | x << 4) & 0x10c30c30c30c30c3ull;
  x = (x | x << 2) & 0x1249249249249249ull;
  return x;
}

// LSD radix sort by the low `key_bits` of the key (12-bit digits; a digit
// all keys share is skipped). Stable, so equal keys keep their fragment
// order: the build is deterministic. Measured on the 400^2 factory view
// (0.5 M keys): 146 ms for the whole CPU build with std::sort, 92 ms with
// 11-bit digits over 63-bit keys (shared load); 13-15 ms for the sort alone
// with those; 48-bit keys (four passes) now.
//
// On every core (TBB): each pass counts digits per block, takes the
// exclusive prefix in (digit, block) order and scatters the blocks in
// parallel, so a block's keys land after every earlier block's with the
// same digit — stable. The blocks are a function of the key count alone,
// not of the threads, so the order is the same on any machine
// (bench_octree measures the scaling).
void radix_sort(std::vector<std::pair<uint64_t, uint32_t>>& v, int key_bits) {
  const size_t n = v.size();
  std::vector<std::pair<uint64_t, uint32_t>> tmp(n);
  constexpr int kBits = 12;
  constexpr size_t kBuckets = size_t(1) << kBits;
  const size_t blocks = std::clamp<size_t>(n / 32768, 1, 32);
  const size_t per_block = (n + blocks - 1) / blocks;
  std::vector<uint32_t> count(blocks * kBuckets);
  for (int shift = 0; shift < key_bits; shift += kBits) {
    auto digit = [&](const std::pair<uint64_t, uint32_t>& e) { return size_t((e.first >> shift) & (kBuckets - 1)); };
    tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
      uint32_t* c = count.data() + b * kBuckets;
      std::fill(c, c + kBuckets, 0u);
      for (size_t i = b * per_block, end = std::min(n, (b + 1) * per_block); i < end; ++i) ++c[digit(v[i])];
    });
    if (n > 0) {
      uint64_t same = 0;
      for (size_t b = 0; b < blocks; ++b) same += count[b * kBuckets + digit(v[0])];
      if (same == n) continue;
    }
    uint32_t sum = 0;
    for (size_t d = 0; d < kBuckets; ++d)
      for (size_t b = 0; b < blocks; ++b) {
        const uint32_t k = count[b * kBuckets + d];
        count[b * kBuckets + d] = sum;
        sum += k;
      }
    tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
      uint32_t* c = count.data() + b * kBuckets;
      for (size_t i = b * per_block, end = std::min(n, (b + 1) * per_block); i < end; ++i) tmp[c[digit(v[i])]++] = v[i];
    });
    v.swap(tmp);
  }
}

// Widens the tree: a node's children are replaced by their own children,
// largest subtree first, while the node keeps <= 8 (the query evaluates all
// of a node's children in one step, so depth costs steps and width does
// not). Surface octree nodes have ~4 children. Measured on the 400^2
// factory view (per-pixel step counter): 63 steps per pixel (75 as the max
// over 8-pixel rows, what a SIMD batch pays) without it, 56 (67) with it;
// leaves of 4 or 16 points instead of 8 gave 58 (70) and 55 (66).
// Boxes and id summaries are the subtrees', copied.
std::vector<OctreeNode> collapse_octree(const std::vector<OctreeNode>& in) {
  auto first_of = [&](const OctreeNode& n) { return std::bit_cast<uint32_t>(n.hi[3]); };
  auto count_of = [&](const OctreeNode& n) { return n.info[0] & ~kOctreeLeaf; };
  // The largest subtree is the one with the largest box: compared by the
  // squared box diagonal (no square root needed to order them).
  std::vector<float> diag2(in.size());
  for (size_t k = 0; k < in.size(); ++k) {
    const OctreeNode& n = in[k];
    float d = 0;
    for (int a = 0; a < 3; ++a) d += (n.hi[a] - n.lo[a]) * (n.hi[a] - n.lo[a]);
    diag2[k] = d;
  }
  auto squared_diagonal = [&](uint32_t k) { return diag2[k]; };
  std::vector<OctreeNode> out(1, in[0]);
  struct Task {
    uint32_t out_index, in_index;
  };
  std::vector<Task> tasks = {{0u, 0u}};
  std::vector<uint32_t> kids;
  for (size_t t = 0; t < tasks.size(); ++t) {
    const Task task = tasks[t];
    const OctreeNode& src = in[task.in_index];
    if (src.info[0] & kOctreeLeaf) continue;  // copied as is (entries are not renumbered)
    kids.clear();
    for (uint32_t c = first_of(src); c < first_of(src) + count_of(src); ++c) kids.push_back(c);
    for (;;) {
      int best = -1;
      for (size_t k = 0; k < kids.size(); ++k) {
        const OctreeNode& c = in[kids[k]];
        if ((c.info[0] & kOctreeLeaf) || kids.size() - 1 + count_of(c) > kOctreeMaxChildren) continue;
        if (best < 0 || squared_diagonal(kids[k]) > squared_diagonal(kids[size_t(best)])) best = int(k);
      }
      if (best < 0) break;
      const OctreeNode& c = in[kids[size_t(best)]];
      kids.erase(kids.begin() + best);
      for (uint32_t g = first_of(c); g < first_of(c) + count_of(c); ++g) kids.push_back(g);
    }
    uint32_t first = uint32_t(out.size());
    for (uint32_t k : kids) {
      OctreeNode c = in[k];
      c.lo[3] = std::bit_cast<float>(task.out_index);
      out.push_back(c);
      tasks.push_back({uint32_t(out.size() - 1), k});
    }
    OctreeNode& dst = out[task.out_index];
    dst.hi[3] = std::bit_cast<float>(first);
    dst.info[0] = uint32_t(kids.size());
  }
  return out;
}

OctreeMortonFrame frame_of_box(const float lo[3], const float hi[3]) {
  OctreeMortonFrame f;
  double edge = 0.0;
  for (int a = 0; a < 3; ++a) edge = std::max(edge, double(hi[a]) - double(lo[a]));
  f.scale = edge > 0.0 ? float(double(1u << kOctreeMortonBits) / (edge * (1.0 + 1e-6))) : 0.0f;
  for (int a = 0; a < 3; ++a) f.lo[a] = lo[a];
  return f;
}

// The builder (build_grid_octree, declared in the header): `keep(id)`
// filters the points; nodes are allocated breadth first, so children are
// contiguous and follow their parent.
template <class Keep>
std::vector<OctreeNode> build_octree(const std::vector<OctreePoint>& points, std::vector<OctreePoint>& sorted,
                                     Keep keep) {
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  std::vector<uint32_t> valid;
  valid.reserve(points.size());
  for (uint32_t i = 0; i < points.size(); ++i) {
    uint32_t id = std::bit_cast<uint32_t>(points[i][3]);
    if (id == 0u || !keep(id)) continue;
    valid.push_back(i);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], points[i][a]);
      hi[a] = std::max(hi[a], points[i][a]);
    }
  }
  std::vector<std::pair<uint64_t, uint32_t>> keyed(valid.size());
  const OctreeMortonFrame frame = frame_of_box(lo, hi);
  // Tried: object first (the object's rank, by the Morton code of its
  // centroid, above the point's code, so every subtree under the rank digits
  // holds one object): 69 instead of 52 query steps per pixel on the 400^2
  // factory view (more, smaller leaves where objects touch), 1.3x slower.
  // Keys, sort and gather on every core; each element is written by one
  // iteration, so the result does not depend on the schedule.
  constexpr size_t kGrain = 8192;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, valid.size(), kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t k = r.begin(); k != r.end(); ++k) keyed[k] = {frame.code(points[valid[k]].data()), valid[k]};
  });
  radix_sort(keyed, 3 * kOctreeMortonBits);
  sorted.resize(keyed.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, keyed.size(), kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t k = r.begin(); k != r.end(); ++k) sorted[k] = points[keyed[k].second];
  });

  std::vector<OctreeNode> nodes(1);
  nodes.reserve(keyed.size() / 4 + 1);
  struct Task {
    uint32_t node, begin, end;
    int shift;  // bit of the next octant digit (60, 57, ..., 0; < 0: none left)
  };
  std::vector<Task> tasks = {{0u, 0u, uint32_t(keyed.size()), 60}};
  tasks.reserve(keyed.size() / 4 + 1);
  auto set_u = [](float& f, uint32_t u) { f = std::bit_cast<float>(u); };
  for (size_t t = 0; t < tasks.size(); ++t) {
    Task task = tasks[t];
    for (;;) {
      // Levels where every point falls in one octant make no node: jump to
      // the octant digit of the highest bit where the range's codes differ
      // (sorted, so the first and last codes show it).
      if (task.end - task.begin > kOctreeLeafSize && task.shift >= 0) {
        uint64_t diff = keyed[task.begin].first ^ keyed[task.end - 1].first;
        int top = diff ? 63 - std::countl_zero(diff) : -1;
        task.shift = std::min(task.shift, top < 0 ? -1 : top - top % 3);
      }
      if (task.end - task.begin <= kOctreeLeafSize) {
        OctreeNode& nd = nodes[task.node];
        set_u(nd.hi[3], task.begin);
        nd.info[0] = (task.end - task.begin) | kOctreeLeaf;
        break;
      }
      uint32_t bound[9];
      bound[0] = task.begin;
      bound[8] = task.end;
      if (task.shift < 0) {
        // Equal codes: 8 consecutive parts (each then splits again if needed).
        const uint64_t len = task.end - task.begin;
        for (uint64_t d = 1; d < 8; ++d) bound[d] = task.begin + uint32_t(len * d / 8);
      } else {
        // Octant boundaries (the codes share every bit above `shift + 2`).
        for (uint64_t digit = 1; digit < 8; ++digit)
          bound[digit] = uint32_t(std::partition_point(keyed.begin() + bound[digit - 1], keyed.begin() + task.end,
                                                       [&](const auto& e) { return ((e.first >> task.shift) & 7u) < digit; }) -
                                  keyed.begin());
      }
      int children = 0;
      for (int d = 0; d < 8; ++d) children += bound[d + 1] > bound[d];
      if (children == 1) {
        task.shift -= 3;
        continue;
      }
      uint32_t first = uint32_t(nodes.size());
      for (int d = 0; d < 8; ++d) {
        if (bound[d + 1] == bound[d]) continue;
        OctreeNode c{};
        set_u(c.lo[3], task.node);
        nodes.push_back(c);
        tasks.push_back({uint32_t(nodes.size() - 1), bound[d], bound[d + 1], std::max(task.shift - 3, -1)});
      }
      OctreeNode& nd = nodes[task.node];
      set_u(nd.hi[3], first);
      nd.info[0] = uint32_t(children);
      break;
    }
  }
  // Boxes and id ranges bottom-up (children have larger indices).
  for (size_t k = nodes.size(); k-- > 0;) {
    OctreeNode& nd = nodes[k];
    float b0[3] = {INFINITY, INFINITY, INFINITY}, b1[3] = {-INFINITY, -INFINITY, -INFINITY};
    uint32_t mn = 0xffffffffu, mx = 0u;
    uint32_t first = std::bit_cast<uint32_t>(nd.hi[3]), count = nd.info[0] & ~kOctreeLeaf;
    for (uint32_t i = first; i < first + count; ++i) {
      if (nd.info[0] & kOctreeLeaf) {
        const auto& p = sorted[i];
        uint32_t id = std::bit_cast<uint32_t>(p[3]);
        for (int a = 0; a < 3; ++a) b0[a] = std::min(b0[a], p[a]), b1[a] = std::max(b1[a], p[a]);
        mn = std::min(mn, id);
        mx = std::max(mx, id);
      } else {
        const OctreeNode& c = nodes[i];
        for (int a = 0; a < 3; ++a) b0[a] = std::min(b0[a], c.lo[a]), b1[a] = std::max(b1[a], c.hi[a]);
        mn = std::min(mn, c.info[1]);
        mx = std::max(mx, c.info[2]);
      }
    }
    for (int a = 0; a < 3; ++a) nd.lo[a] = b0[a], nd.hi[a] = b1[a];
    nd.info[1] = mn;
    nd.info[2] = mx;
  }
  return collapse_octree(nodes);
}

}  // namespace

std::vector<std::array<uint32_t, 4>> pack_grid_octree(const std::vector<OctreeNode>& nodes,
                                                      const std::vector<OctreePoint>& sorted) {
  const size_t n = nodes.size();
  std::vector<std::array<uint32_t, 4>> tex(3 * n + sorted.size());
  for (size_t k = 0; k < n; ++k) {
    const OctreeNode& nd = nodes[k];
    const uint32_t first = std::bit_cast<uint32_t>(nd.hi[3]), count = nd.info[0] & ~kOctreeLeaf;
    const bool single = nd.info[1] == nd.info[2] && nd.info[1] < kOctreeSoleIdLimit;
    const uint32_t meta = count | ((nd.info[0] & kOctreeLeaf) ? kOctreeMetaLeaf : 0u) |
                          ((single ? nd.info[1] : 0u) << kOctreeSoleIdShift);
    auto bits = [](float f) { return std::bit_cast<uint32_t>(f); };
    const OctreeRecord record{{bits(nd.lo[0]), bits(nd.lo[1]), bits(nd.lo[2])}, first,
                              {bits(nd.hi[0]), bits(nd.hi[1]), bits(nd.hi[2])}, meta};
    const auto texels = std::bit_cast<std::array<std::array<uint32_t, 4>, 2>>(record);
    tex[2 * k] = texels[0];
    tex[2 * k + 1] = texels[1];
    tex[2 * n + k] = std::bit_cast<std::array<uint32_t, 4>>(OctreeLink{bits(nd.lo[3]), first, meta, 0u});
  }
  for (size_t i = 0; i < sorted.size(); ++i) {
    const auto& p = sorted[i];
    tex[3 * n + i] = {std::bit_cast<uint32_t>(p[0]), std::bit_cast<uint32_t>(p[1]), std::bit_cast<uint32_t>(p[2]),
                      std::bit_cast<uint32_t>(p[3])};
  }
  return tex;
}


OctreeMortonFrame OctreeMortonFrame::of(const std::vector<OctreePoint>& points) {
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (const OctreePoint& p : points)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  return frame_of_box(lo, hi);
}

uint64_t OctreeMortonFrame::code(const float* p) const {
  const float top_cell = float((1u << kOctreeMortonBits) - 1);
  uint64_t code = 0;
  for (int a = 0; a < 3; ++a) {
    float q = std::clamp((p[a] - lo[a]) * scale, 0.0f, top_cell);
    code |= spread_bits3(uint32_t(q)) << a;
  }
  return code;
}

std::vector<OctreeNode> build_grid_octree(const std::vector<OctreePoint>& points, std::vector<OctreePoint>& sorted,
                                          const std::vector<uint32_t>& environment_set) {
  // With an environment set only its objects' points go into the tree.
  if (environment_set.empty()) return build_octree(points, sorted, [](uint32_t) { return true; });
  std::unordered_set<uint32_t> env(environment_set.begin(), environment_set.end());
  return build_octree(points, sorted, [&](uint32_t id) { return env.count(id) > 0; });
}

}  // namespace ssdf
