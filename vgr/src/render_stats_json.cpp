// stats.json of a render; see render_stats_json.hpp.
#include "render_stats_json.hpp"

#include <ssdf/camera.hpp>

#include <nlohmann/json.hpp>

#include <cmath>

namespace vgr {

using nlohmann::json;

DistanceSummary summarize_distance(const std::vector<float>& distance, int width, int height, float threshold) {
  DistanceSummary s;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      float d = distance[size_t(y) * width + x];
      if (std::isnan(d)) continue;
      ++s.surface;
      if (std::isinf(d)) {
        ++s.clear;
        continue;
      }
      if (threshold > 0.0f && d < threshold) ++s.under;
      if (d < s.min_d) {
        s.min_d = d;
        s.min_x = x;
        s.min_y = y;
      }
    }
  return s;
}

namespace {

json abuffer_json(const ssdf::ABufferStats& ab) {
  return {{"mode", ssdf::to_string(ab.mode)},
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
}

json capture_json(const CaptureReport& c) {
  json j = {{"requested", c.requested}, {"backend", c.backend}, {"reused", c.reused}};
  if (c.requested == "auto")
    j["auto"] = {{"raster_ms", c.auto_raster_ms}, {"rays_ms", c.auto_rays_ms}, {"reason", c.reason}};
  if (c.rays)
    j["rays"] = {{"rays", c.rays_traced},
                 {"fragments", c.fragments},
                 {"duplicate_hits", c.duplicate_hits},
                 {"hit_triangles", c.triangles},
                 {"instances", c.instances},
                 {"bvhs_built", c.bvhs_built},
                 {"bvhs_refitted", c.bvhs_refitted},
                 {"triangles_built", c.triangles_built},
                 {"chunks_decoded", c.chunks_decoded},
                 {"cached_units", c.cached_units},
                 {"cache_bytes", c.cache_bytes},
                 {"cache_budget_bytes", c.cache_budget_bytes},
                 {"embree_bytes", c.embree_bytes},
                 {"decode_ms", c.decode_ms},
                 {"bvh_build_ms", c.bvh_build_ms},
                 {"top_level_ms", c.top_level_ms},
                 {"trace_ms", c.trace_ms},
                 {"assemble_ms", c.assemble_ms},
                 {"upload_ms", c.upload_ms}};
  return j;
}

json subpixel_json(const ssdf::KernelStats& ks, const std::string& fallback) {
  return {{"enabled", ks.subpixel},
          {"fallback", fallback.empty() ? json(nullptr) : json(fallback)},
          {"ms", ks.subpixel_ms},
          {"examined_pixels", ks.subpixel_examined},
          {"refined_pixels", ks.subpixel_refined},
          {"over_budget_pixels", ks.subpixel_over_budget},
          {"triangles", ks.subpixel_triangles},
          {"triangle_tests", ks.subpixel_triangle_tests}};
}

json vgr_json(const RenderRequest& req, const FrameStats& fs, const RenderStatsInputs& in) {
  json v = {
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
      {"timings_ms", {{"plan", in.plan_ms},
                      {"visibility", fs.visibility_ms},
                      {"relevance", fs.relevance_ms},
                      {"wait", fs.wait_ms},
                      {"upload", fs.upload_ms},
                      {"dynamics", fs.dynamics_ms},
                      {"truth_build", fs.truth_build_ms},
                      {"truth_refit", fs.truth_refit_ms}}},
  };
  if (req.groundtruth)
    v["groundtruth"] = {{"build_ms", in.truth_build_ms}, {"decode_ms", in.truth_decode_ms},
                        {"rebuilt", fs.truth_build_ms > 0.0}, {"refit_ms", fs.truth_refit_ms},
                        {"refitted", fs.truth_refit_ms > 0.0}};
  return v;
}

}  // namespace

std::string render_stats_json(const RenderRequest& req, const RenderResult& r, const RenderStatsInputs& in) {
  const Manifest& m = *in.manifest;
  const FrameStats& fs = r.vgr;
  const float threshold = req.params.threshold_m;
  const DistanceSummary sum = summarize_distance(r.distance, r.width, r.height, threshold);
  json min_json = nullptr;
  if (sum.min_x >= 0) {
    // The pair is (visible object A(x), nearest other object n(x)).
    const uint32_t visible = r.visible_id[size_t(sum.min_y) * r.width + sum.min_x];
    const uint32_t other = r.nearest_id[size_t(sum.min_y) * r.width + sum.min_x];
    auto name = [&](uint32_t id) -> std::string {
      const ObjectInfo* o = m.find_object(id);
      return o ? o->name : std::string();
    };
    min_json = {{"m", sum.min_d}, {"pixel", {sum.min_x, sum.min_y}}, {"objects", {visible, other}},
                {"object_names", {name(visible), name(other)}}};
  }
  json frames = json::array();
  for (const FrameTiming& f : in.frames) {
    if (f.kernel_ms)
      frames.push_back({{"frame", f.frame}, {"ms", f.ms}, {"kernel_ms", *f.kernel_ms}});
    else
      frames.push_back({{"frame", f.frame}, {"ms", f.ms}});
  }

  json stats = {
      {"renderer", in.renderer},
      {"platform", in.platform},
      {"scene", {{"dir", in.scene_dir}, {"objects", m.objects.size()}, {"chunks", m.chunks.size()},
                 {"triangles", m.triangles}}},
      {"camera", json::parse(ssdf::camera_to_json(req.camera))},
      {"kernel", req.groundtruth ? std::string("groundtruth") : std::string(ssdf::to_string(req.params.kernel))},
      {"groundtruth_of", req.groundtruth ? json(ssdf::to_string(req.params.kernel)) : json(nullptr)},
      {"samples", req.params.samples},
      {"radius_m", req.params.radius_m},
      {"frames", req.frames},
      {"guard_px", req.guard_px},
      {"abuffer", in.abuffer ? abuffer_json(*in.abuffer) : json(nullptr)},
      {"capture", in.capture ? capture_json(*in.capture) : json(nullptr)},
      // load_and_upload: this frame's streaming (waiting for decodes + uploads).
      {"timings_ms", {{"load_and_upload", fs.wait_ms + fs.upload_ms},
                      {"plan", in.plan_ms},
                      {"visible", in.visible_ms},
                      {"abuffer", in.capture_ms},
                      {"abuffer_per_pass", in.per_pass_ms},
                      {"kernel", in.kernel_ms},
                      {"build", in.build_ms},
                      {"readback", in.read_ms},
                      {"total", ms_since(in.started)}}},
      {"per_frame", frames},
      {"accumulated_samples", in.accumulated_samples},
      // exact-image / grid sub-pixel refinement (ssdf/kernels.hpp): its
      // time is inside timings_ms.kernel.
      {"subpixel", in.kernel ? subpixel_json(*in.kernel, in.subpixel_fallback) : json(nullptr)},
      // complete: every relevant chunk was drawn (never a silently
      // incomplete image); exact_capture: the A-buffer dropped or mis-routed
      // no fragment.
      {"complete", fs.complete},
      {"missing_relevant_chunks", fs.missing_relevant},
      {"exact_capture", in.exact_capture},
      {"triangles_drawn", fs.triangles_drawn},
      {"gpu_bytes", fs.gpu_resident_bytes},
      {"vgr", vgr_json(req, fs, in)},
      {"min_distance", min_json},
      {"threshold_m", threshold},
      {"pixels_under_threshold", sum.under},
      {"pixels_with_surface", sum.surface},
      {"pixels_clear", sum.clear},
      // docs/architecture.md §10: how far from the geometric truth any
      // finite d(x) of this image may be.
      {"error_bound", r.error_bound_m >= 0.0f
                          ? json{{"stated", true},
                                 {"above_m", r.error_bound_m},
                                 {"below_m", 0.0},
                                 {"basis", req.groundtruth ? "exact (Embree), float rounding"
                                                           : "2 pixel footprints at the nearest point's depth "
                                                             "(<= visible depth + d); holds where that point is "
                                                             "inside the view (guard band)"}}
                          : json{{"stated", false},
                                 {"basis", "no bound for this kernel (sampling and X-ray kernels are upper "
                                           "bounds of exact-image only; directed too, except that an entry "
                                           "into a solid may lie up to a pixel footprint below it)"}}},
  };
  return stats.dump(2);
}

}  // namespace vgr
