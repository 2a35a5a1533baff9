// The visibility-guided renderer (docs/architecture.md §5); see scene_renderer.hpp.
// This file wires the jobs together; each lives behind an internal header:
//   render_units.hpp     chunks and deformable objects behind one index
//   gpu_residency.cpp    CPU cache + GPU set under byte budgets (LruBudget)
//   frame_planner.cpp    cull -> visibility -> relevance -> stream, iterated
//                        (and why the relevant set is conservative)
//   prefetch.cpp         requests along the camera motion after a frame
//   ray_scene.cpp        per-unit Embree BVHs: the ray capture, point queries,
//                        the ground truth (ray_truth.cpp), out of core
//   render_stats_json.cpp stats.json
#include <vgr/scene_renderer.hpp>

#include "frame_planner.hpp"
#include "gl/visibility_pass.hpp"
#include "gpu_residency.hpp"
#include "point_queries.hpp"
#include "prefetch.hpp"
#include "ray_capture.hpp"
#include "ray_scene.hpp"
#include "ray_truth.hpp"
#include "ray_visibility.hpp"
#include "render_stats_json.hpp"
#include "render_units.hpp"
#include "stopwatch.hpp"

#include <vgr/scene_state.hpp>

#include <ssdf/colormap.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/row_order.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <cmath>
#include <thread>

namespace vgr {

namespace {

// docs/architecture.md §10, from the evaluation (docs/eval/README.md "The
// bound"): exact-image and grid are never below the truth and at most
// 2 fp(z_q) above it, fp(z) = 2 z tan(fov/2) / H the pixel footprint at the
// nearest point's view depth z_q <= z(x) + d(x). The groundtruth kernel is
// exact; the other kernels' results carry no such bound.
void set_error_bound(const RenderRequest& req, const ssdf::ViewParams& view, RenderResult& r) {
  const size_t n = r.distance.size();
  r.error_bound.assign(n, std::numeric_limits<float>::quiet_NaN());
  r.error_bound_m = -1.0f;
  const ssdf::KernelType k = req.params.kernel;
  const bool bounded = req.groundtruth || k == ssdf::KernelType::ExactImage || k == ssdf::KernelType::Grid;
  if (!bounded || r.depth.size() != n) return;
  float worst = 0.0f;
  const float fp_per_metre = 2.0f * view.tan_half_fov_y / float(view.height);
  for (size_t i = 0; i < n; ++i) {
    const float d = r.distance[i];
    if (!std::isfinite(d)) continue;
    const float b = req.groundtruth ? 0.0f : 2.0f * fp_per_metre * (r.depth[i] + d);
    r.error_bound[i] = b;
    worst = std::max(worst, b);
  }
  r.error_bound_m = worst;
}

}  // namespace

const char* to_string(CaptureBackend backend) {
  switch (backend) {
    case CaptureBackend::Raster: return "raster";
    case CaptureBackend::Rays: return "rays";
    case CaptureBackend::Auto: return "auto";
  }
  return "?";
}

CaptureBackend capture_backend_from_string(const std::string& name) {
  if (name == "raster") return CaptureBackend::Raster;
  if (name == "rays") return CaptureBackend::Rays;
  if (name == "auto") return CaptureBackend::Auto;
  throw std::invalid_argument("unknown capture backend '" + name + "' (raster, rays or auto)");
}

struct SceneRenderer::Impl {
  const Package& package;
  const ssdf::GlContext& context;
  SceneRendererOptions options;
  SceneState state;
  ChunkStreamer streamer;
  RenderUnits units;
  GpuResidency residency;
  FramePlanner planner;
  CameraMotion camera_motion;  // the last frames' cameras (prefetch)

