// The visibility-guided renderer (docs/architecture.md §5, issue 5); see scene_renderer.hpp.
//
// [SECTION] index
//   units          chunks and deformable objects behind one index
//   residency      CPU cache + GPU set under byte budgets (LruBudget)
//   frame          cull -> visibility -> relevance -> stream, iterated
//   groundtruth    Embree scene following the pose
//   stats          stats.json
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
#include <vgr/scene_renderer.hpp>

#include "gl/visibility_pass.hpp"

#include <vgr/culling.hpp>
#include <vgr/residency.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/colormap.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/row_order.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>
#include <unordered_map>

namespace vgr {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

uint64_t mesh_bytes(const ChunkMesh& m) { return (m.positions.size() + m.indices.size()) * sizeof(float); }
uint64_t chunk_bytes(const ChunkInfo& c) { return (uint64_t(c.vertices) * 3 + uint64_t(c.triangles) * 3) * 4; }

// Rounding margin added to every box (see the argument at the top).
float box_margin(const Aabb& box, const glm::vec3& eye) {
  return 1e-3f + 1e-5f * (std::sqrt(distance_squared(box, eye)) + glm::length(box.extent()));
}

constexpr uint64_t kNotInUse = 0;  // LruBudget frame of entries nothing protects
}  // namespace

struct SceneRenderer::Impl {
  const Package& package;
  const ssdf::GlContext& context;
  SceneRendererOptions options;
  std::function<void(uint32_t, uint32_t)> progress;
  SceneState state;
  ChunkStreamer streamer;

  // [SECTION] residency
  LruBudget cpu;                                     // decoded chunks (cpu_cache)
  LruBudget gpu;                                     // uploaded chunks (gpu_meshes); budget minus deformables
  std::unordered_map<uint32_t, ChunkMesh> cpu_cache;
  std::unordered_map<uint32_t, ssdf::GpuMesh> gpu_meshes;
  std::vector<ssdf::GpuMesh> deformable_meshes;      // parallel to state.deformables()
  std::vector<double> deformable_uploaded_time;
  uint64_t deformable_gpu_bytes = 0;
  uint64_t epoch = 0;                                // LruBudget "frame": one per iteration

  std::unique_ptr<glseam::VisibilityPass> vis;
  std::vector<uint8_t> prev_visible;                 // by unit (CHC++ temporal coherence)
  std::vector<ssdf::Camera> camera_history;          // the last frames' cameras, newest last (prefetch)
  uint64_t frame_first_epoch = 1;                    // epoch of this frame's first iteration
  uint64_t prev_frame_first_epoch = 1;               // ... of the previous frame's (prefetch may not evict since)

  std::unique_ptr<ssdf::ABuffer> abuffer;
  ssdf::ABufferMode abuffer_mode{};
  bool abuffer_triangle_refs = false;  // captured with ABufferOptions::triangle_refs
  bool triangle_subpixel = false;      // ssdf::triangle_subpixel_supported(context), at construction
  std::unique_ptr<ssdf::DistanceKernels> kernels;
  std::unique_ptr<ssdf::GroundTruthScene> truth;
  std::vector<double> truth_key;
  double truth_build_ms = 0.0, truth_decode_ms = 0.0, truth_refit_ms = 0.0;
  // What the truth holds, to follow the pose by updates (see ensure_truth).
  struct TruthMesh {
    uint32_t handle = ssdf::GroundTruthScene::kNoMesh;
    uint32_t chunk = 0;             // source chunk (static objects: re-decoded if ever moved)
    std::vector<float> positions;   // object space, kept for refittable meshes
  };
  std::vector<std::vector<TruthMesh>> truth_meshes;   // by object id - 1
  std::vector<glm::mat4> truth_transforms;            // by object id - 1, the pose the truth holds
  std::vector<uint32_t> truth_deformable_handle;      // by deformable
  std::vector<double> truth_deformable_time;

  // Per-frame scratch.
  FrameStats* fs = nullptr;
  std::vector<uint8_t> need;                          // by chunk: relevant and not resident (this iteration)
  std::vector<uint8_t> seen;                          // by chunk: hit/miss already counted this frame

  Impl(const Package& p, const ssdf::GlContext& c, SceneRendererOptions o)
      : package(p),
        context(c),
        options(std::move(o)),
        state(p),
        streamer(p, options.decode_workers ? options.decode_workers : std::max(1u, std::thread::hardware_concurrency()),
                 options.loader),
        cpu(options.cache_budget_bytes),
        gpu(0) {}

  // ---------------------------------------------------------------- [SECTION] units
  // Unit u < chunks: chunk u; u >= chunks: deformable u - chunks.
  uint32_t chunk_count() const { return uint32_t(package.manifest().chunks.size()); }
  bool is_chunk(uint32_t u) const { return u < chunk_count(); }
  const SceneState::Deformable& deformable(uint32_t u) const { return state.deformables()[u - chunk_count()]; }
  Aabb unit_box(uint32_t u) const {
    return is_chunk(u) ? state.chunk_bounds().world[u] : deformable(u).world_bounds;
  }
  bool resident(uint32_t u) const { return !is_chunk(u) || gpu_meshes.count(u) != 0; }
  const ssdf::GpuMesh* unit_mesh(uint32_t u) const {
    if (!is_chunk(u)) return &deformable_meshes[u - chunk_count()];
    auto it = gpu_meshes.find(u);
    return it == gpu_meshes.end() ? nullptr : &it->second;
  }
  uint32_t unit_object(uint32_t u) const {
    return is_chunk(u) ? package.manifest().chunks[u].object_id : deformable(u).object_id;
  }
  uint32_t unit_order(uint32_t u) const { return is_chunk(u) ? u : deformable(u).order_key; }
  uint64_t unit_triangles(uint32_t u) const {
    return is_chunk(u) ? package.manifest().chunks[u].triangles : deformable(u).model->indices().size() / 3;
  }

  // ---------------------------------------------------------------- [SECTION] residency
  void note_peaks() {
    fs->cpu_peak_bytes = std::max(fs->cpu_peak_bytes, cpu.used());
    fs->gpu_peak_bytes = std::max(fs->gpu_peak_bytes, gpu.used() + deformable_gpu_bytes);
  }

