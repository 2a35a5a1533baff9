// plot.cpp — error colour map and line plots (plot.hpp).
#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

// The legend strip's rasteriser, internal to ssdf: reached by path (like the
// tests reach internal headers) so that the plots and the distance legend
// share one implementation; libssdf holds its object code.
#include <ssdf/raster_text.hpp>

namespace eval {

namespace {

using ssdf::kColorBackground;
using ssdf::detail::draw_text;
using ssdf::detail::fill_rect;
using ssdf::detail::text_width;

// Five stops of matplotlib's "inferno" (van der Walt & Smith 2015), linearly
// interpolated: perceptually ordered and readable in greyscale.
constexpr float kInferno[5][3] = {{0, 0, 4}, {87, 16, 110}, {188, 55, 84}, {249, 142, 9}, {252, 255, 164}};

Rgba8 inferno(float t) {
  t = std::clamp(t, 0.0f, 1.0f) * 4.0f;
  int i = std::min(3, int(t));
  float f = t - float(i);
  Rgba8 c;
  uint8_t* dst[3] = {&c.r, &c.g, &c.b};
  for (int k = 0; k < 3; ++k) *dst[k] = uint8_t(std::lround(kInferno[i][k] + f * (kInferno[i + 1][k] - kInferno[i][k])));
  return c;
}

std::string percent(double v) {
  char buf[32];
  double p = v * 100.0;
  if (std::fabs(p) >= 10 || p == std::floor(p)) std::snprintf(buf, sizeof buf, "%.0f%%", p);
  else if (std::fabs(p) >= 1) std::snprintf(buf, sizeof buf, "%.1f%%", p);
  else std::snprintf(buf, sizeof buf, "%.2g%%", p);
  return buf;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// One-pixel line, DDA; `dashed` skips every other run of 6 pixels; `thick`
// pixels wide (square brush).
void draw_line(std::vector<uint8_t>& img, int w, int h, double x0, double y0, double x1, double y1, Rgba8 c,
               int thick, bool dashed, int& dash_phase) {
  double dx = x1 - x0, dy = y1 - y0;
  int n = std::max(1, int(std::ceil(std::max(std::fabs(dx), std::fabs(dy)))));
  for (int i = 0; i <= n; ++i, ++dash_phase) {
    if (dashed && (dash_phase / 6) % 2 == 1) continue;
    int x = int(std::lround(x0 + dx * i / n)), y = int(std::lround(y0 + dy * i / n));
    fill_rect(img, w, h, x - thick / 2, y - thick / 2, x - thick / 2 + thick, y - thick / 2 + thick, c);
  }
}

struct Axis {
  bool log = false;
  double lo = 0, hi = 1;  // data range shown (log: positive)
  double base = 10;       // log base for ticks
  double map(double v) const {
    return log ? (std::log(v) - std::log(lo)) / (std::log(hi) - std::log(lo)) : (v - lo) / (hi - lo);
  }
};

// Linear "nice" step (1, 2, 5 x 10^k) giving about `target` ticks.
double nice_step(double range, int target) {
  double raw = range / std::max(1, target);
  double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * mag) return m * mag;
  return 10 * mag;
}

std::vector<double> ticks(const Axis& a) {
  std::vector<double> t;
  if (a.log && a.base == 2) {
    for (double v = std::pow(2.0, std::floor(std::log2(a.lo))); v <= a.hi * 1.0000001; v *= 2)
      if (v >= a.lo * 0.9999999) t.push_back(v);
  } else if (a.log) {
    for (double dec = std::pow(10.0, std::floor(std::log10(a.lo))); dec <= a.hi * 1.0000001; dec *= 10)
      for (double m : {1.0, 2.0, 5.0})
        if (m * dec >= a.lo * 0.9999999 && m * dec <= a.hi * 1.0000001) t.push_back(m * dec);
  } else {
    double s = nice_step(a.hi - a.lo, 5);
    for (double v = std::ceil(a.lo / s) * s; v <= a.hi + s * 1e-6; v += s) t.push_back(std::fabs(v) < s * 1e-9 ? 0 : v);
  }
  return t;
}

}  // namespace

Rgba8 error_color(float e, float max_e) {
  if (std::isnan(e)) return kColorBackground;
  if (std::isinf(e)) return kColorFalseClear;
  return inferno(max_e > 0 ? e / max_e : 1.0f);
}

std::vector<uint8_t> colorize_error(const std::vector<float>& rel, int w, int h, float max_e, int& out_h) {
  if (w <= 0 || h <= 0 || rel.size() != size_t(w) * size_t(h))
    throw std::invalid_argument("colorize_error: image is not w*h (" + std::to_string(rel.size()) + " values for " +
                                std::to_string(w) + "x" + std::to_string(h) + ")");
  if (!(max_e > 0)) throw std::invalid_argument("colorize_error: max_e must be positive");
  const int s = w >= 400 ? 2 : 1;
  const int pad = 4 * s, bar_h = 10 * s, text_h = 8 * s;
  const int strip = pad + bar_h + 2 * s + text_h + pad;
  out_h = h + strip;
  std::vector<uint8_t> out(size_t(w) * out_h * 4);
  for (size_t i = 0; i < rel.size(); ++i) {
    Rgba8 c = error_color(rel[i], max_e);
    out[i * 4 + 0] = c.r;
    out[i * 4 + 1] = c.g;
    out[i * 4 + 2] = c.b;
    out[i * 4 + 3] = 255;
  }
  const Rgba8 bg{32, 32, 32, 255}, fg{255, 255, 255, 255};
  fill_rect(out, w, out_h, 0, h, w, out_h, bg);
  // Swatches on the right: false clear, n/a; the ramp fills the rest.
  const std::string fc = "false clear", na = "n/a";
  const int fc_w = (text_width(fc) + 2) * s, na_w = (text_width(na) + 2) * s;
  const int na_x0 = w - pad - na_w, fc_x0 = na_x0 - pad - fc_w;
  const int bar_x0 = pad + 2 * s, bar_x1 = std::max(bar_x0 + 1, fc_x0 - 3 * pad);
  const int bar_y0 = h + pad, bar_y1 = bar_y0 + bar_h, label_y = bar_y1 + 2 * s;
  for (int x = bar_x0; x < bar_x1; ++x) {
    float e = max_e * float(x - bar_x0) / float(std::max(1, bar_x1 - bar_x0 - 1));
    fill_rect(out, w, out_h, x, bar_y0, x + 1, bar_y1, error_color(e, max_e));
  }
  fill_rect(out, w, out_h, fc_x0, bar_y0, fc_x0 + fc_w, bar_y1, kColorFalseClear);
  fill_rect(out, w, out_h, na_x0, bar_y0, na_x0 + na_w, bar_y1, kColorBackground);
  draw_text(out, w, out_h, float(fc_x0), float(label_y), fc, s, fg);
  draw_text(out, w, out_h, float(na_x0), float(label_y), na, s, fg);
  int last_right = -1000;
  for (int i = 0; i <= 4; ++i) {
    int x = bar_x0 + int(std::lround(float(bar_x1 - 1 - bar_x0) * float(i) / 4.0f));
    std::string label = (i == 4 ? ">= " : "") + percent(max_e * i / 4.0);
    int tw = text_width(label) * s;
    int lx = std::clamp(x - tw / 2, 0, std::max(0, bar_x1 + 2 * pad - tw));
    fill_rect(out, w, out_h, x, bar_y1 - 3 * s, x + s, bar_y1, fg);
    if (lx < last_right + 3 * s) continue;
    draw_text(out, w, out_h, float(lx), float(label_y), label, s, fg);
    last_right = lx + tw;
  }
  return out;
}

std::vector<uint8_t> plot_curves(const std::vector<PlotSeries>& series, const PlotOptions& o) {
  if (o.width < 160 || o.height < 120)
    throw std::invalid_argument("plot_curves: image must be at least 160 x 120 (got " + std::to_string(o.width) +
                                " x " + std::to_string(o.height) + ")");
  const int w = o.width, h = o.height;
  Axis ax{o.log_x, 0, 1, o.log_x ? 2.0 : 10.0}, ay{o.log_y, 0, 1, 10.0};
  auto usable = [&](double x, double y) {
    return std::isfinite(x) && std::isfinite(y) && (!o.log_x || x > 0) && (!o.log_y || y > 0);
  };
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const PlotSeries& s : series) {
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("plot_curves: series '" + s.label + "' has " + std::to_string(s.x.size()) +
                                  " x values and " + std::to_string(s.y.size()) + " y values");
    for (size_t i = 0; i < s.x.size(); ++i)
      if (usable(s.x[i], s.y[i])) {
        xmin = std::min(xmin, s.x[i]);
        xmax = std::max(xmax, s.x[i]);
        ymin = std::min(ymin, s.y[i]);
        ymax = std::max(ymax, s.y[i]);
      }
  }
  if (!(xmin <= xmax)) throw std::invalid_argument("plot_curves: no drawable point");
  if (o.log_x) {
    ax.lo = std::pow(2.0, std::floor(std::log2(xmin)));
    ax.hi = std::pow(2.0, std::ceil(std::log2(xmax)));
  } else {
    ax.lo = xmin;
    ax.hi = xmax;
  }
  if (o.log_y) {
    ay.lo = std::pow(10.0, std::floor(std::log10(ymin) * 3.0) / 3.0);  // a third of a decade of slack
    ay.hi = std::pow(10.0, std::ceil(std::log10(ymax) * 3.0) / 3.0);
  } else {
    ay.lo = std::min(0.0, ymin);
    double s = nice_step(ymax - ay.lo, 5);
    ay.hi = std::ceil(ymax / s) * s;
  }
  if (std::isfinite(o.x_min)) ax.lo = o.x_min;
  if (std::isfinite(o.x_max)) ax.hi = o.x_max;
  if (std::isfinite(o.y_min)) ay.lo = o.y_min;
  if (std::isfinite(o.y_max)) ay.hi = o.y_max;
  if (!(ax.hi > ax.lo)) ax.hi = ax.log ? ax.lo * 2 : ax.lo + 1;
  if (!(ay.hi > ay.lo)) ay.hi = ay.log ? ay.lo * 10 : ay.lo + 1;

