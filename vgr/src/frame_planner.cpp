// The frame planner of the visibility-guided renderer (docs/architecture.md §5); see
// frame_planner.hpp.
//
// Why the relevance test is conservative (the argument the tests check):
// let C be a chunk and B its world box grown by D (plus a rounding margin ε).
// If some point q of C lies within D of a visible point p(x), then p(x) lies
// in B (B contains the D-ball around every point of the box, a fortiori
// around q). The ray through pixel x reaches p(x) inside B, so it enters B at
// a linear depth <= depth(p(x)): a front face of B covers x at a depth in
// front of (or at) the visible depth there, and its occlusion query (depth
// GEQUAL in reversed Z, only on pixels with a surface) passes — unless the
// camera is inside B or B crosses the near plane, where the entry point is
// clipped; those boxes are relevant without a query. Contrapositive: a chunk
// whose dilated box has no fragment in front of the visible depth holds no
// point within D of any visible point, so it cannot change d(x) (every kernel
// only counts fragments with |P(f) - p(x)| < D), nor xray (a fragment behind
// p(x) on its pixel within D is such a point). directed (a march that may
// stop at a fragment just beyond D) and xray-back (which measures from A's
// back side, possibly more than D behind p(x)) get every frustum candidate
// instead: conservative, not tight.
// The visible depth itself is exact once every potentially visible chunk is
// resident: a chunk left out of the visibility draw has a box whose front
// faces lie behind the depth of what was drawn (a subset of the scene, so
// that depth is at or behind the true one), hence every triangle in it is
// hidden. A potentially visible chunk that is not resident is relevant
// (requested at visible priority) whatever its dilated box meets: its own
// pixels may have no surface in the depth yet, where the relevance query
// counts nothing. Until they are in, the depth is too far, which only makes
// more chunks relevant; the frame is complete only once every chunk found
// relevant is resident, so the image equals the one with every chunk. The
// margin ε (1 mm + 1e-5 of the distance) dominates the rounding of
// rasterised depths (reversed-Z float depth, ~1e-7 relative).
#include "frame_planner.hpp"

#include "visibility_backend.hpp"
#include "gpu_residency.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace vgr {

float box_margin(const Aabb& box, const glm::vec3& eye) {
  return 1e-3f + 1e-5f * (std::sqrt(distance_squared(box, eye)) + glm::length(box.extent()));
}

bool relevance_test_applies(bool culling, ssdf::KernelType k) {
  return culling && k != ssdf::KernelType::Directed && k != ssdf::KernelType::XRayBack;
}

float near_clip_radius(const ssdf::ViewParams& view) {
  const float tx = 1.0f / view.projection[0][0], ty = 1.0f / view.projection[1][1];
  return 1.01f * view.near * std::sqrt(1.0f + tx * tx + ty * ty);
}

std::vector<uint32_t> frame_candidates(const RenderUnits& units, const ssdf::ViewParams& view, const glm::vec3& eye,
                                       float radius, bool culling) {
  const SceneState& state = units.state;
  const uint32_t chunks = units.chunk_count();
  std::vector<uint32_t> out;
  if (!culling) {
    for (uint32_t c = 0; c < chunks; ++c)
      if (!state.chunk_is_deformable(c)) out.push_back(c);
    for (uint32_t i = 0; i < state.deformables().size(); ++i) out.push_back(chunks + i);
    return out;
  }
  const Frustum frustum(view.projection * view.view);
  CullStats cs;
  std::vector<uint32_t> culled = cull_chunks(units.package.manifest(), state.chunk_bounds(), frustum, eye, radius, &cs);
  std::vector<std::pair<float, uint32_t>> keyed;
  keyed.reserve(culled.size() + state.deformables().size());
  for (uint32_t c : culled) keyed.push_back({distance_squared(state.chunk_bounds().world[c], eye), c});
  for (uint32_t i = 0; i < state.deformables().size(); ++i) {
    const Aabb& b = state.deformables()[i].world_bounds;
    if (frustum.classify(b.dilated(radius)) != Frustum::Side::Outside)
      keyed.push_back({distance_squared(b, eye), chunks + i});
  }
  std::stable_sort(keyed.begin(), keyed.end());  // chunks come sorted; ties keep chunk order
  for (auto& k : keyed) out.push_back(k.second);
  return out;
}

