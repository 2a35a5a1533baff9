// The viewer (client/viewer.hpp) under Xvfb against the real ssdfd.
#include "client_fixture.hpp"

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

// The viewer under Xvfb (docs/architecture.md §8): start, show frames, screenshot, quit.
// With --flat the screenshot must be the server's colour image (legend
// included) pixel for pixel: the blit is 1:1 with rows flipped exactly once.
// Shaded (the default, client/shade.hpp): the legend rows and the background
// are unchanged, every surface pixel is the colour times a Lambert factor in
// [ambient, 1], and the shapes show (many pixels darker than the flat map).
TEST(Viewer, ScriptedFramesUnderXvfbShowTheImageAndLegend) {
  if (std::system("command -v xvfb-run >/dev/null 2>&1") != 0) GTEST_SKIP() << "xvfb-run not installed (Debian xvfb)";
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const fs::path cam = camera_file(96);
  const fs::path shot = work_dir() / "viewer_shot.png", shaded_shot = work_dir() / "viewer_shaded.png",
                 ref = work_dir() / "viewer_ref";
  CmdResult r = sh("xvfb-run -a " + cli(s) + " viewer --flat --camera " + cam.string() +
                   " --radius 0.5 --threshold 400 --show-frames 3 --screenshot " + shot.string());
  ASSERT_EQ(r.code, 0) << r.err;
  r = sh("xvfb-run -a " + cli(s) + " viewer --camera " + cam.string() +
         " --radius 0.5 --threshold 400 --show-frames 3 --screenshot " + shaded_shot.string());
  ASSERT_EQ(r.code, 0) << r.err;
  r = sh(cli(s) + " render --no-clearance --camera " + cam.string() + " --radius 0.5 --threshold 400 --out " + ref.string());
  ASSERT_EQ(r.code, 0) << r.err;
  auto load = [](const fs::path& p, int& w, int& h) {
    int n = 0;
    uint8_t* px = stbi_load(p.c_str(), &w, &h, &n, 4);
    std::vector<uint8_t> v;
    if (px) v.assign(px, px + size_t(w) * size_t(h) * 4);
    stbi_image_free(px);
    return v;
  };
  int sw = 0, sh_ = 0, rw = 0, rh = 0;
  const auto a = load(shot, sw, sh_), b = load(ref / "color.png", rw, rh);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(sw, rw);
  ASSERT_EQ(sh_, rh);
  EXPECT_GT(rh, 96);  // legend rows below the 96-row image
  EXPECT_TRUE(a == b) << "screenshot differs from the server's color.png";
  // Not blank: the image part and the legend part each have several colours.
  auto colours = [&](int y0, int y1) {
    std::set<uint32_t> c;
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < sw; ++x) {
        uint32_t v;
        std::memcpy(&v, &a[(size_t(y) * sw + x) * 4], 4);
        c.insert(v);
      }
    return c.size();
  };
  EXPECT_GE(colours(0, 96), 3u);
  EXPECT_GE(colours(96, sh_), 3u);

  int qw = 0, qh = 0;
  const auto q = load(shaded_shot, qw, qh);
  ASSERT_EQ(qw, rw);
  ASSERT_EQ(qh, rh);
  const size_t image_bytes = size_t(rw) * 96 * 4;
  EXPECT_TRUE(std::equal(q.begin() + std::ptrdiff_t(image_bytes), q.end(), b.begin() + std::ptrdiff_t(image_bytes)))
      << "the legend rows changed";
  size_t darker = 0;
  for (size_t i = 0; i < image_bytes; i += 4)
    for (int c = 0; c < 3; ++c) {
      // Factor in [0.35, 1] (ShadeOptions::ambient), rounded to 8 bits.
      ASSERT_LE(int(q[i + c]), int(b[i + c]) + 1) << "pixel " << i / 4;
      ASSERT_GE(int(q[i + c]) + 1, int(0.35f * float(b[i + c]))) << "pixel " << i / 4;
      darker += c == 0 && int(q[i]) + 8 < int(b[i]);
    }
  EXPECT_GT(darker, size_t(rw) * 96 / 20) << "shading should darken faces turned from the light";
}

#endif  // SSDF_HAVE_SSDFD