  // Uploads chunk c under the GPU budget; false if everything else resident
  // is in use this iteration (the budget is never exceeded).
  bool upload(uint32_t c, const ChunkMesh& mesh) {
    auto t0 = Clock::now();
    bool ok = false;
    for (uint32_t e : gpu.insert(c, mesh_bytes(mesh), epoch, &ok)) gpu_meshes.erase(e);
    if (!ok) return false;
    gpu_meshes.emplace(c, ssdf::GpuMesh(mesh.positions, mesh.indices));
    fs->upload_ms += ms_since(t0);
    note_peaks();
    if (progress) progress(uint32_t(gpu_meshes.size()), chunk_count());
    return true;
  }

  // Keeps a decoded chunk in the CPU cache; protect = in use this iteration.
  bool cache(uint32_t c, ChunkMesh mesh, bool protect) {
    bool ok = false;
    for (uint32_t e : cpu.insert(c, mesh_bytes(mesh), epoch, &ok)) cpu_cache.erase(e);
    if (!ok) return false;
    if (!protect) cpu.touch(c, kNotInUse);
    cpu_cache[c] = std::move(mesh);
    note_peaks();
    return true;
  }

  // Takes what the decode workers finished: needed chunks go to the GPU (a
  // copy stays in the CPU cache while it fits), the rest into the cache.
  void absorb() {
    for (LoadedChunk& l : streamer.take_completed()) {
      if (!l.error.empty()) throw PackageError(l.error);
      ++fs->chunks_decoded;
      fs->decode_ms += l.decode_ms;
      decoded_triangles += l.mesh.triangle_count();
      const uint32_t c = l.index;
      if (gpu_meshes.count(c)) continue;
      if (!need[c] && l.priority == ChunkPriority::Prefetch) {
        // A prefetch only takes CPU room nothing used in this or the last
        // frame holds (docs/architecture.md §5: visible > relevant > prefetch); never the GPU.
        if (cpu_cache.count(c)) continue;
        bool ok = false;
        for (uint32_t e : cpu.insert_unprotected(c, mesh_bytes(l.mesh), epoch, prev_frame_first_epoch, &ok))
          cpu_cache.erase(e);
        if (ok) {
          cpu_cache[c] = std::move(l.mesh);
          ++fs->prefetch_arrived;
          note_peaks();
        } else {
          ++fs->prefetch_dropped;
        }
      } else if (!need[c]) {
        cache(c, std::move(l.mesh), false);  // no longer relevant
      } else if (upload(c, l.mesh)) {
        cache(c, std::move(l.mesh), false);  // a copy for re-upload after GPU eviction, while it fits
      } else {
        // The GPU holds only chunks in use this round: the relevant set does
        // not fit, the frame cannot complete (flagged, never hidden).
        fs->budget_exceeded = true;
        cache(c, std::move(l.mesh), true);
      }
    }
  }
  uint64_t decoded_triangles = 0;

  // ---------------------------------------------------------------- [SECTION] frame
  void ensure_gl() {
    if (!vis) vis = std::make_unique<glseam::VisibilityPass>();
    if (!kernels) kernels = std::make_unique<ssdf::DistanceKernels>(context);
  }

  void pose(const RenderRequest& req) {
    auto t0 = Clock::now();
    state.update(req.time, req.object_transforms);
    auto& defs = state.deformables();
    for (size_t i = 0; i < defs.size(); ++i)
      if (!(deformable_uploaded_time[i] == defs[i].evaluated_time)) {
        deformable_meshes[i].update_positions(defs[i].positions);
        deformable_uploaded_time[i] = defs[i].evaluated_time;
      }
    fs->dynamics_ms = ms_since(t0);
    fs->objects_moved = state.objects_moved();
  }

  // Candidates front to back: chunks whose D-dilated box meets the frustum,
  // plus deformables likewise; with culling off, every unit.
  std::vector<uint32_t> candidates(const ssdf::ViewParams& view, const glm::vec3& eye, float radius, bool culling) {
    const Manifest& m = package.manifest();
    std::vector<uint32_t> out;
    if (!culling) {
      for (uint32_t c = 0; c < chunk_count(); ++c)
        if (!state.chunk_is_deformable(c)) out.push_back(c);
      for (uint32_t i = 0; i < state.deformables().size(); ++i) out.push_back(chunk_count() + i);
      return out;
    }
    const Frustum frustum(view.projection * view.view);
    CullStats cs;
    std::vector<uint32_t> chunks = cull_chunks(m, state.chunk_bounds(), frustum, eye, radius, &cs);
    std::vector<std::pair<float, uint32_t>> keyed;
    keyed.reserve(chunks.size() + state.deformables().size());
    for (uint32_t c : chunks) keyed.push_back({distance_squared(state.chunk_bounds().world[c], eye), c});
    for (uint32_t i = 0; i < state.deformables().size(); ++i) {
      const Aabb& b = state.deformables()[i].world_bounds;
      if (frustum.classify(b.dilated(radius)) != Frustum::Side::Outside)
        keyed.push_back({distance_squared(b, eye), chunk_count() + i});
    }
    std::stable_sort(keyed.begin(), keyed.end());  // chunks come sorted; ties keep chunk order
    for (auto& k : keyed) out.push_back(k.second);
    return out;
  }

  bool any_chunk_resident(const std::vector<uint32_t>& cand) const {
    for (uint32_t u : cand)
      if (is_chunk(u) && gpu_meshes.count(u)) return true;
    return false;
  }

  // The first round of a cold view (see plan_frame): every candidate whose
  // box (with the rounding margin) meets the undilated view frustum may be
  // visible — what an occlusion query against an empty depth would say, or
  // more (the plane test is conservative) — and is relevant; deformables
  // (always resident) are relevant; the rest can only be relevant through a
  // visible surface and waits for the next, GL, round.
  std::vector<uint32_t> cold_round(const ssdf::ViewParams& view, const glm::vec3& eye, const std::vector<uint32_t>& cand,
                                   std::vector<uint8_t>& visible) {
    const Frustum frustum(view.projection * view.view);
    std::vector<uint32_t> relevant;
    for (uint32_t u : cand) {
      const Aabb b = unit_box(u);
      if (!is_chunk(u) || frustum.classify(b.dilated(box_margin(b, eye))) != Frustum::Side::Outside) {
        visible[u] = 1;
        relevant.push_back(u);
      }
    }
    return relevant;
  }

