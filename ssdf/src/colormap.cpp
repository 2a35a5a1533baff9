// colormap.cpp — CPU colour map and legend strip (ssdf/colormap.hpp).
#include <ssdf/colormap.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include <ssdf/raster_text.hpp>

namespace ssdf {

namespace {

// HSV hue ramp with S = V = 1, hue = 240 t degrees, in 60-degree sextants.
Rgba8 ramp(float t) {
  float h = std::clamp(t, 0.0f, 1.0f) * 4.0f;
  float c[3] = {std::fabs(h - 3.0f) - 1.0f, 2.0f - std::fabs(h - 2.0f), 2.0f - std::fabs(h - 4.0f)};
  Rgba8 out;
  uint8_t* dst[3] = {&out.r, &out.g, &out.b};
  for (int i = 0; i < 3; ++i) *dst[i] = uint8_t(std::floor(std::clamp(c[i], 0.0f, 1.0f) * 255.0f + 0.5f));
  return out;
}

// Rectangles and text: the shared CPU rasteriser (raster_text.hpp, also used
// by plot.cpp).
using detail::draw_text;
using detail::fill_rect;
using detail::text_width;

std::string metres(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g m", double(v));
  return buf;
}

}  // namespace

Rgba8 distance_color(float d, float radius_m, float threshold_m, bool has_surface) {
  if (std::isnan(d)) return has_surface ? kColorNotQueried : kColorBackground;
  if (std::isinf(d) || d >= radius_m) return kColorClear;
  if (threshold_m > 0.0f && d < threshold_m) return kColorWarning;
  return ramp(d / radius_m);
}

std::vector<uint8_t> colorize(const std::vector<float>& distance, float radius_m, float threshold_m) {
  std::vector<uint8_t> out(distance.size() * 4);
  for (size_t i = 0; i < distance.size(); ++i) {
    Rgba8 c = distance_color(distance[i], radius_m, threshold_m, false);
    out[i * 4 + 0] = c.r;
    out[i * 4 + 1] = c.g;
    out[i * 4 + 2] = c.b;
    out[i * 4 + 3] = c.a;
  }
  return out;
}

std::vector<uint8_t> add_legend(const std::vector<uint8_t>& rgba, int w, int h, float radius_m, float threshold_m,
                                int& out_h) {
  if (w <= 0 || h < 0 || rgba.size() != size_t(w) * size_t(h) * 4)
    throw std::invalid_argument("add_legend: image is not w*h RGBA8 (" + std::to_string(rgba.size()) + " bytes for " +
                                std::to_string(w) + "x" + std::to_string(h) + ")");
  const int s = w >= 400 ? 2 : 1;  // text and bar scale
  const int pad = 4 * s, bar_h = 10 * s, text_h = 8 * s;
  const int strip = pad + bar_h + 2 * s + text_h + pad;
  out_h = h + strip;
  std::vector<uint8_t> out(size_t(w) * out_h * 4);
  std::copy(rgba.begin(), rgba.end(), out.begin());
  const Rgba8 bg{32, 32, 32, 255}, fg{255, 255, 255, 255};
  fill_rect(out, w, out_h, 0, h, w, out_h, bg);

  // Clear swatch on the right, the ramp filling the rest.
  const std::string clear_label = ">= " + metres(radius_m);
  const int swatch_w = std::max(12 * s, (text_width(clear_label) + 2) * s);
  const int bar_x0 = pad + 2 * s, bar_x1 = std::max(bar_x0 + 1, w - pad - swatch_w - 2 * pad);
  const int bar_y0 = h + pad, bar_y1 = bar_y0 + bar_h;
  for (int x = bar_x0; x < bar_x1; ++x) {
    float d = radius_m * float(x - bar_x0) / float(std::max(1, bar_x1 - bar_x0 - 1));
    if (x == bar_x1 - 1) d = std::nextafter(radius_m, 0.0f);  // the ramp ends just below D
    fill_rect(out, w, out_h, x, bar_y0, x + 1, bar_y1, distance_color(d, radius_m, threshold_m));
  }
  const int sw_x0 = w - pad - swatch_w;
  fill_rect(out, w, out_h, sw_x0, bar_y0, w - pad, bar_y1, kColorClear);
  const int label_y = bar_y1 + 2 * s;
  draw_text(out, w, out_h, float(sw_x0), float(label_y), clear_label, s, fg);

  // Ticks and metre labels at 0, D/4, D/2, 3D/4, D (skipped if they collide).
  int last_right = -1000;
  for (int i = 0; i <= 4; ++i) {
    float v = radius_m * float(i) / 4.0f;
    int x = bar_x0 + int(std::lround(float(bar_x1 - 1 - bar_x0) * float(i) / 4.0f));
    std::string label = i == 0 ? "0 m" : metres(v);
    int tw = text_width(label) * s;
    int lx = std::clamp(x - tw / 2, 0, std::max(0, bar_x1 - tw));
    fill_rect(out, w, out_h, x, bar_y1 - 3 * s, x + s, bar_y1, fg);
    if (lx < last_right + 3 * s) continue;
    draw_text(out, w, out_h, float(lx), float(label_y), label, s, fg);
    last_right = lx + tw;
  }
  if (threshold_m > 0.0f && threshold_m < radius_m) {
    int x = bar_x0 + int(std::lround(float(bar_x1 - 1 - bar_x0) * threshold_m / radius_m));
    fill_rect(out, w, out_h, x, bar_y0 - s, x + s, bar_y1, fg);
    std::string label = "< " + metres(threshold_m);
    draw_text(out, w, out_h, float(bar_x0), float(bar_y0 + s), label, s, Rgba8{0, 0, 0, 255});
  }
  return out;
}

}  // namespace ssdf
