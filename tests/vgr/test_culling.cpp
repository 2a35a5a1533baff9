// Frustum culling, LRU budgets and the chunk streamer: CPU only, no GL.
#include "box_mesh.hpp"

#include <data_tools/package_writer.hpp>
#include <vgr/culling.hpp>
#include <vgr/residency.hpp>
#include <vgr/streamer.hpp>

#include <ssdf/camera.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

// A 10 x 10 grid of unit boxes, 3 m apart on the XZ plane, one object each.
fs::path make_grid_package(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("ssdf_cull_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  data_tools::PackageWriter w(dir, {});
  for (int i = 0; i < 10; ++i)
    for (int k = 0; k < 10; ++k) {
      const vgr_test::BoxMesh m = vgr_test::unit_box_mesh(glm::vec3(i * 3.0f, 0.0f, k * 3.0f));
      w.add_mesh(w.add_object("box_" + std::to_string(i) + "_" + std::to_string(k)), m.positions, m.indices);
    }
  w.commit();
  return dir;
}

}  // namespace

TEST(Frustum, ClassifiesBoxes) {
  ssdf::Camera cam;
  cam.position = {0, 0, 10};
  cam.target = {0, 0, 0};
  ssdf::ViewParams v = ssdf::make_view(cam);
  vgr::Frustum f(v.projection * v.view);
  EXPECT_EQ(f.classify({glm::vec3(-0.5f), glm::vec3(0.5f)}), vgr::Frustum::Side::Inside);
  EXPECT_EQ(f.classify({glm::vec3(-0.5f, -0.5f, 11.0f), glm::vec3(0.5f, 0.5f, 12.0f)}), vgr::Frustum::Side::Outside);
  EXPECT_EQ(f.classify({glm::vec3(100, -1, -1), glm::vec3(101, 1, 1)}), vgr::Frustum::Side::Outside);
  EXPECT_EQ(f.classify({glm::vec3(-100, -1, -1), glm::vec3(100, 1, 1)}), vgr::Frustum::Side::Intersects);
}

TEST(Culling, MatchesBruteForceAndDilationKeepsNearbyChunks) {
  fs::path dir = make_grid_package("brute");
  vgr::Package pkg = vgr::Package::open(dir);
  const vgr::Manifest& m = pkg.manifest();
  vgr::ChunkBounds bounds = vgr::rest_chunk_bounds(m);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-10.0f, 40.0f);
  for (int trial = 0; trial < 50; ++trial) {
    ssdf::Camera cam;
    cam.position = {u(rng), 2.0f + 0.2f * u(rng), u(rng)};
    cam.target = {u(rng), 0.0f, u(rng)};
    cam.fov_y_deg = 30.0f + trial;
    if (glm::length(cam.target - cam.position) < 1.0f) continue;
    ssdf::ViewParams v = ssdf::make_view(cam);
    vgr::Frustum f(v.projection * v.view);
    for (float dilate : {0.0f, 2.0f}) {
      vgr::CullStats st;
      std::vector<uint32_t> got = vgr::cull_chunks(m, bounds, f, cam.position, dilate, &st);
      std::vector<uint32_t> want;
      for (uint32_t c = 0; c < m.chunks.size(); ++c)
        if (f.classify(bounds.world[c].dilated(dilate)) != vgr::Frustum::Side::Outside) want.push_back(c);
      std::vector<uint32_t> sorted = got;
      std::sort(sorted.begin(), sorted.end());
      EXPECT_EQ(sorted, want) << "trial " << trial << " dilate " << dilate;
      // Front to back.
      for (size_t i = 1; i < got.size(); ++i)
        EXPECT_LE(vgr::distance_squared(bounds.world[got[i - 1]], cam.position),
                  vgr::distance_squared(bounds.world[got[i]], cam.position));
    }
  }
  fs::remove_all(dir);
}