  // Steps (2)-(3) on what is resident now. Returns the relevant units (a
  // superset of the truly relevant ones while visible chunks are missing).
  // visible[u]: 1 = visible in the depth of this round (resident), or
  // potentially visible and not resident (must be loaded: its pixels are
  // unknown until it is drawn, so it is relevant whatever lies behind it).
  // seed[u]: what to draw first (previous round / frame).
  std::vector<uint32_t> visibility_and_relevance(const ssdf::ViewParams& view, const glm::vec3& eye, float radius,
                                                 const std::vector<uint32_t>& cand, const std::vector<uint8_t>& seed,
                                                 std::vector<uint8_t>& visible) {
    using DrawMode = glseam::VisibilityPass::DrawMode;
    using BoxTest = glseam::VisibilityPass::BoxTest;
    // Boxes within this distance of the eye may be clipped by the near plane
    // (the near rectangle of the guarded frustum lies within it): their
    // front faces cannot be trusted, so they count without a query.
    const float tx = 1.0f / view.projection[0][0], ty = 1.0f / view.projection[1][1];
    const float near_r = 1.01f * view.near * std::sqrt(1.0f + tx * tx + ty * ty);
    auto near_hit = [&](const Aabb& b) { return distance_squared(b, eye) <= near_r * near_r; };
    auto draw_of = [&](uint32_t u) { return glseam::MeshDraw{unit_mesh(u), state.transform(unit_object(u))}; };

    auto tv = Clock::now();
    vis->begin(view);
    // (2a) The seed (previous round's / frame's visible set) front to back,
    // each draw wrapped in a query (CHC++, Mattausch et al. 2008).
    std::vector<glseam::MeshDraw> draws;
    std::vector<uint32_t> seeded, rest;
    for (uint32_t u : cand) {
      if (seed[u] && resident(u)) {
        draws.push_back(draw_of(u));
        seeded.push_back(u);
      } else {
        rest.push_back(u);
      }
    }
    std::vector<uint8_t> passed = vis->draw(draws, DrawMode::WriteQuery);
    for (size_t i = 0; i < seeded.size(); ++i) visible[seeded[i]] = passed[i];
    // (2b) The rest by their boxes against that depth: a box whose front
    // faces are all behind it holds no visible triangle.
    std::vector<Aabb> boxes;
    std::vector<uint32_t> queried, potential;
    for (uint32_t u : rest) {
      const Aabb b = unit_box(u);
      const Aabb g = b.dilated(box_margin(b, eye));
      if (near_hit(g)) {
        potential.push_back(u);
      } else {
        boxes.push_back(g);
        queried.push_back(u);
      }
    }
    std::vector<uint8_t> occ = vis->query_boxes(boxes, BoxTest::Occlusion);
    for (size_t i = 0; i < queried.size(); ++i)
      if (occ[i]) potential.push_back(queried[i]);
    // (2c) Draw the potentially visible resident ones; the missing ones
    // must be loaded (relevant without a test).
    draws.clear();
    std::vector<uint8_t> must(visible.size(), 0);
    for (uint32_t u : potential) {
      visible[u] = 1;  // drawn first next round / frame
      if (resident(u))
        draws.push_back(draw_of(u));
      else
        must[u] = 1;
    }
    vis->draw(draws, DrawMode::Write);
    glFinish();
    fs->visibility_ms += ms_since(tv);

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
      const Aabb b = unit_box(u).dilated(radius);
      const Aabb g = b.dilated(box_margin(b, eye));
      if (near_hit(g)) {
        relevant.push_back(u);
      } else {
        boxes.push_back(g);
        queried.push_back(u);
      }
    }
    std::vector<uint8_t> rel = vis->query_boxes(boxes, BoxTest::Relevance);
    for (size_t i = 0; i < queried.size(); ++i)
      if (rel[i]) relevant.push_back(queried[i]);
    vis->end();
    fs->relevance_ms += ms_since(tr);
    return relevant;
  }

  // Deterministic A-buffer order: chunk index (a deformable at its first
  // chunk's place), the order --no-culling draws too.
  std::vector<ssdf::DrawItem> draw_list(std::vector<uint32_t> units) {
    std::sort(units.begin(), units.end(), [&](uint32_t a, uint32_t b) {
      return std::pair(unit_order(a), a) < std::pair(unit_order(b), b);
    });
    std::vector<ssdf::DrawItem> out;
    for (uint32_t u : units)
      if (const ssdf::GpuMesh* mesh = unit_mesh(u)) {
        out.push_back({mesh, unit_object(u), state.transform(unit_object(u))});
        if (is_chunk(u))
          ++fs->chunks_drawn;
        else
          ++fs->deformables_drawn;
        fs->triangles_drawn += mesh->triangle_count();
      }
    return out;
  }

  // Absorbs decodes until every chunk of `set` is on the GPU. False at the
  // deadline (0 = none) or when a chunk of the set could not be kept.
  bool wait_for(const std::vector<uint32_t>& set, double deadline_ms, Clock::time_point t_start) {
    auto tw = Clock::now();
    bool ok = true;
    for (;;) {
      bool all = true;
      for (uint32_t c : set) all = all && gpu_meshes.count(c) != 0;
      if (all) break;
      if (fs->budget_exceeded) {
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
      if (streamer.wait_for_completed(wait)) absorb();
    }
    fs->wait_ms += ms_since(tw);
    return ok;
  }

  // The iterated frame of the header: returns the units to draw.
  std::vector<uint32_t> plan_frame(const RenderRequest& req, const ssdf::ViewParams& view) {
    const Manifest& m = package.manifest();
    const glm::vec3 eye = req.camera.position;
    const float radius = req.params.radius_m;
    const ssdf::KernelType k = req.params.kernel;
    const bool relevance = req.culling && k != ssdf::KernelType::Directed && k != ssdf::KernelType::XRayBack;
    fs->relevance_test = relevance;
    const uint32_t units = chunk_count() + uint32_t(state.deformables().size());
    if (prev_visible.size() != units) prev_visible.assign(units, 0);
    need.assign(chunk_count(), 0);
    seen.assign(chunk_count(), 0);

    const std::vector<uint32_t> cand = candidates(view, eye, radius, req.culling);
    fs->chunks_in_frustum = 0;
    for (uint32_t u : cand) fs->chunks_in_frustum += is_chunk(u);
    const auto t_start = Clock::now();
    std::vector<uint8_t> visible(units, 0), seed = prev_visible;
    std::vector<uint32_t> relevant;
    prev_frame_first_epoch = frame_first_epoch;
    frame_first_epoch = epoch + 1;
    for (;;) {
      ++epoch;
      ++fs->iterations;
      absorb();
      std::fill(visible.begin(), visible.end(), 0);
      if (relevance && !any_chunk_resident(cand)) {
        // Cold: no chunk of the view is resident, the visible depth would be
        // empty and every box query would pass. Decide on the CPU what the
        // GL round would (a superset: boxes meeting the view frustum are
        // potentially visible) and request it at once — no GL round.
        relevant = cold_round(view, eye, cand, visible);
        ++fs->cold_rounds;
      } else {
        relevant = relevance ? visibility_and_relevance(view, eye, radius, cand, seed, visible) : cand;
      }
      if (relevance) seed = visible;  // the next round draws these first

      // Residency of the relevant chunks, nearest first (relevant keeps the
      // candidates' front-to-back order for the visible ones, then the rest).
      std::vector<uint32_t> missing;
      uint64_t needed_bytes = 0;
      std::fill(need.begin(), need.end(), 0);
      for (uint32_t u : relevant) {
        if (!is_chunk(u)) continue;
        needed_bytes += chunk_bytes(m.chunks[u]);
        cpu.touch(u, epoch);  // its CPU copy (if any) is in use too: no prefetch evicts it
        if (gpu_meshes.count(u)) {
          gpu.touch(u, epoch);
          if (!seen[u]) ++fs->gpu_hits;
        } else {
          missing.push_back(u);
          if (!seen[u]) ++(cpu_cache.count(u) ? fs->cpu_hits : fs->misses);
        }
        seen[u] = 1;
      }
      if (needed_bytes > gpu.budget()) fs->budget_exceeded = true;
      std::vector<uint32_t> still;
      for (uint32_t c : missing) {
        auto it = cpu_cache.find(c);
        if (it != cpu_cache.end() && upload(c, it->second)) continue;
        if (it != cpu_cache.end()) {
          // Everything the GPU would have to keep is relevant now: the set
          // does not fit (flagged; never waited for).
          fs->budget_exceeded = true;
          cpu.touch(c, epoch);
        }
        still.push_back(c);
      }
      fs->missing_relevant = uint32_t(still.size());
      if (still.empty()) break;
      if (fs->budget_exceeded) break;  // waiting cannot help: flagged incomplete
      std::vector<uint32_t> keep;
      for (uint32_t c : still) {
        need[c] = 1;
        if (cpu_cache.count(c)) continue;
        keep.push_back(c);
        streamer.request(c, visible[c] ? ChunkPriority::Visible : ChunkPriority::Relevant,
                         std::sqrt(distance_squared(state.chunk_bounds().world[c], eye)));
      }
      fs->cancelled_requests += uint32_t(streamer.retain_only(keep, /*include_prefetch=*/false));
      if (req.progressive && req.deadline_ms <= 0.0) {
        // Use what is already decoded, never wait for more.
        if (!streamer.wait_for_completed(0.0)) break;
        continue;
      }
      // Wait for the missing visible chunks if there are any (they change
      // the visible depth and so shrink the relevant set: re-test once they
      // are in), else for every missing relevant chunk (then the next round
      // finds the frame complete). Waking on every single decode would
      // repeat the visibility pass per chunk.
      std::vector<uint32_t> wait_set;
      for (uint32_t c : still)
        if (visible[c]) wait_set.push_back(c);
      if (wait_set.empty()) wait_set = still;
      const bool final_set = wait_set.size() == still.size() && !std::any_of(still.begin(), still.end(), [&](uint32_t c) {
        return visible[c] != 0;
      });
      if (!wait_for(wait_set, req.deadline_ms, t_start)) {
        fs->deadline_hit = !fs->budget_exceeded;
        // One last round below would only repeat the same answer.
        fs->missing_relevant = 0;
        for (uint32_t c : still) fs->missing_relevant += gpu_meshes.count(c) == 0;
        break;
      }
      if (final_set) {
        // Every potentially visible chunk was resident in this round, so its
        // depth was exact and its relevant set final (only a superset can
        // come from a later round): now that all of it is in, the frame is
        // complete without another visibility pass.
        fs->missing_relevant = 0;
        break;
      }
    }
    fs->complete = fs->missing_relevant == 0;
    uint32_t nvis = 0, nrel = 0;
    for (uint32_t u : cand) nvis += is_chunk(u) && visible[u];
    for (uint32_t u : relevant)
      if (is_chunk(u)) {
        ++nrel;
        fs->relevant_chunks.push_back(u);
      }
    std::sort(fs->relevant_chunks.begin(), fs->relevant_chunks.end());
    fs->chunks_visible = nvis;
    fs->chunks_relevant = nrel;
    if (relevance) prev_visible = visible;
    if (fs->complete) fs->cancelled_requests += uint32_t(streamer.retain_only({}, /*include_prefetch=*/false));
    return relevant;
  }

  // Prefetch along the camera motion (docs/architecture.md §5, lowest priority): the
  // camera is extrapolated from the last frames (constant velocity of the
  // eye and of the target, averaged over up to kHistory - 1 steps, so one
  // jittery frame does not swing the prediction), one and two frames ahead;
  // the chunks the predicted frusta need (boxes dilated by D, as the cull)
  // that are neither on the GPU nor in the CPU cache are requested nearest
  // first at ChunkPriority::Prefetch, as far as the CPU cache has room that
  // no chunk used in this or the last frame holds. Queued prefetches the new
  // prediction no longer needs are cancelled (stale). Arrivals go to the CPU
  // cache only (absorb): a prefetch never evicts a visible or relevant chunk
  // and never occupies the GPU budget.
  static constexpr size_t kHistory = 3;
  static constexpr uint32_t kMaxPrefetch = 64;
  void prefetch(const RenderRequest& req) {
    const ssdf::Camera& c = req.camera;
    if (!camera_history.empty()) {
      const ssdf::Camera& last = camera_history.back();
      if (last.width != c.width || last.height != c.height || last.fov_y_deg != c.fov_y_deg) camera_history.clear();
    }
    camera_history.push_back(c);
    if (camera_history.size() > kHistory) camera_history.erase(camera_history.begin());
    std::vector<uint32_t> wanted;
    const size_t n = camera_history.size();
    const glm::vec3 dp = n >= 2 ? (c.position - camera_history.front().position) / float(n - 1) : glm::vec3(0.0f);
    const glm::vec3 dt = n >= 2 ? (c.target - camera_history.front().target) / float(n - 1) : glm::vec3(0.0f);
    const bool moving = glm::length(dp) > 1e-6f || glm::length(dt) > 1e-6f;
    if (options.prefetch && req.culling && moving) {
      const Manifest& m = package.manifest();
      std::vector<std::pair<float, uint32_t>> keyed;
      std::vector<uint8_t> taken(chunk_count(), 0);
      for (int ahead = 1; ahead <= 2; ++ahead) {
        ssdf::Camera next = c;
        next.position += float(ahead) * dp;
        next.target += float(ahead) * dt;
        if (glm::length(next.target - next.position) < 1e-6f) continue;
        const ssdf::ViewParams nv = ssdf::make_view(next, req.guard_px);
        for (uint32_t ch : cull_chunks(m, state.chunk_bounds(), Frustum(nv.projection * nv.view), next.position,
                                       req.params.radius_m)) {
          if (taken[ch] || gpu_meshes.count(ch) || cpu_cache.count(ch) || state.chunk_is_deformable(ch)) continue;
          taken[ch] = 1;
          keyed.push_back({std::sqrt(distance_squared(state.chunk_bounds().world[ch], next.position)), ch});
        }
      }
      std::stable_sort(keyed.begin(), keyed.end());
      // Room: what a prefetch may take once it arrives (absorb uses the
      // frame that just ended as the protected one).
      uint64_t room = cpu.available(frame_first_epoch);
      for (const auto& [dist, ch] : keyed) {
        if (wanted.size() >= kMaxPrefetch) break;
        const uint64_t b = chunk_bytes(m.chunks[ch]);
        if (b > room) break;
        room -= b;
        wanted.push_back(ch);
        streamer.request(ch, ChunkPriority::Prefetch, dist);
      }
    }
    fs->prefetch_cancelled += uint32_t(streamer.cancel_prefetch_except(wanted));
    fs->prefetch_requests = uint32_t(wanted.size());
  }

  // Drops every resident chunk (CPU cache and GPU set; deformables stay) and
  // every queued request; waits for the decodes in flight and discards them.
  void evict_all() {
    streamer.retain_only({}, /*include_prefetch=*/true);
    while (streamer.pending() > 0) streamer.wait_for_completed(50.0);
    streamer.take_completed();
    cpu_cache.clear();
    gpu_meshes.clear();
    cpu = LruBudget(cpu.budget());
    gpu = LruBudget(gpu.budget());
    std::fill(prev_visible.begin(), prev_visible.end(), 0);
    camera_history.clear();
    truth.reset();
  }

  // ---------------------------------------------------------------- [SECTION] groundtruth
  // Embree over the true triangles in the current pose. Built once (every
  // chunk, decoded where the CPU cache lacks it) as a dynamic two-level scene
  // (ssdf::GroundTruthScene dynamic = true): dynamic objects' chunks and the
  // deformables are added refittable with their object-space positions kept.
  // When the pose changes, only the meshes of objects whose transform changed
  // and the deformables whose time changed are updated (same topology:
  // Embree refits their BVHs, RTC_BUILD_QUALITY_REFIT; a static object moved
  // by an override has its chunks re-decoded and only its BVH rebuilt) and
  // the scene re-committed (top level) — no full rebuild.
  void ensure_truth() {
    if (truth && truth_key == state.pose_key()) return;
    const Manifest& m = package.manifest();
    auto t0 = Clock::now();
    double decode_ms = 0.0;
    auto chunk_mesh = [&](uint32_t c) -> ChunkMesh {
      if (auto it = cpu_cache.find(c); it != cpu_cache.end()) return it->second;
      auto td = Clock::now();
      ChunkMesh mesh = package.load_chunk(c);
      decode_ms += ms_since(td);
      return mesh;
    };
    auto& defs = state.deformables();
    if (truth) {
      // Deformables first: they compare against the transform the truth
      // holds, which the object loop below moves on.
      for (size_t i = 0; i < defs.size(); ++i) {
        const glm::mat4& x = state.transform(defs[i].object_id);
        if (truth_deformable_time[i] == defs[i].evaluated_time && x == truth_transforms[defs[i].object_id - 1]) continue;
        truth->update_mesh(truth_deformable_handle[i], defs[i].positions, x);
        truth_deformable_time[i] = defs[i].evaluated_time;
      }
      for (const ObjectInfo& o : m.objects) {
        const glm::mat4& x = state.transform(o.id);
        if (x == truth_transforms[o.id - 1]) continue;
        for (TruthMesh& tm : truth_meshes[o.id - 1]) {
          if (tm.positions.empty()) {
            ChunkMesh mesh = chunk_mesh(tm.chunk);
            truth->update_mesh(tm.handle, mesh.positions, x);
          } else {
            truth->update_mesh(tm.handle, tm.positions, x);
          }
        }
        truth_transforms[o.id - 1] = x;
      }
      truth->commit();
      truth_key = state.pose_key();
      truth_refit_ms = ms_since(t0);
      fs->truth_refit_ms = truth_refit_ms;
      fs->truth_decode_ms = decode_ms;
      return;
    }
    auto scene = std::make_unique<ssdf::GroundTruthScene>(0, /*dynamic=*/true);
    truth_meshes.assign(m.objects.size(), {});
    truth_transforms.assign(m.objects.size(), glm::mat4(1.0f));
    for (const ObjectInfo& o : m.objects) truth_transforms[o.id - 1] = state.transform(o.id);
    for (const ChunkInfo& c : m.chunks) {
      if (state.chunk_is_deformable(c.index)) continue;
      const ObjectInfo* o = m.find_object(c.object_id);
      const bool refittable = (o && (o->kind != ObjectKind::Static || !o->motion.empty())) || state.moved(c.object_id);
      ChunkMesh mesh = chunk_mesh(c.index);
      TruthMesh tm;
      tm.chunk = c.index;
      tm.handle = scene->add_mesh(c.object_id, mesh.positions, mesh.indices, state.transform(c.object_id), refittable);
      if (tm.handle == ssdf::GroundTruthScene::kNoMesh) continue;
      if (refittable) tm.positions = std::move(mesh.positions);
      truth_meshes[c.object_id - 1].push_back(std::move(tm));
    }
    truth_deformable_handle.clear();
    truth_deformable_time.clear();
    for (const SceneState::Deformable& d : defs) {
      truth_deformable_handle.push_back(
          scene->add_mesh(d.object_id, d.positions, d.model->indices(), state.transform(d.object_id), true));
      truth_deformable_time.push_back(d.evaluated_time);
    }
    scene->commit();
    truth = std::move(scene);
    truth_key = state.pose_key();
    truth_build_ms = ms_since(t0);
    truth_decode_ms = decode_ms;
    fs->truth_build_ms = truth_build_ms;
    fs->truth_decode_ms = decode_ms;
  }
};