// What an occlusion query against an empty depth would say, or more (the
// plane test is conservative); the rest can only be relevant through a
// visible surface and waits for the next, GL, round.
std::vector<uint32_t> cold_round(const RenderUnits& units, const ssdf::ViewParams& view, const glm::vec3& eye,
                                 const std::vector<uint32_t>& cand, std::vector<uint8_t>& visible) {
  const Frustum frustum(view.projection * view.view);
  std::vector<uint32_t> relevant;
  for (uint32_t u : cand) {
    const Aabb b = units.box(u);
    if (!units.is_chunk(u) || frustum.classify(b.dilated(box_margin(b, eye))) != Frustum::Side::Outside) {
      visible[u] = 1;
      relevant.push_back(u);
    }
  }
  return relevant;
}

WaitSet choose_wait_set(const std::vector<uint32_t>& still, const std::vector<uint8_t>& visible) {
  WaitSet w;
  for (uint32_t c : still)
    if (visible[c]) w.chunks.push_back(c);
  if (w.chunks.empty()) w.chunks = still;
  w.final = w.chunks.size() == still.size() &&
            !std::any_of(still.begin(), still.end(), [&](uint32_t c) { return visible[c] != 0; });
  return w;
}

std::vector<uint32_t> draw_order(const RenderUnits& units, std::vector<uint32_t> selected) {
  std::sort(selected.begin(), selected.end(), [&](uint32_t a, uint32_t b) {
    return std::pair(units.order(a), a) < std::pair(units.order(b), b);
  });
  return selected;
}

FramePlanner::FramePlanner(const RenderUnits& units, GpuResidency& residency, ChunkStreamer& streamer)
    : units_(units), residency_(residency), streamer_(streamer) {}

void FramePlanner::forget_visible() { std::fill(prev_visible_.begin(), prev_visible_.end(), 0); }

bool FramePlanner::any_chunk_resident(const std::vector<uint32_t>& cand) const {
  for (uint32_t u : cand)
    if (units_.is_chunk(u) && residency_.on_gpu(u)) return true;
  return false;
}

void FramePlanner::absorb(FrameStats& fs) {
  residency_.set_stats(&fs);
  residency_.absorb(streamer_, need_, prev_frame_first_epoch_);
}

// Steps (2)-(3) on what is resident now. Returns the relevant units (a
// superset of the truly relevant ones while visible chunks are missing).
// visible[u]: 1 = visible in the depth of this round (resident), or
// potentially visible and not resident (must be loaded: its pixels are
// unknown until it is drawn, so it is relevant whatever lies behind it).
// seed[u]: what to draw first (previous round / frame).
std::vector<uint32_t> FramePlanner::visibility_and_relevance(const ssdf::ViewParams& view, const glm::vec3& eye,
                                                             float radius, const std::vector<uint32_t>& cand,
                                                             const std::vector<uint8_t>& seed,
                                                             std::vector<uint8_t>& visible, VisibilityBackend& vis,
                                                             FrameStats& fs) {
  using DrawMode = VisibilityBackend::DrawMode;
  using BoxTest = VisibilityBackend::BoxTest;
  const float near_r = near_clip_radius(view);
  auto near_hit = [&](const Aabb& b) { return distance_squared(b, eye) <= near_r * near_r; };
  auto draw_of = [&](uint32_t u) {
    return MeshDraw{residency_.unit_mesh(u), units_.state.transform(units_.object(u)), u};
  };

  auto tv = Clock::now();
  vis.begin(view);
  // (2a) The seed (previous round's / frame's visible set) front to back,
  // each draw wrapped in a query (CHC++, Mattausch et al. 2008).
  std::vector<MeshDraw> draws;
  std::vector<uint32_t> seeded, rest;
  for (uint32_t u : cand) {
    if (seed[u] && residency_.unit_resident(u)) {
      draws.push_back(draw_of(u));
      seeded.push_back(u);
    } else {
      rest.push_back(u);
    }
  }
  std::vector<uint8_t> passed = vis.draw(draws, DrawMode::WriteQuery);
  for (size_t i = 0; i < seeded.size(); ++i) visible[seeded[i]] = passed[i];
  // (2b) The rest by their boxes against that depth: a box whose front
  // faces are all behind it holds no visible triangle.
  std::vector<Aabb> boxes;
  std::vector<uint32_t> queried, potential;
  for (uint32_t u : rest) {
    const Aabb b = units_.box(u);
    const Aabb g = b.dilated(box_margin(b, eye));
    if (near_hit(g)) {
      potential.push_back(u);
    } else {
      boxes.push_back(g);
      queried.push_back(u);
    }
  }
  std::vector<uint8_t> occ = vis.query_boxes(boxes, BoxTest::Occlusion);
  for (size_t i = 0; i < queried.size(); ++i)
    if (occ[i]) potential.push_back(queried[i]);
  // (2c) Draw the potentially visible resident ones; the missing ones
  // must be loaded (relevant without a test).
  draws.clear();
  std::vector<uint8_t> must(visible.size(), 0);
  for (uint32_t u : potential) {
    visible[u] = 1;  // drawn first next round / frame
    if (residency_.unit_resident(u))
      draws.push_back(draw_of(u));
    else
      must[u] = 1;
  }
  vis.draw(draws, DrawMode::Write);
  fs.visibility_ms += ms_since(tv);

  // (3) Relevance of every resident candidate (visible ones pass: their
  // own samples are the depth, and their dilated box lies in front of
  // them): boxes dilated by D against the visible depth, only where there
  // is a surface (the argument at the top). Testing instead of trusting
  // `visible` keeps a chunk drawn before its occluder out of the set.
  auto tr = Clock::now();
  std::vector<uint32_t> relevant;
  boxes.clear();
  queried.clear();
  for (uint32_t u : cand) {
    if (must[u]) {
      relevant.push_back(u);
      continue;
    }
    const Aabb b = units_.box(u).dilated(radius);
    const Aabb g = b.dilated(box_margin(b, eye));
    if (near_hit(g)) {
      relevant.push_back(u);
    } else {
      boxes.push_back(g);
      queried.push_back(u);
    }
  }
  std::vector<uint8_t> rel = vis.query_boxes(boxes, BoxTest::Relevance);
  for (size_t i = 0; i < queried.size(); ++i)
    if (rel[i]) relevant.push_back(queried[i]);
  vis.end();
  fs.relevance_ms += ms_since(tr);
  return relevant;
}

