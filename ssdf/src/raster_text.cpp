// raster_text.cpp — see raster_text.hpp.
#include <ssdf/raster_text.hpp>

#include <algorithm>
#include <cmath>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb/stb_easy_font.h>
#pragma GCC diagnostic pop

namespace ssdf::detail {

void fill_rect(std::vector<uint8_t>& img, int w, int h, int x0, int y0, int x1, int y1, Rgba8 c) {
  x0 = std::max(x0, 0);
  y0 = std::max(y0, 0);
  x1 = std::min(x1, w);
  y1 = std::min(y1, h);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      uint8_t* p = &img[(size_t(y) * w + x) * 4];
      p[0] = c.r;
      p[1] = c.g;
      p[2] = c.b;
      p[3] = c.a;
    }
}

void draw_text(std::vector<uint8_t>& img, int w, int h, float x, float y, const std::string& text, int scale,
               Rgba8 c) {
  // stb_easy_font emits 4 vertices of 16 bytes per quad; ~270 quads per
  // 100 characters. A local buffer keeps this reentrant.
  std::vector<char> quads(std::max<size_t>(1024, text.size() * 64 * 12));
  std::string t = text;
  int n = stb_easy_font_print(0.0f, 0.0f, t.data(), nullptr, quads.data(), int(quads.size()));
  for (int q = 0; q < n; ++q) {
    const float* v0 = reinterpret_cast<const float*>(quads.data() + q * 64);
    const float* v2 = reinterpret_cast<const float*>(quads.data() + q * 64 + 32);
    int x0 = int(std::lround(x + v0[0] * scale)), y0 = int(std::lround(y + v0[1] * scale));
    int x1 = int(std::lround(x + v2[0] * scale)), y1 = int(std::lround(y + v2[1] * scale));
    fill_rect(img, w, h, std::min(x0, x1), std::min(y0, y1), std::max(x0, x1), std::max(y0, y1), c);
  }
}

int text_width(const std::string& text) {
  std::string t = text;
  return stb_easy_font_width(t.data());
}

}  // namespace ssdf::detail