SceneRenderer::SceneRenderer(const Package& package, const ssdf::GlContext& context,
                             const std::function<void(uint32_t, uint32_t)>& progress)
    : SceneRenderer(package, context, SceneRendererOptions{}, progress) {}

SceneRenderer::SceneRenderer(const Package& package, const ssdf::GlContext& context, SceneRendererOptions options,
                             const std::function<void(uint32_t, uint32_t)>& progress)
    : impl_(std::make_unique<Impl>(package, context, std::move(options))) {
  Impl& s = *impl_;
  s.progress = progress;
  s.triangle_subpixel = ssdf::triangle_subpixel_supported(context);
  s.state.update(0.0, {});
  for (const SceneState::Deformable& d : s.state.deformables()) {
    s.deformable_meshes.emplace_back(d.positions, d.model->indices());
    s.deformable_uploaded_time.push_back(d.evaluated_time);
    s.deformable_gpu_bytes += s.deformable_meshes.back().gpu_bytes();
  }
  if (s.deformable_gpu_bytes > s.options.gpu_budget_bytes)
    throw std::invalid_argument("GPU budget of " + std::to_string(s.options.gpu_budget_bytes) +
                                " bytes is smaller than the deformable meshes (" +
                                std::to_string(s.deformable_gpu_bytes) + " bytes)");
  s.gpu = LruBudget(s.options.gpu_budget_bytes - s.deformable_gpu_bytes);
  s.ensure_gl();
}