TEST(Culling, MovedChunksUseTheirCurrentBounds) {
  fs::path dir = make_grid_package("moved");
  vgr::Package pkg = vgr::Package::open(dir);
  const vgr::Manifest& m = pkg.manifest();
  vgr::ChunkBounds bounds = vgr::rest_chunk_bounds(m);
  ssdf::Camera cam;
  cam.position = {-20, 0.5f, 0.5f};
  cam.target = {-30, 0.5f, 0.5f};  // looking away from the grid
  ssdf::ViewParams v = ssdf::make_view(cam);
  vgr::Frustum f(v.projection * v.view);
  EXPECT_TRUE(vgr::cull_chunks(m, bounds, f, cam.position, 0.0f).empty());
  // Move chunk 7 in front of the camera.
  bounds.world[7] = {glm::vec3(-26, 0, 0), glm::vec3(-25, 1, 1)};
  bounds.moved[7] = 1;
  EXPECT_EQ(vgr::cull_chunks(m, bounds, f, cam.position, 0.0f), std::vector<uint32_t>{7});
  fs::remove_all(dir);
}

TEST(LruBudget, EvictsLeastRecentlyUsedNeverThisFramesAndNeverExceeds) {
  vgr::LruBudget lru(100);
  bool ok = false;
  EXPECT_TRUE(lru.insert(1, 40, 1, &ok).empty());
  EXPECT_TRUE(ok);
  EXPECT_TRUE(lru.insert(2, 40, 1, &ok).empty());
  lru.touch(1, 2);
  // Frame 2: 2 is older than 1; inserting 30 more evicts 2.
  EXPECT_EQ(lru.insert(3, 30, 2, &ok), std::vector<uint32_t>{2});
  EXPECT_TRUE(ok);
  EXPECT_EQ(lru.used(), 70u);
  // Everything in use this frame: an oversize insert is refused, budget kept.
  lru.touch(3, 2);
  EXPECT_TRUE(lru.insert(4, 50, 2, &ok).empty());
  EXPECT_FALSE(ok);
  EXPECT_LE(lru.used(), lru.budget());
  EXPECT_EQ(lru.erase(1), 40u);
  EXPECT_FALSE(lru.contains(1));
}

// The prefetch policy (docs/architecture.md §5: visible > relevant > prefetch): a
// low-priority insert evicts only entries last used before protect_from,
// never more than the budget, and is refused rather than evict one in use.
TEST(LruBudget, UnprotectedInsertNeverEvictsRecentlyUsedEntries) {
  vgr::LruBudget lru(100);
  bool ok = false;
  lru.insert(1, 30, 1, &ok);  // used in frame 1 only
  lru.insert(2, 30, 5, &ok);  // used in the previous frame (protect_from = 5)
  lru.insert(3, 30, 6, &ok);  // used in this frame
  EXPECT_EQ(lru.available(5), 10u + 30u);  // free + entry 1
  // 35 bytes: only entry 1 may go.
  EXPECT_EQ(lru.insert_unprotected(4, 35, 6, 5, &ok), std::vector<uint32_t>{1});
  EXPECT_TRUE(ok);
  EXPECT_TRUE(lru.contains(2));
  EXPECT_TRUE(lru.contains(3));
  EXPECT_EQ(lru.used(), 95u);
  // Nothing evictable is left: refused, nothing evicted, budget kept.
  EXPECT_TRUE(lru.insert_unprotected(5, 20, 6, 5, &ok).empty());
  EXPECT_FALSE(ok);
  EXPECT_FALSE(lru.contains(5));
  EXPECT_TRUE(lru.contains(2) && lru.contains(3) && lru.contains(4));
  EXPECT_LE(lru.used(), lru.budget());
  // A later frame: entries 2-4 are old now and make room.
  EXPECT_EQ(lru.available(7), 100u);
}

