// bench_octree — the grid kernel's CPU octree build (ssdf/grid_octree.hpp)
// on one core vs every core: the same points, the same tree (checked bit for
// bit), the time of each. The points are what the kernel sorts, fragment
// points on object surfaces: samples on the faces of random boxes in a
// factory-sized volume, one object id per box, in capture order (rows of
// pixels), at the fragment counts of a 200², 400² and 800² factory view.
//
// usage: bench_octree [--points N ...] [--reps R]
#include "bench_cli.hpp"

#include <ssdf/grid_octree.hpp>

#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

namespace {

std::vector<ssdf::OctreePoint> surface_points(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-20.0f, 20.0f), size(0.2f, 3.0f), unit(0.0f, 1.0f);
  constexpr uint32_t kBoxes = 231;  // the default factory's object count
  struct Box {
    float lo[3], hi[3];
  };
  std::vector<Box> boxes(kBoxes);
  for (Box& b : boxes)
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = pos(rng);
      b.hi[a] = b.lo[a] + size(rng);
    }
  std::vector<ssdf::OctreePoint> pts(n);
  for (size_t i = 0; i < n; ++i) {
    // Neighbouring fragments mostly belong to one object, as pixels do.
    const uint32_t id = uint32_t((i / 64 + (i % 7 == 0 ? i : 0)) % kBoxes);
    const Box& b = boxes[id];
    const int face = int(unit(rng) * 6.0f) % 6, axis = face / 2;
    float p[3];
    for (int a = 0; a < 3; ++a) p[a] = b.lo[a] + unit(rng) * (b.hi[a] - b.lo[a]);
    p[axis] = face % 2 ? b.hi[axis] : b.lo[axis];
    pts[i] = {p[0], p[1], p[2], std::bit_cast<float>(id + 1)};
  }
  return pts;
}

bool same_tree(const std::vector<ssdf::OctreeNode>& a, const std::vector<ssdf::OctreeNode>& b,
               const std::vector<ssdf::OctreePoint>& sa, const std::vector<ssdf::OctreePoint>& sb) {
  return a.size() == b.size() && sa.size() == sb.size() &&
         std::memcmp(a.data(), b.data(), a.size() * sizeof(ssdf::OctreeNode)) == 0 &&
         std::memcmp(sa.data(), sb.data(), sa.size() * sizeof(ssdf::OctreePoint)) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_octree — the grid kernel's CPU octree build, one core vs every core (same tree, bit for bit)"};
  std::vector<size_t> counts = {125000, 500000, 2000000};
  int reps = 7;
  app.add_option("--points", counts, "Fragment point counts (default: a 200², 400², 800² factory view)");
  app.add_option("--reps", reps, "Timed builds per cell, alternating one core and all (median)")->check(CLI::Range(1, 1000));
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;

  const int cores = tbb::info::default_concurrency();
  tbb::task_arena one(1), all(cores);
  std::printf("# bench_octree: build_grid_octree, median of %d alternating builds, 1 vs %d threads\n\n", reps, cores);
  std::printf("| points | nodes | 1 thread ms | %d threads ms | speed-up | same tree |\n|---|---|---|---|---|---|\n", cores);
  for (size_t n : counts) {
    const std::vector<ssdf::OctreePoint> pts = surface_points(n, 7);
    std::vector<double> t1, tn;
    std::vector<ssdf::OctreeNode> nodes1, nodesn;
    std::vector<ssdf::OctreePoint> sorted1, sortedn;
    auto time = [&](tbb::task_arena& arena, std::vector<ssdf::OctreeNode>& nodes,
                    std::vector<ssdf::OctreePoint>& sorted) {
      const auto t0 = std::chrono::steady_clock::now();
      arena.execute([&] { nodes = ssdf::build_grid_octree(pts, sorted, {}); });
      return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    };
    time(all, nodesn, sortedn);  // warm the allocator and TBB's workers
    for (int r = 0; r < reps; ++r) {
      t1.push_back(time(one, nodes1, sorted1));
      tn.push_back(time(all, nodesn, sortedn));
    }
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    const double m1 = median(t1), mn = median(tn);
    std::printf("| %zu | %zu | %.1f | %.1f | %.2f× | %s |\n", n, nodesn.size(), m1, mn, m1 / mn,
                same_tree(nodes1, nodesn, sorted1, sortedn) ? "yes" : "NO");
  }
  return 0;
}
