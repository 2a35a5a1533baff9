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

// Everything stats.json reports beyond the request and the result.
struct RenderStatsInputs {
  std::string renderer, platform;           // ssdf::GlContext
  std::string scene_dir;
  const Manifest* manifest = nullptr;
  const ssdf::ABufferStats* abuffer = nullptr;  // null: no A-buffer (groundtruth)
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
