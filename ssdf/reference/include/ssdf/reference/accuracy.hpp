// ssdf/reference/accuracy.hpp — comparing a distance image with the geometric
// truth: the metrics of the evaluation harness (bench/eval_accuracy.cpp) and of
// tests/vgr/test_accuracy.cpp, in one place so both count the same.
//
// All images here are camera pixels in *file* row order (row 0 = top), the
// layout of vgr::RenderResult.
//
// Pixel footprint: fp(z) = 2 z tan(fov_y / 2) / H, the view-space edge of one
// pixel at linear depth z (= 1 / ViewParams::pixels_per_metre(z)).
//
// The bound (derived in docs/eval/README.md): for a pixel whose visible point
// p is the same in raster and ray (same visible object), with true closest
// point q* on another object B at depth z_q inside the captured frustum,
//   d_truth  <=  d_exact-image = d_grid  <=  d_truth + ½ fp(z_q) sqrt(1 + sec²θ)
// where θ is the angle between the view ray and B's normal at q*: every
// fragment lies on a true surface (plane depth at the pixel centre), so the
// image-space minimum runs over a subset of B and never undershoots; the
// pixel-centre rays sample B around q* on a lattice of pitch fp(z_q) by
// fp(z_q) sec θ, so some sample lies within half its diagonal of q*. With
// θ <= 75° the excess is below 2 fp(z_q) — the "2 footprints" used below.
#pragma once

#include <ssdf/camera.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace ssdf {

inline float pixel_footprint(const ViewParams& view, float z) { return 2.0f * z * view.tan_half_fov_y / float(view.height); }

// What the ray-traced truth says about every pixel beyond its distance: the
// visible point and the true closest point of another object within D.
struct TruthGeometry {
  int width = 0, height = 0;
  std::vector<uint32_t> visible_id;      // A(x), 0 = no surface
  std::vector<float> visible_depth;      // z_p (m); +inf no surface
  std::vector<glm::vec3> visible_world;  // p in world space, reconstructed from z_p through the camera
                                         // (ViewParams::view_position + inverse view matrix); NaN none
  std::vector<float> closest_distance;   // |q* - p| (m); +inf nothing within D; NaN no surface
  std::vector<uint32_t> closest_id;      // object of q*, 0 = none
  std::vector<float> closest_depth;      // linear view depth of q* (m); NaN none
  std::vector<uint8_t> closest_in_view;  // 1: q* projects inside the image and lies in [near, far]
  std::vector<float> footprint_m;        // fp(z_q); fp(z_p) where there is no q*; NaN no surface
  float max_reconstruction_error_m = 0;  // max |reconstructed p - traced hit| (a self-check)
  double ms = 0;                         // wall time of analyse_truth
};

// Traces the primary ray of every pixel (GroundTruthScene::trace_visible)
// and finds q* with exact point queries (query_points, grouped by visible
// object, the visible object skipped, restricted to `environment` if non-
// empty, max distance D). Pixels whose visible object is outside a non-empty
// `query_set` get no q* (closest_distance NaN).
TruthGeometry analyse_truth(const GroundTruthScene& scene, const ViewParams& view, float radius_m,
                            std::span<const uint32_t> query_set = {}, std::span<const uint32_t> environment = {});

struct CompareOptions {
  float radius_m = 1.0f;        // D
  float threshold_m = 0.0f;     // safety threshold T (0 = no alarm counts)
  float margin_footprints = 2;  // "beyond the margin": truth below the limit by more than this many fp(z_q)
  float bound_footprints = 2;   // the excess counted as "within bound": kernel - truth <= this many fp(z_q)
  bool exclude_out_of_view = false;  // skip pixels whose q* lies outside the captured frustum
};

struct CompareMetrics {
  uint64_t compared = 0;        // both see a surface of the same object, both values not NaN
  uint64_t finite_truth = 0;    // of those, truth < D: the pixels the errors are over
  uint64_t out_of_view = 0;     // compared pixels with q* outside the frustum (skipped if exclude_out_of_view)
  double mean_rel = 0, p95_rel = 0, max_rel = 0;
  double share_over_5pct = 0;
  double max_abs_m = 0;
  double mean_excess_fp = 0, p99_excess_fp = 0, max_excess_fp = 0;  // (kernel - truth) / fp(z_q)
  uint64_t within_bound = 0;    // finite truth and kernel - truth <= bound_footprints fp(z_q)
  uint64_t under_truth = 0;     // kernel < truth - (0.1 mm + 1e-5 z_p): below the truth beyond float
                                // rounding — impossible for exact-image/grid (see above)
  uint64_t false_clears = 0;    // truth < D, kernel +inf (clear)
  uint64_t false_clears_beyond_margin = 0;  // truth < D - margin fp(z_q), kernel +inf
  uint64_t missed_alarms = 0;   // truth < T, kernel >= T (or clear)
  uint64_t missed_alarms_beyond_margin = 0; // truth < T - margin fp(z_q), kernel >= T
  uint64_t false_alarms = 0;    // kernel < T <= truth
};

// Compares a kernel image with the truth (both file row order). rel_map, if
// given, receives |k - t| / t per pixel (NaN where not compared, +inf false
// clear). geometry may be null (then no footprint figures, margins = 0).
// A kernel value of +inf where the truth is finite counts as D in the errors.
// Relative error = |k - t| / max(t, D / 1000) over compared pixels with t < D.
CompareMetrics compare(std::span<const float> kernel, std::span<const uint32_t> kernel_visible,
                       std::span<const float> truth, std::span<const uint32_t> truth_visible,
                       const TruthGeometry* geometry, const CompareOptions& options,
                       std::vector<float>* rel_map = nullptr);

}  // namespace ssdf
