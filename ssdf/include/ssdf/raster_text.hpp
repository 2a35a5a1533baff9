// ssdf/raster_text.hpp — the tiny CPU rasteriser of the colour-map legend
// (colormap.cpp): filled rectangles and stb_easy_font text into RGBA8 images,
// row 0 = top. Public so that the accuracy evaluation's plots
// (bench/eval/plot.cpp) draw text exactly as the legend does.
#pragma once

#include <ssdf/colormap.hpp>

#include <string>
#include <vector>

namespace ssdf::detail {

// Fills [x0, x1) x [y0, y1), clipped to the w x h image.
void fill_rect(std::vector<uint8_t>& img, int w, int h, int x0, int y0, int x1, int y1, Rgba8 c);

// Draws text with its top-left corner at (x, y); stb_easy_font glyph quads
// (about 5 x 7 px per glyph, 8 px line) scaled by `scale`, clipped.
void draw_text(std::vector<uint8_t>& img, int w, int h, float x, float y, const std::string& text, int scale,
               Rgba8 c);

// Width of text at scale 1 in pixels (stb_easy_font_width).
int text_width(const std::string& text);

}  // namespace ssdf::detail