  std::unique_ptr<glseam::VisibilityPass> vis;
  std::unique_ptr<ssdf::ABuffer> abuffer;
  ssdf::ABufferMode abuffer_mode{};
  bool abuffer_triangle_refs = false;  // captured with ABufferOptions::triangle_refs
  bool triangle_subpixel = false;      // ssdf::triangle_subpixel_supported(context), at construction
  std::unique_ptr<ssdf::DistanceKernels> kernels;
  // The ray-cast capture (ray_scene.hpp, ray_capture.hpp): made on first use.
  std::unique_ptr<RayScene> rays;
  std::unique_ptr<RayVisibilityPass> ray_vis;
  // What the visibility pass's BVH builds cost in this frame (added to the
  // capture's report).
  CaptureReport ray_vis_report;
  RaySceneStats ray_vis_stats;
  std::optional<ssdf::FragmentBuffer> ray_fragments;
  // The last capture (the A-buffer's or ray_fragments) and what it was made
  // of (capture_key), reused while nothing it reads changed.
  const ssdf::FragmentBuffer* last_capture = nullptr;
  std::vector<double> last_capture_key;
  CaptureReport last_capture_report;
  bool last_capture_exact = true;
  std::optional<CaptureBackend> auto_choice;  // CaptureBackend::Auto's measured pick
  double auto_raster_ms = -1.0, auto_rays_ms = -1.0;

  Impl(const Package& p, const ssdf::GlContext& c, SceneRendererOptions o,
       const std::function<void(uint32_t, uint32_t)>& progress)
      : package(p),
        context(c),
        options(std::move(o)),
        state(p),
        streamer(p, options.decode_workers ? options.decode_workers : std::max(1u, std::thread::hardware_concurrency()),
                 options.loader),
        units{p, state},
        residency(options.cache_budget_bytes, units.chunk_count(), progress),
        planner(units, residency, streamer) {}

  void ensure_gl() {
    if (!vis) vis = std::make_unique<glseam::VisibilityPass>();
    if (!kernels) kernels = std::make_unique<ssdf::DistanceKernels>(context);
  }

  void pose(const RenderRequest& req, FrameStats& fs) {
    auto t0 = Clock::now();
    state.update(req.time, req.object_transforms);
    residency.update_deformables(state);
    fs.dynamics_ms = ms_since(t0);
    fs.objects_moved = state.objects_moved();
  }

  // The A-buffer's draws in draw_order (deterministic: the stencil mode
  // replays it pass after pass), counted into fs.
  std::vector<ssdf::DrawItem> draw_list(std::vector<uint32_t> selected, FrameStats& fs,
                                        std::vector<uint32_t>& drawn_units) {
    std::vector<ssdf::DrawItem> out;
    drawn_units.clear();
    for (uint32_t u : draw_order(units, std::move(selected)))
      if (const ssdf::GpuMesh* mesh = residency.unit_mesh(u)) {
        drawn_units.push_back(u);
        out.push_back({mesh, units.object(u), state.transform(units.object(u))});
        if (units.is_chunk(u))
          ++fs.chunks_drawn;
        else
          ++fs.deformables_drawn;
        fs.triangles_drawn += mesh->triangle_count();
      }
    return out;
  }

  // The frame planner's relevant units (frame_planner.hpp) with the GL
  // visibility pass or the rays' (ray_visibility.hpp), as draws in
  // draw_order; drawn_units lists their units.
  std::vector<ssdf::DrawItem> plan(const RenderRequest& req, const ssdf::ViewParams& view, bool with_rays,
                                   FrameStats& fs, std::vector<uint32_t>& drawn_units) {
    if (with_rays) {
      ray_scene().begin_frame();
      ray_vis_report = {};
      ray_vis_stats = {};
    }
    VisibilityBackend& backend = with_rays ? ray_visibility() : static_cast<VisibilityBackend&>(*vis);
    backend.reset_counters();
    std::vector<uint32_t> selected = planner.plan(req, view, backend, fs);
    fs.queries = backend.queries_issued();
    return draw_list(std::move(selected), fs, drawn_units);
  }

