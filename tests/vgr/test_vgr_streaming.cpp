// The visibility-guided renderer on llvmpipe (docs/architecture.md §5), its
// streaming: budgets over a fly-through, prefetch along the camera motion,
// a relevant set larger than the budget, completeness with a slow loader and
// a broken chunk.
#include "vgr_test_scenes.hpp"

#include <vgr/scene_renderer.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <thread>

namespace fs = std::filesystem;
using namespace vgr_test;

// ---------------------------------------------------------------------------
// Budgets: a fly-through over 4 x the budgets stays within them and completes.
// ---------------------------------------------------------------------------

TEST(VgrBudget, FlyThroughStaysWithinBudgetsAndCompletes) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("budget", 8, 8, 8)};  // 64 chunks of 768 triangles
  vgr::Package pkg = vgr::Package::open(dir.path);
  uint64_t total = 0;
  for (const vgr::ChunkInfo& c : pkg.manifest().chunks) total += (uint64_t(c.vertices) + c.triangles) * 12;
  vgr::SceneRendererOptions opt;
  opt.gpu_budget_bytes = total / 4;
  opt.cache_budget_bytes = total / 5;
  vgr::SceneRenderer small(pkg, ctx, opt);
  vgr::SceneRenderer reference(pkg, ctx);
  // Down the corridor between columns 3 and 4, eye height 1 m, 6 m of view.
  for (int f = 0; f < 8; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const float z = 1.0f - 1.8f * f;
    ssdf::Camera cam = camera({7.3f, 1.0f, z}, {7.3f + 0.4f * std::sin(0.7f * f), 0.9f, z - 4.0f}, 64, 48, 6.0f);
    vgr::RenderRequest req = grid_request(cam, 0.6f);
    vgr::RenderResult a = small.render(req);
    req.culling = false;
    vgr::RenderResult b = reference.render(req);
    ASSERT_TRUE(a.complete) << a.stats_json;
    EXPECT_FALSE(a.vgr.budget_exceeded);
    EXPECT_LE(a.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
    EXPECT_LE(a.vgr.cpu_peak_bytes, opt.cache_budget_bytes);
    EXPECT_LE(a.vgr.gpu_resident_bytes, opt.gpu_budget_bytes);
    EXPECT_LE(a.vgr.cpu_resident_bytes, opt.cache_budget_bytes);
    EXPECT_GT(a.vgr.chunks_drawn, 0u);
    EXPECT_TRUE(same_bits(a.distance, b.distance));
    EXPECT_EQ(a.nearest_id, b.nearest_id);
  }
  EXPECT_GE(total, 4 * opt.gpu_budget_bytes);
}

// Prefetch along the camera motion (docs/architecture.md §5): walking along a row of
// pillars, the renderer requests what the extrapolated camera will need; those
// chunks arrive in the CPU cache and later frames find them there (CPU hits,
// which a forward walk without prefetch never has); under budgets a few
// chunks wide every frame is still complete and within both budgets (a
// prefetch takes only room nothing in use holds and never the GPU); turning
// back makes the queued prefetches stale and they are cancelled.
TEST(VgrPrefetch, WalkIssuesPrefetchesThatBecomeHitsAndNeverCostAFrame) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("prefetch", 2, 40, 4)};  // 80 chunks of 192 triangles, 2 m apart along +x
  vgr::Package pkg = vgr::Package::open(dir.path);
  const uint64_t chunk = (uint64_t(pkg.manifest().chunks[0].vertices) + pkg.manifest().chunks[0].triangles) * 12;
  // One frame sees ~5 columns (10 chunks): room for ~2 frames on the GPU, ~3 in the CPU cache.
  constexpr int kFrames = 12, kTurn = 10;
  auto walk = [&](bool prefetch, std::vector<vgr::FrameStats>& frames) {
    vgr::SceneRendererOptions opt;
    opt.prefetch = prefetch;
    opt.gpu_budget_bytes = 24 * chunk;
    opt.cache_budget_bytes = 32 * chunk;
    opt.decode_workers = 1;
    opt.loader = [&](uint32_t c) {
      // Pillars from x = 18 m on lie at the end of the walk and beyond (what
      // the last forward frames prefetch): slow, so some are still queued
      // when the walk turns back.
      const bool far = pkg.manifest().chunks[c].bounds.min.x > 17.9f;
      std::this_thread::sleep_for(std::chrono::milliseconds(far ? 400 : 2));
      return pkg.load_chunk(c);
    };
    vgr::SceneRenderer r(pkg, ctx, opt);
    // 10 frames forward (1.5 m each, to x = 15.5 m), then 2 back.
    for (int f = 0; f < kFrames; ++f) {
      const float x = f < kTurn ? 2.0f + 1.5f * f : 2.0f + 1.5f * (2 * kTurn - 2 - f);
      ssdf::Camera cam = camera({x, 1.0f, 3.0f}, {x + 0.5f, 1.0f, -2.0f}, 48, 36, 8.0f, 50.0f);
      vgr::RenderResult res = r.render(grid_request(cam, 0.3f));
      SCOPED_TRACE("frame " + std::to_string(f) + (prefetch ? " prefetch" : ""));
      EXPECT_TRUE(res.complete) << res.stats_json;
      EXPECT_FALSE(res.vgr.budget_exceeded);
      EXPECT_LE(res.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
      EXPECT_LE(res.vgr.cpu_peak_bytes, opt.cache_budget_bytes);
      frames.push_back(res.vgr);
    }
  };
  std::vector<vgr::FrameStats> on, off;
  walk(true, on);
  walk(false, off);
  uint32_t issued = 0, arrived = 0, cpu_hits_on = 0, cpu_hits_off = 0, cancelled_after_turn = 0;
  for (size_t f = 0; f < on.size(); ++f) {
    issued += on[f].prefetch_requests;
    arrived += on[f].prefetch_arrived;
    if (f < size_t(kTurn)) cpu_hits_on += on[f].cpu_hits, cpu_hits_off += off[f].cpu_hits;
    if (f >= size_t(kTurn)) cancelled_after_turn += on[f].prefetch_cancelled;
    EXPECT_EQ(off[f].prefetch_requests, 0u);
  }
  EXPECT_EQ(on[0].prefetch_requests, 0u);  // one camera: no motion to extrapolate yet
  EXPECT_GT(issued, 0u);
  EXPECT_GT(arrived, 0u);
  EXPECT_GT(cpu_hits_on, 0u);     // prefetched chunks were there when needed
  EXPECT_EQ(cpu_hits_off, 0u);    // a forward walk revisits nothing
  EXPECT_GT(cancelled_after_turn, 0u);
  // The same images either way: prefetch changes only where chunks wait.
  EXPECT_EQ(on.back().relevant_chunks, off.back().relevant_chunks);
}