  const Rgba8 white{255, 255, 255, 255}, black{0, 0, 0, 255}, grid{225, 225, 225, 255};
  std::vector<uint8_t> img(size_t(w) * h * 4);
  fill_rect(img, w, h, 0, 0, w, h, white);
  const int s = w >= 800 ? 2 : 1;
  // Plot area: room for the y tick labels on the left, the x labels below.
  const int left = 18 * s + 8 * 6 * s, right = w - 12 * s, top = (o.title.empty() ? 10 : 24) * s,
            bottom = h - 34 * s;
  auto px = [&](double x) { return left + ax.map(x) * (right - left); };
  auto py = [&](double y) { return bottom - ay.map(y) * (bottom - top); };

  // Grid lines, ticks and labels.
  for (double t : ticks(ax)) {
    int x = int(std::lround(px(t)));
    fill_rect(img, w, h, x, top, x + 1, bottom, grid);
    fill_rect(img, w, h, x, bottom, x + s, bottom + 4 * s, black);
    std::string l = number(t);
    draw_text(img, w, h, float(x - text_width(l) * s / 2), float(bottom + 6 * s), l, s, black);
  }
  for (double t : ticks(ay)) {
    int y = int(std::lround(py(t)));
    fill_rect(img, w, h, left, y, right, y + 1, grid);
    fill_rect(img, w, h, left - 4 * s, y, left, y + s, black);
    std::string l = o.y_percent ? percent(t) : number(t);
    draw_text(img, w, h, float(left - 6 * s - text_width(l) * s), float(y - 3 * s), l, s, black);
  }
  // Frame.
  fill_rect(img, w, h, left, top, right + 1, top + 1, black);
  fill_rect(img, w, h, left, bottom, right + 1, bottom + 1, black);
  fill_rect(img, w, h, left, top, left + 1, bottom + 1, black);
  fill_rect(img, w, h, right, top, right + 1, bottom + 1, black);
  // Labels: x centred under the axis, y written horizontally above the
  // tick labels (stb_easy_font has no rotation), title centred on top.
  draw_text(img, w, h, float((left + right) / 2 - text_width(o.x_label) * s / 2), float(h - 14 * s), o.x_label, s,
            black);
  draw_text(img, w, h, float(4 * s), float(top - 10 * s >= 0 ? top - 10 * s : 0), o.y_label, s, black);
  if (!o.title.empty())
    draw_text(img, w, h, float(w / 2 - text_width(o.title) * s / 2), float(3 * s), o.title, s, black);

