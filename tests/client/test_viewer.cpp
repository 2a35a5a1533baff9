// The viewer (client/viewer.hpp) under Xvfb against the real ssdfd.
#include "client_fixture.hpp"

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

// The viewer under Xvfb (docs/architecture.md §8): start, show frames, screenshot, quit.
// The screenshot must be the server's colour image (legend included) pixel
// for pixel: the blit is 1:1 with rows flipped exactly once.
TEST(Viewer, ScriptedFramesUnderXvfbShowTheImageAndLegend) {
  if (std::system("command -v xvfb-run >/dev/null 2>&1") != 0) GTEST_SKIP() << "xvfb-run not installed (Debian xvfb)";
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const fs::path cam = camera_file(96);
  const fs::path shot = work_dir() / "viewer_shot.png", ref = work_dir() / "viewer_ref";
  CmdResult r = sh("xvfb-run -a " + cli(s) + " viewer --camera " + cam.string() +
                   " --radius 0.5 --threshold 400 --show-frames 3 --screenshot " + shot.string());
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
}

#endif  // SSDF_HAVE_SSDFD