  // Makes every listed unit's BVH present in the ray scene (after its
  // begin_frame) and marks it used: chunks from the CPU cache, else decoded
  // now (in parallel: Package::load_chunk is thread-safe); deformables at
  // their evaluated time (refitted when it changed).
  void ensure_bvhs(const std::vector<uint32_t>& wanted, RaySceneStats& rs, CaptureReport& report) {
    RayScene& scene = ray_scene();
    // Mark what is there as used first: building the rest must not evict it.
    for (uint32_t u : wanted) scene.use(u);
    std::vector<uint32_t> to_decode;
    for (uint32_t u : wanted)
      if (units.is_chunk(u) && !scene.has(u, 0.0) && !residency.cached(u)) to_decode.push_back(u);
    auto t_decode = Clock::now();
    std::vector<ChunkMesh> loaded(to_decode.size());  // alive until the build
    tbb::parallel_for(size_t(0), to_decode.size(), [&](size_t i) { loaded[i] = package.load_chunk(to_decode[i]); });
    report.chunks_decoded += uint32_t(to_decode.size());
    report.decode_ms += ms_since(t_decode);
    std::vector<UnitGeometry> missing;
    size_t next_loaded = 0;
    for (uint32_t u : wanted) {
      if (units.is_chunk(u)) {
        if (scene.has(u, 0.0)) continue;
        const ChunkMesh* mesh = residency.cached(u);
        if (!mesh) mesh = &loaded[next_loaded++];
        missing.push_back({u, mesh->positions, mesh->indices, 0.0, false});
      } else {
        const SceneState::Deformable& d = units.deformable(u);
        if (scene.has(u, d.evaluated_time)) continue;
        missing.push_back({u, d.positions, d.model->indices(), d.evaluated_time, true});
      }
    }
    scene.build(missing, rs);
    for (uint32_t u : wanted) scene.use(u);
  }

  RayScene& ray_scene() {
    if (!rays) rays = std::make_unique<RayScene>(options.ray_bvh_budget_bytes);
    return *rays;
  }

  // The planner's visibility pass for the ray capture (ray_visibility.hpp).
  RayVisibilityPass& ray_visibility() {
    if (!ray_vis)
      ray_vis = std::make_unique<RayVisibilityPass>(ray_scene(), [this](const std::vector<uint32_t>& wanted) {
        ensure_bvhs(wanted, ray_vis_stats, ray_vis_report);
      });
    return *ray_vis;
  }

  // The frame's two-level ray scene over the drawn units (the raster
  // capture's set, in its order): their BVHs, one instance each.
  RTCScene frame_top_level(const std::vector<uint32_t>& drawn, RaySceneStats& rs, CaptureReport& report) {
    ensure_bvhs(drawn, rs, report);
    std::vector<RayInstance> instances;
    instances.reserve(drawn.size());
    for (uint32_t u : drawn) {
      RayInstance inst;
      inst.unit = u;
      inst.object_id = units.object(u);
      inst.model = state.transform(inst.object_id);
      inst.bvh = rays->use(u);
      if (inst.bvh && inst.bvh->triangle_count > 0) instances.push_back(inst);
    }
    return rays->top_level(std::move(instances), rs);
  }

  // The ray-cast capture of the drawn units: rays through every buffer
  // pixel over frame_top_level, uploaded in the fragment buffer layout.
  const ssdf::FragmentBuffer& capture_rays(const ssdf::ViewParams& view, const std::vector<uint32_t>& drawn,
                                           bool refs, CaptureReport& report) {
    RaySceneStats rs;
    RTCScene top = frame_top_level(drawn, rs, report);
    RayCaptureStats cs;
    ssdf::FragmentBufferData data = ray_capture(top, rays->instances(), view, refs, cs);
    auto t_upload = Clock::now();
    ray_fragments = ssdf::upload_fragment_buffer(data, context.limits().max_ssbo_block_bytes);
    report.upload_ms = ms_since(t_upload);
    rays->fill_stats(rs);
    report.rays = true;
    report.rays_traced = cs.rays;
    report.fragments = cs.fragments;
    report.duplicate_hits = cs.duplicate_hits;
    report.triangles = cs.triangles;
    report.instances = uint32_t(rays->instances().size());
    report.bvhs_built = rs.bvhs_built;
    report.bvhs_refitted = rs.bvhs_refitted;
    report.triangles_built = rs.triangles_built;
    report.cached_units = rs.cached_units;
    report.cache_bytes = rs.cache_bytes;
    report.cache_budget_bytes = rs.cache_budget_bytes;
    report.embree_bytes = rs.embree_bytes;
    report.bvh_build_ms = rs.build_ms;
    report.top_level_ms = rs.top_level_ms;
    report.trace_ms = cs.trace_ms;
    report.assemble_ms = cs.assemble_ms;
    return *ray_fragments;
  }