  // Curves, clipped to the plot area by drawing only inside it.
  std::vector<uint8_t> layer = img;
  for (const PlotSeries& sr : series) {
    int phase = 0;
    bool have = false;
    double lx = 0, ly = 0;
    for (size_t i = 0; i < sr.x.size(); ++i) {
      if (!usable(sr.x[i], sr.y[i])) {
        have = false;
        continue;
      }
      double x = px(sr.x[i]), y = py(sr.y[i]);
      if (have) draw_line(layer, w, h, lx, ly, x, y, sr.color, 2 * s, sr.dashed, phase);
      if (sr.markers)
        fill_rect(layer, w, h, int(x) - 2 * s, int(y) - 2 * s, int(x) + 3 * s, int(y) + 3 * s, sr.color);
      lx = x;
      ly = y;
      have = true;
    }
  }
  for (int y = top + 1; y < bottom; ++y)
    std::copy_n(layer.begin() + (size_t(y) * w + left + 1) * 4, size_t(right - left - 1) * 4,
                img.begin() + (size_t(y) * w + left + 1) * 4);

  // Legend box in the top-right corner of the plot area.
  int lw = 0;
  for (const PlotSeries& sr : series) lw = std::max(lw, text_width(sr.label));
  const int row = 11 * s, box_w = (lw + 30) * s, box_h = int(series.size()) * row + 6 * s;
  const int bx = right - box_w - 6 * s, by = top + 6 * s;
  fill_rect(img, w, h, bx, by, bx + box_w, by + box_h, white);
  fill_rect(img, w, h, bx, by, bx + box_w, by + 1, black);
  fill_rect(img, w, h, bx, by + box_h - 1, bx + box_w, by + box_h, black);
  fill_rect(img, w, h, bx, by, bx + 1, by + box_h, black);
  fill_rect(img, w, h, bx + box_w - 1, by, bx + box_w, by + box_h, black);
  for (size_t i = 0; i < series.size(); ++i) {
    int y = by + 4 * s + int(i) * row;
    int phase = 0;
    draw_line(img, w, h, bx + 4 * s, y + 4 * s, bx + 20 * s, y + 4 * s, series[i].color, 2 * s, series[i].dashed,
              phase);
    draw_text(img, w, h, float(bx + 24 * s), float(y), series[i].label, s, black);
  }
  return img;
}

}  // namespace eval
