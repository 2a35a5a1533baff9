// paper_metrics.hpp — the metrics of eval_accuracy --paper (the comparison
// with the paper's Table 1) and the paper's own figures quoted from its text.
//
// The paper (its §4) measured its "error rate" "against the image space
// ground truth" (all fragments of the A-buffer per pixel) and "All scenes are
// compared with a 800x800 ground truth"; it does not define the metric. So
// --paper computes several precisely named metrics (a)-(g) against three
// references — the image-space truth on an A-buffer of twice the kernel
// resolution (the paper's setting for 400²), the same-resolution image-space
// truth, and the Embree geometric truth — and prints the paper's own figures
// beside them as quotations parsed from the paper's text (line numbers
// given), never typed in.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace eval {

// One kernel-vs-reference comparison: pairs (k, t) of a kernel pixel and a
// reference pixel that see the same object (both values not NaN).
struct PaperMetrics {
  uint64_t pairs = 0;        // object pixels compared
  uint64_t finite = 0;       // of those, t < D
  double mean_rel = 0;       // (a) mean |k' - t| / max(t, D/1000) over t < D, k' = min(k, D)
  double mean_abs_d = 0;     // (b) mean |k' - t'| / D over pairs with t < D or k < D (t' = min(t, D))
  double mean_rel_all = 0;   // (c) mean |k' - t'| / max(t', D/1000) over all pairs (both clear: 0)
  double median_rel = 0;     // (d) median of (a)'s terms
  double over_5pct = 0;      // (e) share of t < D pairs with (a)'s term > 5 %
  double ratio_sums = 0;     // (f) sum |k' - t| / sum t over t < D
  double mismatch = 0;       // (g) share of t < D pairs with (a)'s term > 0.1 % (not equal within half-float depth
                             //     precision, ~1/2048, the paper's 16-bit A-buffer)
  double false_clear = 0;    // share of t < D pairs where the kernel is clear
};

// Accumulates the pairs (k, t) of one kernel against one reference.
struct PaperAccumulator {
  float D = 1.0f;
  std::vector<double> rel;  // (a) terms
  double sum_abs_d = 0, sum_rel_all = 0, sum_abs = 0, sum_t = 0;
  uint64_t pairs = 0, n_abs_d = 0, clears = 0;
  void add(float k, float t);
  PaperMetrics result() const;
};

// The paper's Table 1 rows "Random|Halton, N samples" with their six
// "ms & error%" cells (Sibenik 200², 400², 800², Factory 200², 400², 800²),
// parsed from the paper's text with the line number of each row.
struct PaperRow {
  std::string method;  // "random" / "halton"
  int samples = 0;
  int line = 0;
  std::vector<std::pair<double, double>> cells;  // (ms, error %)
};

// The rows found in `text`; none if it cannot be read.
std::vector<PaperRow> parse_paper_table(const std::filesystem::path& text);

}  // namespace eval