  // Everything a capture reads: the backend, the A-buffer mode and its
  // triangle table, the camera and buffer, and each drawn unit with its
  // object's transform and (deformables) evaluated time.
  std::vector<double> capture_key(bool rays, ssdf::ABufferMode mode, bool refs, const ssdf::ViewParams& view,
                                  const std::vector<uint32_t>& drawn) const {
    std::vector<double> key = {rays ? 1.0 : 0.0, double(int(mode)), refs ? 1.0 : 0.0, double(view.buffer_width()),
                               double(view.buffer_height()), double(view.guard_px), double(view.near),
                               double(view.far)};
    for (const glm::mat4* m : {&view.view, &view.projection})
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) key.push_back((*m)[c][r]);
    key.reserve(key.size() + drawn.size() * 18);
    for (uint32_t u : drawn) {
      key.push_back(double(u));
      key.push_back(units.is_chunk(u) ? 0.0 : units.deformable(u).evaluated_time);
      const glm::mat4& x = state.transform(units.object(u));
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) key.push_back(x[c][r]);
    }
    return key;
  }
  void forget_capture() {
    last_capture = nullptr;
    last_capture_key.clear();
  }

  // prefetch.hpp, after a frame.
  void prefetch(const RenderRequest& req, FrameStats& fs) {
    camera_motion.observe(req.camera);
    std::vector<uint32_t> wanted;
    if (options.prefetch && req.culling && camera_motion.moving()) {
      std::vector<ssdf::Camera> predicted;
      for (int ahead = 1; ahead <= 2; ++ahead)
        if (std::optional<ssdf::Camera> next = camera_motion.predict(ahead)) predicted.push_back(*next);
      // Room: what a prefetch may take once it arrives (absorb uses the
      // frame that just ended as the protected one).
      const std::vector<PrefetchChoice> chosen = plan_prefetch(
          package.manifest(), state, predicted, req.guard_px, req.params.radius_m,
          [&](uint32_t c) { return residency.on_gpu(c) || residency.in_cpu_cache(c); },
          residency.cpu().available(planner.frame_first_epoch()));
      for (const PrefetchChoice& p : chosen) {
        wanted.push_back(p.chunk);
        streamer.request(p.chunk, ChunkPriority::Prefetch, p.distance);
      }
    }
    fs.prefetch_cancelled += uint32_t(streamer.cancel_prefetch_except(wanted));
    fs.prefetch_requests = uint32_t(wanted.size());
  }

  // Drops every resident chunk (CPU cache and GPU set; deformables stay) and
  // every queued request; waits for the decodes in flight and discards them.
  void evict_all() {
    streamer.retain_only({}, /*include_prefetch=*/true);
    while (streamer.pending() > 0) streamer.wait_for_completed(50.0);
    streamer.take_completed();
    residency.clear_chunks();
    planner.forget_visible();
    camera_motion.clear();
    if (rays) rays->clear();
    ray_fragments.reset();
    forget_capture();
  }
};

SceneRenderer::SceneRenderer(const Package& package, const ssdf::GlContext& context,
                             const std::function<void(uint32_t, uint32_t)>& progress)
    : SceneRenderer(package, context, SceneRendererOptions{}, progress) {}

SceneRenderer::SceneRenderer(const Package& package, const ssdf::GlContext& context, SceneRendererOptions options,
                             const std::function<void(uint32_t, uint32_t)>& progress)
    : impl_(std::make_unique<Impl>(package, context, std::move(options), progress)) {
  Impl& s = *impl_;
  s.triangle_subpixel = ssdf::triangle_subpixel_supported(context);
  s.state.update(0.0, {});
  s.residency.init_deformables(s.state, s.options.gpu_budget_bytes);
  s.ensure_gl();
}

SceneRenderer::~SceneRenderer() = default;

const SceneRendererOptions& SceneRenderer::options() const { return impl_->options; }

SceneRenderer::ResidentBytes SceneRenderer::resident_bytes() const {
  const Impl& s = *impl_;
  ResidentBytes r;
  r.gpu = s.residency.gpu().used() + s.residency.deformable_gpu_bytes();
  r.chunk_cache = s.residency.cpu().used();
  if (s.rays) {
    RaySceneStats rs;
    s.rays->fill_stats(rs);
    r.ray_bvh = rs.cache_bytes;
  }
  return r;
}

