// vgr/src/render_stats_json.hpp — a render's stats.json (internal;
// docs/architecture.md §9): what the renderer measured, in the units the
// keys say (*_ms milliseconds, *_bytes / resident_bytes bytes, *_m metres,
// pixel coordinates with row 0 at the top). Pure CPU, no GL: testable
// without a context.
#pragma once

#include "stopwatch.hpp"

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/abuffer.hpp>
#include <ssdf/kernels.hpp>

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace vgr {

// Summary of a distance image (row 0 = top): pixels with a surface (not
// NaN), of those the clear ones (+inf), those under a threshold (> 0), and
// the first smallest finite distance in row-major order (min_x = -1: none).
struct DistanceSummary {
  float min_d = std::numeric_limits<float>::infinity();
  int min_x = -1, min_y = -1;
  uint64_t surface = 0, clear = 0, under = 0;
};
DistanceSummary summarize_distance(const std::vector<float>& distance, int width, int height, float threshold_m);

struct FrameTiming {
  int frame = 0;
  double ms = 0.0;                  // wall time of the frame's kernel run
  std::optional<double> kernel_ms;  // GL kernels: ssdf::KernelStats::ms of the run (the truth has none)
};

// stats.json "capture": which backend captured the fragments and, for the
// rays, what the Embree side cost.
struct CaptureReport {
  std::string requested = "raster";    // raster | rays | auto
  std::string backend = "raster";      // what ran
  std::string reason;                  // auto: what the measurement said
  bool reused = false;                 // nothing the capture reads changed: the last capture's fragments
  double auto_raster_ms = -1.0, auto_rays_ms = -1.0;  // auto's measurement (-1 = not measured)
  bool rays = false;                   // the fields below are set
  uint64_t rays_traced = 0, fragments = 0, duplicate_hits = 0, triangles = 0;
  uint32_t instances = 0, bvhs_built = 0, bvhs_refitted = 0, cached_units = 0;
  uint64_t triangles_built = 0, cache_bytes = 0, cache_budget_bytes = 0, embree_bytes = 0;
  double bvh_build_ms = 0.0, top_level_ms = 0.0, trace_ms = 0.0, assemble_ms = 0.0, upload_ms = 0.0,
         decode_ms = 0.0;
  uint32_t chunks_decoded = 0;         // chunks decoded for their BVH (not in the CPU cache)
};

// Everything stats.json reports beyond the request and the result.
struct RenderStatsInputs {
  std::string renderer, platform;           // ssdf::GlContext
  std::string scene_dir;
  const Manifest* manifest = nullptr;
  const ssdf::ABufferStats* abuffer = nullptr;  // null: no A-buffer (groundtruth)
  const CaptureReport* capture = nullptr;       // null: groundtruth
  std::string subpixel_fallback;                // why the refinement used the fragment mesh ("" = it did not fall back)
  const ssdf::KernelStats* kernel = nullptr;    // null: no GL kernel (groundtruth)
  std::vector<FrameTiming> frames;
  uint64_t accumulated_samples = 0;
  bool exact_capture = true;
  double plan_ms = 0.0, visible_ms = 0.0, capture_ms = 0.0, per_pass_ms = 0.0, kernel_ms = 0.0, build_ms = 0.0,
         read_ms = 0.0;
  double truth_build_ms = 0.0, truth_decode_ms = 0.0;  // of the last full truth build (groundtruth only)
  Clock::time_point started;                           // timings_ms.total runs from here to the dump
};

// stats.json of a render (nlohmann dump, 2-space indent, keys sorted).
std::string render_stats_json(const RenderRequest& req, const RenderResult& result, const RenderStatsInputs& in);

}  // namespace vgr