// Prefetch requests are cancelled by cancel_prefetch_except, not by the
// renderer's per-round retain_only(keep, false); other requests the reverse.
TEST(ChunkStreamer, PrefetchRequestsHaveTheirOwnCancellation) {
  fs::path dir = make_grid_package("prefetch_cancel");
  vgr::Package pkg = vgr::Package::open(dir);
  std::atomic<bool> release{false};
  vgr::ChunkStreamer s(pkg, 1, [&](uint32_t c) -> vgr::ChunkMesh {
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    return pkg.load_chunk(c);
  });
  s.request(0, vgr::ChunkPriority::Visible, 0.0f);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the worker takes chunk 0 and blocks
  for (uint32_t c = 1; c <= 4; ++c) s.request(c, vgr::ChunkPriority::Relevant, float(c));
  for (uint32_t c = 5; c <= 10; ++c) s.request(c, vgr::ChunkPriority::Prefetch, float(c));
  EXPECT_EQ(s.retain_only({1}, /*include_prefetch=*/false), 3u);  // 2, 3, 4
  EXPECT_EQ(s.cancel_prefetch_except({5, 6}), 4u);                // 7..10 stale
  release = true;
  std::vector<std::pair<uint32_t, vgr::ChunkPriority>> got;
  for (int spins = 0; spins < 500 && (s.pending() > 0 || got.size() < 4); ++spins) {
    s.wait_for_completed(20);
    for (vgr::LoadedChunk& lc : s.take_completed()) got.push_back({lc.index, lc.priority});
  }
  std::sort(got.begin(), got.end());
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[0], std::pair(0u, vgr::ChunkPriority::Visible));
  EXPECT_EQ(got[1], std::pair(1u, vgr::ChunkPriority::Relevant));
  EXPECT_EQ(got[2], std::pair(5u, vgr::ChunkPriority::Prefetch));
  EXPECT_EQ(got[3], std::pair(6u, vgr::ChunkPriority::Prefetch));
  fs::remove_all(dir);
}

TEST(ChunkStreamer, DecodesEveryRequestedChunkOnce) {
  fs::path dir = make_grid_package("stream");
  vgr::Package pkg = vgr::Package::open(dir);
  std::atomic<int> loads{0};
  vgr::ChunkStreamer s(pkg, 2, [&](uint32_t c) {
    ++loads;
    return pkg.load_chunk(c);
  });
  for (uint32_t c = 0; c < 100; ++c) s.request(c, vgr::ChunkPriority::Relevant, float(c));
  for (uint32_t c = 0; c < 100; ++c) s.request(c, vgr::ChunkPriority::Visible, float(c));  // re-prioritise
  std::vector<int> got(100, 0);
  for (int spins = 0; spins < 1000 && s.pending() > 0; ++spins) {
    s.wait_for_completed(50);
    for (vgr::LoadedChunk& lc : s.take_completed()) {
      EXPECT_TRUE(lc.error.empty()) << lc.error;
      EXPECT_EQ(lc.mesh.triangle_count(), 12u);
      got[lc.index]++;
    }
  }
  for (vgr::LoadedChunk& lc : s.take_completed()) got[lc.index]++;
  for (int g : got) EXPECT_EQ(g, 1);
  EXPECT_EQ(loads.load(), 100);
  fs::remove_all(dir);
}

TEST(ChunkStreamer, CancelsIrrelevantRequestsAndReportsErrors) {
  fs::path dir = make_grid_package("cancel");
  vgr::Package pkg = vgr::Package::open(dir);
  std::atomic<bool> release{false};
  vgr::ChunkStreamer s(pkg, 1, [&](uint32_t c) -> vgr::ChunkMesh {
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    if (c == 5) throw vgr::PackageError("chunk 5: corrupt");
    return pkg.load_chunk(c);
  });
  for (uint32_t c = 0; c < 20; ++c) s.request(c, vgr::ChunkPriority::Prefetch, float(c));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // worker takes chunk 0 and blocks
  size_t cancelled = s.retain_only({0, 5});
  EXPECT_EQ(cancelled, 18u);
  release = true;
  std::vector<vgr::LoadedChunk> all;
  for (int spins = 0; spins < 500 && (s.pending() > 0 || all.size() < 2); ++spins) {
    s.wait_for_completed(20);
    for (vgr::LoadedChunk& lc : s.take_completed()) all.push_back(std::move(lc));
  }
  ASSERT_EQ(all.size(), 2u);
  for (const vgr::LoadedChunk& lc : all) {
    if (lc.index == 5) EXPECT_NE(lc.error.find("corrupt"), std::string::npos);
    else EXPECT_EQ(lc.index, 0u);
  }
  fs::remove_all(dir);
}