std::vector<ssdf::PointQueryResult> SceneRenderer::point_query(std::span<const glm::vec3> points, float max_distance,
                                                               uint32_t exclude_object,
                                                               std::span<const uint32_t> environment, double time,
                                                               const std::map<uint32_t, glm::mat4>& object_transforms) {
  Impl& s = *impl_;
  if (!std::isfinite(time)) throw std::invalid_argument("time must be a finite number of seconds");
  FrameStats scratch;  // pose() and the truth report into a frame's stats
  RenderRequest req;
  req.time = time;
  req.object_transforms = object_transforms;
  s.pose(req, scratch);
  // Out of core (point_queries.hpp): only the units a point can reach get a
  // BVH, under the ray scene's budget, shared with the ray-cast capture.
  RayScene& scene = s.ray_scene();
  RaySceneStats rs;
  CaptureReport report;
  PointQueryStats ps;
  const std::span<const uint32_t> exclude =
      exclude_object ? std::span<const uint32_t>(&exclude_object, 1) : std::span<const uint32_t>();
  return query_points_out_of_core(
      scene, s.units, points, max_distance, exclude, environment,
      [&](const std::vector<uint32_t>& wanted) { s.ensure_bvhs(wanted, rs, report); }, ps);
}

void SceneRenderer::evict_all() { impl_->evict_all(); }