TEST(VgrBudget, RelevantSetLargerThanBudgetIsFlaggedNotHidden) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("tiny_budget", 3, 3, 4)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRendererOptions opt;
  opt.gpu_budget_bytes = 4096;  // less than two chunks
  opt.cache_budget_bytes = 4096;
  vgr::SceneRenderer r(pkg, ctx, opt);
  vgr::RenderResult res = r.render(grid_request(camera({2.3f, 6.0f, 6.0f}, {2.3f, 0.5f, -2.0f}, 48, 48), 0.5f));
  EXPECT_FALSE(res.complete);
  EXPECT_TRUE(res.vgr.budget_exceeded);
  EXPECT_GT(res.vgr.missing_relevant, 0u);
  EXPECT_LE(res.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
  EXPECT_NE(res.stats_json.find("\"complete\": false"), std::string::npos);
}

// ---------------------------------------------------------------------------
// Completeness with a slow loader.
// ---------------------------------------------------------------------------

TEST(VgrCompleteness, SlowLoaderProgressiveIsFlaggedDefaultWaitIsComplete) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("slow", 4, 4, 4)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRendererOptions opt;
  opt.decode_workers = 1;
  opt.loader = [&pkg](uint32_t c) {
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
    return pkg.load_chunk(c);
  };
  vgr::SceneRenderer slow(pkg, ctx, opt);
  vgr::SceneRenderer reference(pkg, ctx);
  const ssdf::Camera cam = camera({3.3f, 5.0f, 5.0f}, {3.3f, 0.5f, -3.0f}, 48, 48);
  vgr::RenderRequest req = grid_request(cam, 0.8f);

  req.progressive = true;
  vgr::RenderResult p = slow.render(req);
  EXPECT_FALSE(p.complete);
  EXPECT_GT(p.vgr.missing_relevant, 0u);
  EXPECT_GT(p.vgr.pending_requests, 0u);
  EXPECT_NE(p.stats_json.find("\"complete\": false"), std::string::npos);

  // A deadline shorter than one decode: incomplete, flagged.
  req.progressive = false;
  req.deadline_ms = 5.0;
  vgr::SceneRenderer slow2(pkg, ctx, opt);
  vgr::RenderResult d = slow2.render(req);
  EXPECT_FALSE(d.complete);
  EXPECT_TRUE(d.vgr.deadline_hit);

  req.deadline_ms = 0.0;
  vgr::RenderResult w = slow.render(req);
  EXPECT_TRUE(w.complete);
  EXPECT_EQ(w.vgr.missing_relevant, 0u);
  EXPECT_NE(w.stats_json.find("\"complete\": true"), std::string::npos);
  req.culling = false;
  vgr::RenderResult ref = reference.render(req);
  EXPECT_TRUE(same_bits(w.distance, ref.distance));
  // The progressive frame drew less, so it may differ; it must never claim
  // more geometry than it had.
  EXPECT_LT(p.vgr.chunks_drawn, w.vgr.chunks_drawn);
}

TEST(VgrCompleteness, BrokenChunkIsAnErrorNamingIt) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("broken", 2, 2, 2)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  const vgr::ChunkInfo& c0 = pkg.manifest().chunks[0];
  {
    std::ofstream f(dir.path / c0.file, std::ios::binary | std::ios::trunc);
    f << "not draco";
  }
  vgr::SceneRenderer r(pkg, ctx);
  try {
    r.render(grid_request(camera({1.3f, 3.0f, 5.0f}, {1.3f, 0.5f, -1.0f}, 32, 32), 0.5f));
    FAIL() << "expected a PackageError";
  } catch (const vgr::PackageError& e) {
    EXPECT_NE(std::string(e.what()).find(c0.file), std::string::npos) << e.what();
  }
}