// Absorbs decodes until every chunk of `set` is on the GPU. False at the
// deadline (0 = none) or when a chunk of the set could not be kept.
bool FramePlanner::wait_for(const std::vector<uint32_t>& set, double deadline_ms, Clock::time_point t_start,
                            FrameStats& fs) {
  auto tw = Clock::now();
  bool ok = true;
  for (;;) {
    bool all = true;
    for (uint32_t c : set) all = all && residency_.on_gpu(c);
    if (all) break;
    if (fs.budget_exceeded) {
      ok = false;
      break;
    }
    double wait = 1000.0;
    if (deadline_ms > 0.0) {
      const double left = deadline_ms - ms_since(t_start);
      if (left <= 0.0) {
        ok = false;
        break;
      }
      wait = std::min(wait, left);
    }
    if (streamer_.wait_for_completed(wait)) absorb(fs);
  }
  fs.wait_ms += ms_since(tw);
  return ok;
}

std::vector<uint32_t> FramePlanner::plan(const RenderRequest& req, const ssdf::ViewParams& view,
                                         VisibilityBackend& vis, FrameStats& fs) {
  const Manifest& m = units_.package.manifest();
  const glm::vec3 eye = req.camera.position;
  const float radius = req.params.radius_m;
  const bool relevance = relevance_test_applies(req.culling, req.params.kernel);
  fs.relevance_test = relevance;
  const uint32_t chunk_count = units_.chunk_count();
  const uint32_t unit_count = units_.count();
  if (prev_visible_.size() != unit_count) prev_visible_.assign(unit_count, 0);
  need_.assign(chunk_count, 0);
  seen_.assign(chunk_count, 0);
  residency_.set_stats(&fs);
  LruBudget& cpu = residency_.cpu();
  LruBudget& gpu = residency_.gpu();

  const std::vector<uint32_t> cand = frame_candidates(units_, view, eye, radius, req.culling);
  fs.chunks_in_frustum = 0;
  for (uint32_t u : cand) fs.chunks_in_frustum += units_.is_chunk(u);
  const auto t_start = Clock::now();
  std::vector<uint8_t> visible(unit_count, 0), seed = prev_visible_;
  std::vector<uint32_t> relevant;
  prev_frame_first_epoch_ = frame_first_epoch_;
  frame_first_epoch_ = residency_.epoch() + 1;
  for (;;) {
    residency_.next_epoch();
    const uint64_t epoch = residency_.epoch();
    ++fs.iterations;
    absorb(fs);
    std::fill(visible.begin(), visible.end(), 0);
    if (relevance && !any_chunk_resident(cand)) {
      // Cold: no chunk of the view is resident, the visible depth would be
      // empty and every box query would pass. Decide on the CPU what the
      // GL round would (a superset: boxes meeting the view frustum are
      // potentially visible) and request it at once — no GL round.
      relevant = cold_round(units_, view, eye, cand, visible);
      ++fs.cold_rounds;
    } else {
      relevant = relevance ? visibility_and_relevance(view, eye, radius, cand, seed, visible, vis, fs) : cand;
    }
    if (relevance) seed = visible;  // the next round draws these first

    // Residency of the relevant chunks, nearest first (relevant keeps the
    // candidates' front-to-back order for the visible ones, then the rest).
    std::vector<uint32_t> missing;
    uint64_t needed_bytes = 0;
    std::fill(need_.begin(), need_.end(), 0);
    for (uint32_t u : relevant) {
      if (!units_.is_chunk(u)) continue;
      needed_bytes += chunk_bytes(m.chunks[u]);
      cpu.touch(u, epoch);  // its CPU copy (if any) is in use too: no prefetch evicts it
      if (residency_.on_gpu(u)) {
        gpu.touch(u, epoch);
        if (!seen_[u]) ++fs.gpu_hits;
      } else {
        missing.push_back(u);
        if (!seen_[u]) ++(residency_.in_cpu_cache(u) ? fs.cpu_hits : fs.misses);
      }
      seen_[u] = 1;
    }
    if (needed_bytes > gpu.budget()) fs.budget_exceeded = true;
    std::vector<uint32_t> still;
    for (uint32_t c : missing) {
      const ChunkMesh* cached = residency_.cached(c);
      if (cached && residency_.upload(c, *cached)) continue;
      if (cached) {
        // Everything the GPU would have to keep is relevant now: the set
        // does not fit (flagged; never waited for).
        fs.budget_exceeded = true;
        cpu.touch(c, epoch);
      }
      still.push_back(c);
    }
    fs.missing_relevant = uint32_t(still.size());
    if (still.empty()) break;
    if (fs.budget_exceeded) break;  // waiting cannot help: flagged incomplete
    std::vector<uint32_t> keep;
    for (uint32_t c : still) {
      need_[c] = 1;
      if (residency_.in_cpu_cache(c)) continue;
      keep.push_back(c);
      streamer_.request(c, visible[c] ? ChunkPriority::Visible : ChunkPriority::Relevant,
                        std::sqrt(distance_squared(units_.state.chunk_bounds().world[c], eye)));
    }
    fs.cancelled_requests += uint32_t(streamer_.retain_only(keep, /*include_prefetch=*/false));
    if (req.progressive && req.deadline_ms <= 0.0) {
      // Use what is already decoded, never wait for more.
      if (!streamer_.wait_for_completed(0.0)) break;
      continue;
    }
    // Wait for the missing visible chunks if there are any, else for every
    // missing relevant chunk (then the next round finds the frame complete).
    // Waking on every single decode would repeat the visibility pass per
    // chunk.
    const WaitSet wait_set = choose_wait_set(still, visible);
    if (!wait_for(wait_set.chunks, req.deadline_ms, t_start, fs)) {
      fs.deadline_hit = !fs.budget_exceeded;
      // One last round below would only repeat the same answer.
      fs.missing_relevant = 0;
      for (uint32_t c : still) fs.missing_relevant += !residency_.on_gpu(c);
      break;
    }
    if (wait_set.final) {
      // Every potentially visible chunk was resident in this round, so its
      // depth was exact and its relevant set final (only a superset can
      // come from a later round): now that all of it is in, the frame is
      // complete without another visibility pass.
      fs.missing_relevant = 0;
      break;
    }
  }
  fs.complete = fs.missing_relevant == 0;
  uint32_t nvis = 0, nrel = 0;
  for (uint32_t u : cand) nvis += units_.is_chunk(u) && visible[u];
  for (uint32_t u : relevant)
    if (units_.is_chunk(u)) {
      ++nrel;
      fs.relevant_chunks.push_back(u);
    }
  std::sort(fs.relevant_chunks.begin(), fs.relevant_chunks.end());
  fs.chunks_visible = nvis;
  fs.chunks_relevant = nrel;
  if (relevance) prev_visible_ = visible;
  if (fs.complete) fs.cancelled_requests += uint32_t(streamer_.retain_only({}, /*include_prefetch=*/false));
  return relevant;
}

}  // namespace vgr