RenderResult SceneRenderer::render(const RenderRequest& req) {
  Impl& s = *impl_;
  if (req.frames < 1) throw std::invalid_argument("frames must be at least 1");
  if (!(req.params.radius_m > 0.0f) || !std::isfinite(req.params.radius_m))
    throw std::invalid_argument("radius must be a positive number of metres");
  if (!std::isfinite(req.time)) throw std::invalid_argument("time must be a finite number of seconds");
  if (!(req.deadline_ms >= 0.0)) throw std::invalid_argument("deadline must be >= 0 ms");
  RenderStatsInputs si;
  si.started = Clock::now();
  const ssdf::ViewParams view = ssdf::make_view(req.camera, req.guard_px);
  const Manifest& m = s.package.manifest();

  RenderResult r;
  r.width = req.camera.width;
  r.height = req.camera.height;
  FrameStats& fs = r.vgr;
  s.residency.set_stats(&fs);
  fs.chunks_total = uint32_t(m.chunks.size());
  fs.triangles_total = m.triangles;
  fs.cpu_budget_bytes = s.residency.cpu().budget();
  fs.gpu_budget_bytes = s.options.gpu_budget_bytes;
  fs.cpu_peak_bytes = s.residency.cpu().used();
  fs.gpu_peak_bytes = s.residency.gpu().used() + s.residency.deformable_gpu_bytes();
  const uint64_t decoded_before = s.residency.decoded_triangles();
  s.pose(req, fs);

  std::optional<ssdf::ABufferStats> abuffer_stats;
  CaptureReport capture;
  std::string subpixel_fallback;  // why a frame refined on the fragment mesh instead of the triangles
  std::optional<ssdf::KernelStats> kernel_stats;  // the sub-pixel refinement's stats (last frame)
  if (req.groundtruth) {
    // Out of core (ray_truth.hpp): the truth over the units the planner finds
    // relevant, planned with the rays' visibility pass, on the per-unit BVHs
    // the ray capture and the point queries share (ray_scene.hpp).
    auto t_plan = Clock::now();
    std::vector<uint32_t> drawn_units;
    s.plan(req, view, /*with_rays=*/true, fs, drawn_units);
    si.plan_ms = ms_since(t_plan);
    RaySceneStats rs;
    CaptureReport report;
    RTCScene top = s.frame_top_level(drawn_units, rs, report);
    RayTruthStats ts;
    PointQueryStats ps;
    auto tk = Clock::now();
    ssdf::GroundTruthImage g = ray_truth(
        top, s.rays->instances(), view, req.params,
        [&](std::span<const glm::vec3> points, std::span<const uint32_t> exclude, float max_distance) {
          return query_points_out_of_core(
              s.ray_scene(), s.units, points, max_distance, exclude, req.params.environment_set,
              [&](const std::vector<uint32_t>& wanted) { s.ensure_bvhs(wanted, rs, report); }, ps);
        },
        req.witness ? &r.witness : nullptr, ts);
    si.kernel_ms = ms_since(tk);
    // The truth's cost as FrameStats has always named it: BVH builds (the
    // visibility pass's and the frame's), refits + the top level, decoding.
    const double built_ms = rs.build_ms + s.ray_vis_stats.build_ms;
    const double refit_ms = rs.refit_ms + s.ray_vis_stats.refit_ms;
    fs.truth_build_ms = built_ms - refit_ms;
    fs.truth_refit_ms = refit_ms + rs.top_level_ms;
    fs.truth_decode_ms = report.decode_ms + s.ray_vis_report.decode_ms;
    si.build_ms = fs.truth_build_ms;
    si.truth_build_ms = fs.truth_build_ms;
    si.truth_decode_ms = fs.truth_decode_ms;
    r.distance = std::move(g.distance);
    r.nearest_id = std::move(g.nearest_id);
    r.visible_id = std::move(g.visible_id);
    r.depth = std::move(g.visible_depth);
    si.frames.push_back({0, si.kernel_ms, std::nullopt});
    si.accumulated_samples = 1;
    s.prefetch(req, fs);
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
    auto ensure_abuffer = [&](bool with_refs) {
      if (!s.abuffer || s.abuffer_mode != mode || s.abuffer_triangle_refs != with_refs) {
        ssdf::ABufferOptions opt;
        opt.mode = mode;
        opt.triangle_refs = with_refs;
        opt.max_binding_bytes = s.options.max_binding_bytes;
        s.abuffer = std::make_unique<ssdf::ABuffer>(s.context, opt);
        s.forget_capture();
        s.abuffer_mode = mode;
        s.abuffer_triangle_refs = with_refs;
      }
    };
    // The raster capture's triangle table holds every drawn triangle (36 B
    // each) in at most kMaxFragmentBindings SSBOs: a large D on a big scene
    // can draw more. Auto then refines on the fragment mesh (stats.json
    // subpixel.fallback says so); an explicit Triangles request is refused
    // before any work, naming the limit. (The ray capture's table holds only
    // the triangles its rays hit.)
    const uint64_t table_capacity = [&] {
      long long limit = s.context.limits().max_ssbo_block_bytes;
      if (s.options.max_binding_bytes > 0) limit = std::min(limit, s.options.max_binding_bytes);
      const uint64_t per_binding_bytes = uint64_t(std::max<long long>(limit, 36));
      uint64_t per = 1;
      while (per * 2 * ssdf::kTriangleFloats * sizeof(float) <= per_binding_bytes) per *= 2;
      return per * uint64_t(ssdf::kMaxFragmentBindings);
    }();
    // The capture backend (CaptureBackend): the rays plan with the ray
    // visibility pass too, so no step rasterises triangles. Auto runs both
    // paths on its first frame, times each (planning + capture) and keeps the
    // faster one; that frame's image comes from the one kept.
    capture.requested = to_string(req.capture);
    const bool measure = req.capture == CaptureBackend::Auto && !s.auto_choice;
    auto plan_and_capture = [&](CaptureBackend backend) -> const ssdf::FragmentBuffer& {
      const bool rays = backend == CaptureBackend::Rays;
      fs.chunks_drawn = fs.deformables_drawn = 0;
      fs.triangles_drawn = 0;
      auto t_plan = Clock::now();
      std::vector<uint32_t> drawn_units;
      const std::vector<ssdf::DrawItem> draws = s.plan(req, view, rays, fs, drawn_units);
      si.plan_ms = ms_since(t_plan);
      auto t_capture = Clock::now();
      bool with_refs = refs;
      if (!rays && refs && fs.triangles_drawn > table_capacity) {
        if (req.params.subpixel_source == Source::Triangles)
          throw std::invalid_argument("subpixel source triangles: the frame draws " +
                                      std::to_string(fs.triangles_drawn) + " triangles, the A-buffer's triangle "
                                      "table holds at most " + std::to_string(table_capacity) +
                                      " on this driver (GL_MAX_SHADER_STORAGE_BLOCK_SIZE x " +
                                      std::to_string(ssdf::kMaxFragmentBindings) +
                                      " SSBOs); use a smaller D, subpixel source auto or mesh, or --capture rays");
        with_refs = false;
        subpixel_fallback = "the frame draws " + std::to_string(fs.triangles_drawn) +
                            " triangles, more than the raster triangle table holds (" +
                            std::to_string(table_capacity) + "): refined on the fragment mesh";
      }
      // Nothing the capture reads changed since the last one (the same
      // backend, mode, camera, drawn units in their poses): its fragments,
      // and with them the sub-pixel triangle table, are still the frame's.
      // A camera at rest refining (frames > 1 over several requests, the
      // page's refinement) then pays for the kernel alone.
      std::vector<double> key = s.capture_key(rays, mode, with_refs, view, drawn_units);
      if (!measure && s.last_capture && key == s.last_capture_key) {
        // What the fragments are (counts) from the capture that made them;
        // the work of this frame: none beyond the planner's.
        const CaptureReport now = capture;  // what was asked and chosen: this frame's
        capture = s.last_capture_report;
        capture.requested = now.requested;
        capture.backend = now.backend;
        capture.reason = now.reason;
        capture.auto_raster_ms = now.auto_raster_ms;
        capture.auto_rays_ms = now.auto_rays_ms;
        capture.reused = true;
        capture.bvhs_built = rays ? s.ray_vis_stats.bvhs_built : 0;
        capture.bvhs_refitted = rays ? s.ray_vis_stats.bvhs_refitted : 0;
        capture.triangles_built = rays ? s.ray_vis_stats.triangles_built : 0;
        capture.bvh_build_ms = rays ? s.ray_vis_stats.build_ms : 0.0;
        capture.chunks_decoded = rays ? s.ray_vis_report.chunks_decoded : 0;
        capture.decode_ms = rays ? s.ray_vis_report.decode_ms : 0.0;
        capture.top_level_ms = capture.trace_ms = capture.assemble_ms = capture.upload_ms = 0.0;
        si.exact_capture = s.last_capture_exact;
        si.per_pass_ms = si.visible_ms = 0.0;
        if (!rays) abuffer_stats = s.abuffer->stats();
        si.capture_ms = ms_since(t_capture);
        return *s.last_capture;
      }
      const ssdf::FragmentBuffer* fb = nullptr;
      if (rays) {
        fb = &s.capture_rays(view, drawn_units, refs, capture);
        capture.bvhs_built += s.ray_vis_stats.bvhs_built;
        capture.bvhs_refitted += s.ray_vis_stats.bvhs_refitted;
        capture.triangles_built += s.ray_vis_stats.triangles_built;
        capture.bvh_build_ms += s.ray_vis_stats.build_ms;
        capture.chunks_decoded += s.ray_vis_report.chunks_decoded;
        capture.decode_ms += s.ray_vis_report.decode_ms;
        si.exact_capture = true;
        si.per_pass_ms = si.visible_ms = 0.0;
        abuffer_stats.reset();
      } else {
        ensure_abuffer(with_refs);
        fb = &s.abuffer->capture(view, draws);
        glFinish();
        const ssdf::ABufferStats& ab = s.abuffer->stats();
        si.per_pass_ms = ab.ms_per_pass;
        si.visible_ms = ab.visible_ms;
        si.exact_capture = ab.dropped_fragments == 0 && ab.overflow_pixels == 0 && ab.misrouted_pixels == 0;
        abuffer_stats = ab;
      }
      s.last_capture = fb;
      s.last_capture_key = std::move(key);
      s.last_capture_report = capture;
      s.last_capture_exact = si.exact_capture;
      si.capture_ms = ms_since(t_capture);
      return *fb;
    };
    CaptureBackend backend = req.capture;
    if (measure) {
      auto t_raster = Clock::now();
      plan_and_capture(CaptureBackend::Raster);
      s.auto_raster_ms = ms_since(t_raster);
      auto t_rays = Clock::now();
      plan_and_capture(CaptureBackend::Rays);
      s.auto_rays_ms = ms_since(t_rays);
      s.auto_choice = s.auto_rays_ms < s.auto_raster_ms ? CaptureBackend::Rays : CaptureBackend::Raster;
    }
    if (backend == CaptureBackend::Auto) {
      backend = *s.auto_choice;
      capture.auto_raster_ms = s.auto_raster_ms;
      capture.auto_rays_ms = s.auto_rays_ms;
      capture.reason = std::string("measured on this renderer's first auto frame (planning + capture): raster ") +
                       std::to_string(s.auto_raster_ms) + " ms, rays " + std::to_string(s.auto_rays_ms) + " ms";
    }
    capture.backend = to_string(backend);
    // The measuring frame ran rays last: a raster choice plans and captures again.
    const ssdf::FragmentBuffer* fragments_ptr =
        measure && backend == CaptureBackend::Rays ? &*s.ray_fragments : &plan_and_capture(backend);
    const ssdf::FragmentBuffer& fragments = *fragments_ptr;

    auto t_kernel = Clock::now();
    for (int f = 0; f < req.frames; ++f) {
      ssdf::KernelParams p = req.params;
      p.frame = req.params.frame + uint32_t(f);
      auto tf = Clock::now();
      s.kernels->run(fragments, view, p, /*refine=*/f > 0);
      si.frames.push_back({f, ms_since(tf), s.kernels->stats().ms});
    }
    si.kernel_ms = ms_since(t_kernel);
    si.build_ms = s.kernels->stats().build_ms;
    si.accumulated_samples = s.kernels->stats().accumulated_samples;
    kernel_stats = s.kernels->stats();

    auto t_read = Clock::now();
    r.distance = s.kernels->read_distance();
    r.nearest_id = s.kernels->read_nearest_id();
    r.visible_id = ssdf::read_visible_ids(fragments, r.width, r.height, req.guard_px);
    r.depth = ssdf::read_visible_depths(fragments, r.width, r.height, req.guard_px);
    if (req.witness) {
      // View-space witnesses to the world.
      const glm::mat4 to_world = glm::inverse(view.view);
      r.witness = s.kernels->read_nearest_point();
      for (glm::vec3& w : r.witness)
        if (std::isfinite(w.x)) w = glm::vec3(to_world * glm::vec4(w, 1.0f));
    }
    si.read_ms = ms_since(t_read);
    s.prefetch(req, fs);
  }
  fs.cpu_resident_bytes = s.residency.cpu().used();
  fs.gpu_resident_bytes = s.residency.gpu().used() + s.residency.deformable_gpu_bytes();
  s.residency.note_peaks();
  fs.pending_requests = s.streamer.pending();
  const uint64_t decoded = s.residency.decoded_triangles() - decoded_before;
  fs.decode_mtris_per_s = fs.decode_ms > 0.0 ? double(decoded) / (fs.decode_ms * 1e3) : 0.0;
  const uint32_t firsts = fs.gpu_hits + fs.cpu_hits + fs.misses;
  fs.cache_hit_rate = firsts ? double(fs.gpu_hits + fs.cpu_hits) / firsts : 1.0;
  r.complete = fs.complete;
  s.residency.set_stats(nullptr);

  ssdf::flip_rows(r.distance, r.width, r.height);
  ssdf::flip_rows(r.nearest_id, r.width, r.height);
  ssdf::flip_rows(r.visible_id, r.width, r.height);
  ssdf::flip_rows(r.depth, r.width, r.height);
  if (!r.witness.empty()) ssdf::flip_rows(r.witness, r.width, r.height);
  set_error_bound(req, view, r);
  // One CPU colour map for every kernel and the truth, plus the legend strip.
  r.color = ssdf::add_legend(ssdf::colorize(r.distance, req.params.radius_m, req.params.threshold_m), r.width,
                             r.height, req.params.radius_m, req.params.threshold_m, r.color_height);

  si.renderer = s.context.renderer();
  si.platform = s.context.platform();
  si.scene_dir = s.package.dir().string();
  si.manifest = &m;
  si.abuffer = abuffer_stats ? &*abuffer_stats : nullptr;
  si.capture = req.groundtruth ? nullptr : &capture;
  si.subpixel_fallback = subpixel_fallback;
  si.kernel = kernel_stats ? &*kernel_stats : nullptr;
  r.stats_json = render_stats_json(req, r, si);
  return r;
}

}  // namespace vgr
