// ssdf/colormap.hpp — the distance colour map (docs/architecture.md §4) on the CPU, and
// the legend strip added to colour images before they are written.
//
// The map (the only one: every colour output is coloured here, on the CPU):
//   d in [0, D)        hue ramp red (0) -> yellow -> green -> cyan -> blue (D)
//                      (HSV hue 0..240 degrees, S = V = 1)
//   d < threshold      kColorWarning (magenta) when threshold > 0
//   d >= D or +inf     kColorClear (near white)
//   NaN, no surface    kColorBackground (grey)
//   NaN, surface       kColorNotQueried (dark grey): the visible object is
//                      not in the query set
#pragma once

#include <cstdint>
#include <vector>

namespace ssdf {

struct Rgba8 {
  uint8_t r = 0, g = 0, b = 0, a = 255;
  bool operator==(const Rgba8&) const = default;
};

inline constexpr Rgba8 kColorBackground{128, 128, 128, 255};
inline constexpr Rgba8 kColorNotQueried{64, 64, 64, 255};
inline constexpr Rgba8 kColorClear{235, 235, 235, 255};
inline constexpr Rgba8 kColorWarning{255, 0, 255, 255};

// Colour of one distance d (metres) for domain radius D (metres) and safety
// threshold (metres, 0 = off). has_surface only matters for NaN.
Rgba8 distance_color(float d, float radius_m, float threshold_m, bool has_surface = true);

// Colourises a whole distance image (w*h floats, any row order: the output
// keeps it), RGBA8. NaN pixels get the background colour.
std::vector<uint8_t> colorize(const std::vector<float>& distance, float radius_m, float threshold_m);

// Appends a legend strip below an RGBA8 image given top-down (row 0 = top,
// as written to PNG): the colour ramp from 0 to D with metre labels (0, D/4,
// D/2, 3D/4, D), a swatch of the clear colour labelled ">= D", and, if
// threshold_m > 0, the ramp below the threshold painted in the warning colour
// with the threshold's value. Text: stb_easy_font (drawn at 2x for images at
// least 400 px wide). Returns the w x out_h image (out_h = h + strip height).
// Throws std::invalid_argument if rgba.size() != w*h*4.
std::vector<uint8_t> add_legend(const std::vector<uint8_t>& rgba, int w, int h, float radius_m, float threshold_m,
                                int& out_h);

}  // namespace ssdf
