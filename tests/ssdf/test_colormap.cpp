// test_colormap.cpp — the CPU colour map and legend strip (ssdf/colormap.hpp;
// docs/architecture.md §4): the colour classes, colorize() and the legend.
#include <ssdf/colormap.hpp>
#include <ssdf/row_order.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <vector>

using namespace ssdf;

namespace {
constexpr float kInf = std::numeric_limits<float>::infinity();
}  // namespace

// Every colour class of a distance image: warning below the threshold, the
// ramp up to D, clear at and past D (and +inf), not-queried / background for
// NaN; colorize() paints each pixel as distance_color() without a surface.
TEST(Colormap, ColourMapClassesAndColorize) {
  const float radius = 0.8f, threshold = 0.1f;
  std::vector<float> dist;
  std::vector<bool> surface;
  for (int i = 0; i < 400; ++i) {
    const int k = i % 5;
    const float t = float(i) / 400.0f;
    dist.push_back(k == 0 ? t * threshold                                   // warning
                   : k == 1 ? threshold + t * (radius - threshold)          // ramp
                   : k == 2 ? (i % 2 ? kInf : radius * (1.0f + t))          // clear
                            : std::nanf(""));                               // no distance
    surface.push_back(k != 4);  // k == 3: surface not queried; k == 4: background
  }
  int warn = 0, clear = 0, ramp = 0, nq = 0, bg = 0;
  for (size_t i = 0; i < dist.size(); ++i) {
    Rgba8 want = distance_color(dist[i], radius, threshold, surface[i]);
    warn += want == kColorWarning;
    clear += want == kColorClear;
    nq += want == kColorNotQueried;
    bg += want == kColorBackground;
    ramp += std::isfinite(dist[i]) && dist[i] >= threshold && dist[i] < radius;
  }
  EXPECT_EQ(warn, 80);
  EXPECT_EQ(clear, 80);
  EXPECT_EQ(nq, 80);
  EXPECT_EQ(bg, 80);
  EXPECT_EQ(ramp, 80);
  std::vector<uint8_t> col = colorize(dist, radius, threshold);
  ASSERT_EQ(col.size(), dist.size() * 4);
  for (size_t i = 0; i < dist.size(); ++i) {
    Rgba8 want = distance_color(dist[i], radius, threshold, false);
    for (int c = 0; c < 4; ++c) EXPECT_EQ(col[i * 4 + c], (&want.r)[c]) << "pixel " << i << " d " << dist[i];
  }
  EXPECT_EQ(distance_color(0.0f, 1.0f, 0.0f), (Rgba8{255, 0, 0, 255}));
  EXPECT_EQ(distance_color(std::nextafter(1.0f, 0.0f), 1.0f, 0.0f), (Rgba8{0, 0, 255, 255}));
  EXPECT_EQ(distance_color(kInf, 1.0f, 0.0f), kColorClear);
  EXPECT_EQ(distance_color(std::nanf(""), 1.0f, 0.0f, false), kColorBackground);
}

TEST(Colormap, LegendStrip) {
  const int w = 420, h = 30;
  std::vector<uint8_t> img(size_t(w) * h * 4, 7);
  int out_h = 0;
  std::vector<uint8_t> out = add_legend(img, w, h, 2.0f, 0.5f, out_h);
  ASSERT_GT(out_h, h + 20);
  ASSERT_EQ(out.size(), size_t(w) * out_h * 4);
  EXPECT_TRUE(std::equal(img.begin(), img.end(), out.begin()));  // image untouched
  // The strip holds the ramp ends, the clear swatch, the warning colour and
  // white label pixels.
  auto count = [&](Rgba8 c) {
    int n = 0;
    for (size_t i = img.size(); i < out.size(); i += 4)
      n += out[i] == c.r && out[i + 1] == c.g && out[i + 2] == c.b;
    return n;
  };
  EXPECT_GT(count(kColorClear), 100);
  EXPECT_GT(count(kColorWarning), 100);
  EXPECT_GT(count(Rgba8{0, 0, 255, 255}), 10);
  EXPECT_GT(count(Rgba8{255, 255, 255, 255}), 50);
  EXPECT_THROW(add_legend(img, w, h + 1, 2.0f, 0.0f, out_h), std::invalid_argument);
  std::vector<uint8_t> small(16 * 8 * 4, 0);
  int small_h = 0;
  EXPECT_NO_THROW(add_legend(small, 16, 8, 1.0f, 0.0f, small_h));
  std::vector<uint8_t> f = out;
  flip_rows(f, w, out_h, 4);
  EXPECT_NE(f, out);
  flip_rows(f, w, out_h, 4);
  EXPECT_EQ(f, out);
}
