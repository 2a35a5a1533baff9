// plot.hpp — CPU figures for the accuracy evaluation (eval_accuracy only, so
// they live in bench/ and not in the ssdf library): the per-pixel error colour
// map and a small line-plot rasteriser (axes, ticks, labels, legend) for
// error-vs-samples curves. RGBA8 images, row 0 = top, ready for
// vgr::write_png(). Text is stb_easy_font through the same rasteriser as the
// distance legend (ssdf/raster_text.hpp), so both draw text alike. No GL.
#pragma once

#include <ssdf/colormap.hpp>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace eval {

using ssdf::Rgba8;

// Error colour map, sequential dark -> bright (five stops after matplotlib's
// "inferno": black, purple, red, orange, pale yellow), so that small errors
// recede and large ones stand out on any distance image:
//   e in [0, max_e]  the ramp (e / max_e); e > max_e saturates at the top
//   +inf             kColorFalseClear: the method said "clear" where the
//                    truth is below D (the failure that matters)
//   NaN              kColorBackground: pixel not compared (no surface, not
//                    queried, or a silhouette pixel where the two visible
//                    objects differ)
inline constexpr Rgba8 kColorFalseClear{0, 220, 255, 255};
Rgba8 error_color(float e, float max_e);

// Colourises a w x h relative-error image (any row order; kept) and appends
// a legend strip below it: the ramp labelled 0 .. max_e in percent (5 ticks),
// swatches for "false clear" and "n/a". Returns the w x out_h RGBA8 image.
// Throws std::invalid_argument if rel.size() != w*h or max_e <= 0.
std::vector<uint8_t> colorize_error(const std::vector<float>& rel, int w, int h, float max_e, int& out_h);

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;   // same length; non-finite or (on log axes) non-positive points are skipped
  Rgba8 color{0, 0, 0, 255};
  bool dashed = false;
  bool markers = true;        // a small square at every point
};

struct PlotOptions {
  int width = 640, height = 420;  // pixels
  std::string title, x_label, y_label;
  bool log_x = true;              // base-2 ticks (samples per pixel)
  bool log_y = false;             // 1-2-5 ticks per decade
  bool y_percent = false;         // tick labels as percent (value 0.05 -> "5%")
  // Axis ranges; NaN = from the data (log axes: the powers of the base
  // around the data; linear y: 0 .. a nice bound above the maximum).
  double x_min = std::numeric_limits<double>::quiet_NaN(), x_max = std::numeric_limits<double>::quiet_NaN();
  double y_min = std::numeric_limits<double>::quiet_NaN(), y_max = std::numeric_limits<double>::quiet_NaN();
};

// Rasterises the series into a white w x h image with a framed plot area,
// ticks and tick labels on both axes, axis labels, title and a legend box.
// Throws std::invalid_argument for sizes under 160 x 120, series whose x and
// y differ in length, or no drawable point at all.
std::vector<uint8_t> plot_curves(const std::vector<PlotSeries>& series, const PlotOptions& options);

}  // namespace eval