SceneRenderer::~SceneRenderer() = default;

const SceneRendererOptions& SceneRenderer::options() const { return impl_->options; }

std::vector<ssdf::PointQueryResult> SceneRenderer::point_query(std::span<const glm::vec3> points, float max_distance,
                                                               uint32_t exclude_object,
                                                               std::span<const uint32_t> environment, double time,
                                                               const std::map<uint32_t, glm::mat4>& object_transforms) {
  Impl& s = *impl_;
  if (!std::isfinite(time)) throw std::invalid_argument("time must be a finite number of seconds");
  FrameStats scratch;  // pose() and ensure_truth() report into a frame's stats
  s.fs = &scratch;
  RenderRequest req;
  req.time = time;
  req.object_transforms = object_transforms;
  try {
    s.pose(req);
    s.ensure_truth();
  } catch (...) {
    s.fs = nullptr;
    throw;
  }
  s.fs = nullptr;
  return s.truth->query_points(points, max_distance, exclude_object, environment);
}

void SceneRenderer::evict_all() { impl_->evict_all(); }

RenderResult SceneRenderer::render(const RenderRequest& req) {
  using nlohmann::json;
  Impl& s = *impl_;
  if (req.frames < 1) throw std::invalid_argument("frames must be at least 1");
  if (!(req.params.radius_m > 0.0f) || !std::isfinite(req.params.radius_m))
    throw std::invalid_argument("radius must be a positive number of metres");
  if (!std::isfinite(req.time)) throw std::invalid_argument("time must be a finite number of seconds");
  if (!(req.deadline_ms >= 0.0)) throw std::invalid_argument("deadline must be >= 0 ms");
  auto t_total = Clock::now();
  const ssdf::ViewParams view = ssdf::make_view(req.camera, req.guard_px);
  const Manifest& m = s.package.manifest();

  RenderResult r;
  r.width = req.camera.width;
  r.height = req.camera.height;
  FrameStats& fs = r.vgr;
  s.fs = &fs;
  fs.chunks_total = uint32_t(m.chunks.size());
  fs.triangles_total = m.triangles;
  fs.cpu_budget_bytes = s.cpu.budget();
  fs.gpu_budget_bytes = s.options.gpu_budget_bytes;
  fs.cpu_peak_bytes = s.cpu.used();
  fs.gpu_peak_bytes = s.gpu.used() + s.deformable_gpu_bytes;
  const uint64_t decoded_before = s.decoded_triangles;
  s.pose(req);

  json frames = json::array();
  json abuffer_json = nullptr;
  double capture_ms = 0.0, kernel_ms = 0.0, read_ms = 0.0, per_pass_ms = 0.0, visible_ms = 0.0, build_ms = 0.0,
         plan_ms = 0.0;
  uint64_t accumulated = 0;
  bool exact_capture = true;
  json subpixel_json = nullptr;  // the sub-pixel refinement's stats (last frame)
  if (req.groundtruth) {
    // [SECTION] groundtruth: Embree over every chunk in the current pose.
    s.ensure_truth();
    auto tk = Clock::now();
    ssdf::GroundTruthImage g = s.truth->render(view, req.params);
    kernel_ms = ms_since(tk);
    build_ms = s.truth_build_ms;
    r.distance = std::move(g.distance);
    r.nearest_id = std::move(g.nearest_id);
    r.visible_id = std::move(g.visible_id);
    frames.push_back({{"frame", 0}, {"ms", kernel_ms}});
    accumulated = 1;
    fs.triangles_drawn = s.truth->triangle_count();
  } else {
    s.ensure_gl();
    const ssdf::ABufferMode mode = req.abuffer.value_or(ssdf::preferred_abuffer_mode(s.context));
    // Triangle references when the refinement measures to the true
    // triangles (ssdf/kernels.hpp KernelParams::subpixel_source): asked for,
    // or Auto on a driver that can run it; only exact-image and grid refine.
    using Source = ssdf::KernelParams::SubpixelSource;
    const bool refining = req.params.subpixel && (req.params.kernel == ssdf::KernelType::ExactImage ||
                                                  req.params.kernel == ssdf::KernelType::Grid);
    const bool refs = refining && (req.params.subpixel_source == Source::Triangles ||
                                   (req.params.subpixel_source == Source::Auto && s.triangle_subpixel));
    if (!s.abuffer || s.abuffer_mode != mode || s.abuffer_triangle_refs != refs) {
      ssdf::ABufferOptions opt;
      opt.mode = mode;
      opt.triangle_refs = refs;
      s.abuffer = std::make_unique<ssdf::ABuffer>(s.context, opt);
      s.abuffer_mode = mode;
      s.abuffer_triangle_refs = refs;
    }
    auto t_plan = Clock::now();
    s.vis->reset_counters();
    std::vector<uint32_t> units = s.plan_frame(req, view);
    fs.queries = s.vis->queries_issued();
    const std::vector<ssdf::DrawItem> draws = s.draw_list(std::move(units));
    plan_ms = ms_since(t_plan);

    auto t_capture = Clock::now();
    const ssdf::FragmentBuffer& fragments = s.abuffer->capture(view, draws);
    capture_ms = ms_since(t_capture);
    const ssdf::ABufferStats& ab = s.abuffer->stats();
    per_pass_ms = ab.ms_per_pass;
    visible_ms = ab.visible_ms;
    exact_capture = ab.dropped_fragments == 0 && ab.overflow_pixels == 0 && ab.misrouted_pixels == 0;
    abuffer_json = {{"mode", ssdf::to_string(ab.mode)},
                    {"passes", ab.passes},
                    {"samples_per_pass", ab.samples_per_pass},
                    {"fragments", ab.fragments},
                    {"max_depth_complexity", ab.max_depth_complexity},
                    {"dropped_fragments", ab.dropped_fragments},
                    {"overflow_pixels", ab.overflow_pixels},
                    {"stencil_exact", ab.stencil_exact},
                    {"misrouted_pixels", ab.misrouted_pixels},
                    {"triangle_refs", ab.triangle_refs},
                    {"triangles", ab.triangles},
                    {"triangle_table_bytes", ab.triangle_table_bytes},
                    {"triangle_ref_bytes", ab.triangle_ref_bytes},
                    {"ref_bytes_per_fragment", ab.ref_bytes_per_fragment},
                    {"node_bytes", ab.node_bytes},
                    {"triangle_table_ms", ab.triangle_table_ms}};

    auto t_kernel = Clock::now();
    for (int f = 0; f < req.frames; ++f) {
      ssdf::KernelParams p = req.params;
      p.frame = req.params.frame + uint32_t(f);
      auto tf = Clock::now();
      s.kernels->run(fragments, view, p, /*refine=*/f > 0);
      frames.push_back({{"frame", f}, {"ms", ms_since(tf)}, {"kernel_ms", s.kernels->stats().ms}});
    }
    kernel_ms = ms_since(t_kernel);
    build_ms = s.kernels->stats().build_ms;
    accumulated = s.kernels->stats().accumulated_samples;
    {
      const ssdf::KernelStats& ks = s.kernels->stats();
      subpixel_json = {{"enabled", ks.subpixel},
                       {"ms", ks.subpixel_ms},
                       {"examined_pixels", ks.subpixel_examined},
                       {"refined_pixels", ks.subpixel_refined},
                       {"over_budget_pixels", ks.subpixel_over_budget},
                       {"triangles", ks.subpixel_triangles},
                       {"triangle_tests", ks.subpixel_triangle_tests}};
    }

    auto t_read = Clock::now();
    r.distance = s.kernels->read_distance();
    r.nearest_id = s.kernels->read_nearest_id();
    r.visible_id = ssdf::read_visible_ids(fragments, r.width, r.height, req.guard_px);
    read_ms = ms_since(t_read);
    s.prefetch(req);
  }
  fs.cpu_resident_bytes = s.cpu.used();
  fs.gpu_resident_bytes = s.gpu.used() + s.deformable_gpu_bytes;
  s.note_peaks();
  fs.pending_requests = s.streamer.pending();
  const uint64_t decoded = s.decoded_triangles - decoded_before;
  fs.decode_mtris_per_s = fs.decode_ms > 0.0 ? double(decoded) / (fs.decode_ms * 1e3) : 0.0;
  const uint32_t firsts = fs.gpu_hits + fs.cpu_hits + fs.misses;
  fs.cache_hit_rate = firsts ? double(fs.gpu_hits + fs.cpu_hits) / firsts : 1.0;
  r.complete = fs.complete;
  s.fs = nullptr;

  ssdf::flip_rows(r.distance, r.width, r.height);
  ssdf::flip_rows(r.nearest_id, r.width, r.height);
  ssdf::flip_rows(r.visible_id, r.width, r.height);
  // One colour map for every kernel and the truth (GPU twin in
  // kernel_colormap.comp), plus the legend strip.
  r.color = ssdf::add_legend(ssdf::colorize(r.distance, req.params.radius_m, req.params.threshold_m), r.width,
                             r.height, req.params.radius_m, req.params.threshold_m, r.color_height);

  // [SECTION] stats — summary over the image (docs/architecture.md §9 stats.json).
  float min_d = std::numeric_limits<float>::infinity();
  int min_x = -1, min_y = -1;
  uint64_t surface = 0, clear = 0, under = 0;
  const float threshold = req.params.threshold_m;
  for (int y = 0; y < r.height; ++y)
    for (int x = 0; x < r.width; ++x) {
      float d = r.distance[size_t(y) * r.width + x];
      if (std::isnan(d)) continue;
      ++surface;
      if (std::isinf(d)) {
        ++clear;
        continue;
      }
      if (threshold > 0.0f && d < threshold) ++under;
      if (d < min_d) {
        min_d = d;
        min_x = x;
        min_y = y;
      }
    }
  json min_json = nullptr;
  if (min_x >= 0) {
    // The pair is (visible object A(x), nearest other object n(x)).
    const uint32_t visible = r.visible_id[size_t(min_y) * r.width + min_x];
    const uint32_t other = r.nearest_id[size_t(min_y) * r.width + min_x];
    auto name = [&](uint32_t id) -> std::string {
      const ObjectInfo* o = s.package.manifest().find_object(id);
      return o ? o->name : std::string();
    };
    min_json = {{"m", min_d}, {"pixel", {min_x, min_y}}, {"objects", {visible, other}},
                {"object_names", {name(visible), name(other)}}};
  }

  json vgr_json = {
      {"culling", req.culling},
      {"relevance_test", fs.relevance_test},
      {"progressive", req.progressive},
      {"deadline_ms", req.deadline_ms},
      {"time", req.time},
      {"complete", fs.complete},
      {"missing_relevant", fs.missing_relevant},
      {"budget_exceeded", fs.budget_exceeded},
      {"deadline_hit", fs.deadline_hit},
      {"chunks", {{"total", fs.chunks_total},
                  {"in_frustum", fs.chunks_in_frustum},
                  {"visible", fs.chunks_visible},
                  {"relevant", fs.chunks_relevant},
                  {"drawn", fs.chunks_drawn},
                  {"deformables_drawn", fs.deformables_drawn}}},
      {"triangles", {{"total", fs.triangles_total}, {"drawn", fs.triangles_drawn}}},
      {"resident_bytes", {{"cpu", fs.cpu_resident_bytes},
                          {"gpu", fs.gpu_resident_bytes},
                          {"cpu_peak", fs.cpu_peak_bytes},
                          {"gpu_peak", fs.gpu_peak_bytes},
                          {"cpu_budget", fs.cpu_budget_bytes},
                          {"gpu_budget", fs.gpu_budget_bytes}}},
      {"pending_requests", fs.pending_requests},
      {"cancelled_requests", fs.cancelled_requests},
      {"prefetch_requests", fs.prefetch_requests},
      {"prefetch", {{"requests", fs.prefetch_requests},
                    {"cancelled", fs.prefetch_cancelled},
                    {"arrived", fs.prefetch_arrived},
                    {"dropped", fs.prefetch_dropped}}},
      {"cold_rounds", fs.cold_rounds},
      {"decode", {{"chunks", fs.chunks_decoded},
                  {"worker_ms", fs.decode_ms},
                  {"mtris_per_s", fs.decode_mtris_per_s}}},
      {"cache", {{"gpu_hits", fs.gpu_hits},
                 {"cpu_hits", fs.cpu_hits},
                 {"misses", fs.misses},
                 {"hit_rate", fs.cache_hit_rate}}},
      {"iterations", fs.iterations},
      {"queries", fs.queries},
      {"objects_moved", fs.objects_moved},
      {"timings_ms", {{"plan", plan_ms},
                      {"visibility", fs.visibility_ms},
                      {"relevance", fs.relevance_ms},
                      {"wait", fs.wait_ms},
                      {"upload", fs.upload_ms},
                      {"dynamics", fs.dynamics_ms},
                      {"truth_build", fs.truth_build_ms},
                      {"truth_refit", fs.truth_refit_ms}}},
  };
  if (req.groundtruth)
    vgr_json["groundtruth"] = {{"build_ms", s.truth_build_ms}, {"decode_ms", s.truth_decode_ms},
                               {"rebuilt", fs.truth_build_ms > 0.0}, {"refit_ms", fs.truth_refit_ms},
                               {"refitted", fs.truth_refit_ms > 0.0}};

  json stats = {
      {"renderer", s.context.renderer()},
      {"platform", s.context.platform()},
      {"scene", {{"dir", s.package.dir().string()}, {"objects", m.objects.size()}, {"chunks", m.chunks.size()},
                 {"triangles", m.triangles}}},
      {"camera", json::parse(ssdf::camera_to_json(req.camera))},
      {"kernel", req.groundtruth ? std::string("groundtruth") : std::string(ssdf::to_string(req.params.kernel))},
      {"groundtruth_of", req.groundtruth ? json(ssdf::to_string(req.params.kernel)) : json(nullptr)},
      {"samples", req.params.samples},
      {"radius_m", req.params.radius_m},
      {"frames", req.frames},
      {"guard_px", req.guard_px},
      {"abuffer", abuffer_json},
      // load_and_upload: this frame's streaming (waiting for decodes + uploads).
      {"timings_ms", {{"load_and_upload", fs.wait_ms + fs.upload_ms},
                      {"plan", plan_ms},
                      {"visible", visible_ms},
                      {"abuffer", capture_ms},
                      {"abuffer_per_pass", per_pass_ms},
                      {"kernel", kernel_ms},
                      {"build", build_ms},
                      {"readback", read_ms},
                      {"total", ms_since(t_total)}}},
      {"per_frame", frames},
      {"accumulated_samples", accumulated},
      // exact-image / grid sub-pixel refinement (ssdf/kernels.hpp): its
      // time is inside timings_ms.kernel.
      {"subpixel", subpixel_json},
      // complete: every relevant chunk was drawn (never a silently
      // incomplete image); exact_capture: the A-buffer dropped or mis-routed
      // no fragment.
      {"complete", fs.complete},
      {"missing_relevant_chunks", fs.missing_relevant},
      {"exact_capture", exact_capture},
      {"triangles_drawn", fs.triangles_drawn},
      {"gpu_bytes", fs.gpu_resident_bytes},
      {"vgr", vgr_json},
      {"min_distance", min_json},
      {"threshold_m", threshold},
      {"pixels_under_threshold", under},
      {"pixels_with_surface", surface},
      {"pixels_clear", clear},
  };
  r.stats_json = stats.dump(2);
  return r;
}

}  // namespace vgr
