// tables.hpp — the sections eval_accuracy writes for each camera, in the
// order it writes them (docs/eval/README.md describes every column). Each
// appends to the report (accuracy.md and the CSVs) and writes its PNGs into
// --out; the Markdown, CSV and PNG output is what the one-function harness
// wrote before it was split.
#pragma once

#include "common.hpp"

#include <string>

namespace eval {

// --paper: the comparison with the paper's Table 1 (metrics (a)-(g) of
// paper_metrics.hpp against the image-space truth at 2x and 1x the
// resolution and the geometric truth, the spread over the draw, the paper's
// figures quoted from --paper-text); OUT/paper.csv.
void paper_comparison(const CameraRun& run, Report& report);

// The renderer's Embree truth of the distance and its geometry (visible
// points, closest points, footprints), with the summary paragraph and
// OUT/truth_<cam>.png. The tables below compare against it.
struct Truth {
  vgr::RenderResult image;
  Timing timing;
  ssdf::TruthGeometry geom;
};
Truth geometric_truth(const CameraRun& run, Report& report);

// The image-space reference the tables name beside the geometric truth:
// exact-image, or grid where exact-image is left out or fails.
struct Reference {
  std::string name;
  vgr::RenderResult image;
  double mean_rel_vs_truth = 0;  // its own mean relative error against the geometric truth
};

// The paper's Table 1 with the geometric truth: every distance kernel (a
// shorter row set with --quick), error maps OUT/error_<cam>_<kernel>.png,
// OUT/grid_<cam>.png, the sub-pixel notes and the error bands. Returns the
// image-space reference it chose.
Reference distance_table(const CameraRun& run, const Truth& truth, Report& report);

// Directed (1 vector, cone) and X-ray kernels against the Embree truth of the
// same quantity.
void directed_xray_table(const CameraRun& run, Report& report);

// --query-object: the query object against the static environment, with the
// OpenVDB grid as a baseline column (--vdb, --vdb-log).
void query_table(const CameraRun& run, Report& report);

// Mean relative error against samples per pixel for random, halton and
// refined halton, against the truth and the reference: the table,
// error_vs_samples.csv and the plot OUT/error_vs_samples_<cam>.png.
void error_vs_samples(const CameraRun& run, const Truth& truth, const Reference& ref, Report& report);

}  // namespace eval
