// test_determinism.cpp — the sampling kernels are deterministic: the same
// package, camera and KernelParams (frame included) give the same bits
//   * in another process (the test re-runs its own binary, /proc/self/exe,
//     filtered to a disabled helper test that writes the image to a file),
//   * after any history in the same renderer (other kernels, refinement
//     frames, another D, the stencil A-buffer) and in a second renderer,
//   * in both exact A-buffer modes: list mode links fragments in atomic
//     (thread-timing) order, two-pass in a fixed one; the minimum over a
//     pixel's fragments does not depend on the order (kernel_common.glsl:
//     ties go to the smaller id, then the point).
//   * with a guard band, the sampling kernels draw the same samples
//     (seeded by the camera pixel, kernel_sample.comp), so the band only
//     adds the samples that fall outside the image: the result is never
//     above the one without the band (up to a few pixels whose fragments
//     the larger raster viewport covers differently).
// Follows up a report of halton 64 errors differing between processes
// (52.4 vs 54.9 %) while grid was byte-identical (docs/eval/README.md,
// "Comparison with the paper's Table 1"). A different frame index must give
// different samples (the check can fail).
#include "ssdf/gl_test_context.hpp"

#include <data_tools/factory.hpp>
#include <ssdf/camera.hpp>
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <gtest/gtest.h>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;

namespace {

constexpr int kRes = 96;
constexpr float kRadius = 0.5f;  // the evaluation's factory D (docs/eval)

struct Image {
  std::vector<float> d;
  std::vector<uint32_t> id;
};

bool same_bits(const Image& a, const Image& b, size_t* differing = nullptr) {
  if (a.d.size() != b.d.size() || a.id.size() != b.id.size()) return false;
  size_t n = 0;
  for (size_t i = 0; i < a.d.size(); ++i) n += std::memcmp(&a.d[i], &b.d[i], 4) != 0 || a.id[i] != b.id[i];
  if (differing) *differing = n;
  return n == 0;
}

ssdf::Camera default_camera(const fs::path& scene) {
  std::ifstream in(scene / "cameras" / "default.json");
  std::stringstream ss;
  ss << in.rdbuf();
  ssdf::Camera c = ssdf::camera_from_json(ss.str());
  c.width = c.height = kRes;
  return c;
}

Image render(vgr::SceneRenderer& r, const ssdf::Camera& cam, ssdf::KernelType k, int samples,
             ssdf::ABufferMode mode = ssdf::ABufferMode::TwoPass, uint32_t frame = 0, float radius = kRadius,
             int frames = 1, int guard_px = 0) {
  vgr::RenderRequest req;
  req.guard_px = guard_px;
  req.camera = cam;
  req.params.kernel = k;
  req.params.samples = samples;
  req.params.radius_m = radius;
  req.params.frame = frame;
  req.abuffer = mode;
  req.frames = frames;
  vgr::RenderResult res = r.render(req);
  return {std::move(res.distance), std::move(res.nearest_id)};
}

// The small default factory (57 k triangles), generated once per process.
const fs::path& scene_dir() {
  static const fs::path dir = [] {
    const char* given = std::getenv("SSDF_DETERMINISM_SCENE");
    if (given) return fs::path(given);
    fs::path d = fs::temp_directory_path() / ("ssdf_test_determinism_" + std::to_string(::getpid()));
    fs::remove_all(d);
    data_tools::FactoryOptions o;
    o.target_triangles = 20000;
    o.seed = 1;
    data_tools::generate_factory(d, o);
    return d;
  }();
  return dir;
}

struct SceneCleanup {
  ~SceneCleanup() {
    if (!std::getenv("SSDF_DETERMINISM_SCENE")) {
      std::error_code ec;
      fs::remove_all(fs::temp_directory_path() / ("ssdf_test_determinism_" + std::to_string(::getpid())), ec);
    }
  }
} cleanup;

// Runs this binary again with only the helper test; it writes halton 64 to `out`.
Image render_in_child(const fs::path& out) {
  std::string exe = fs::read_symlink("/proc/self/exe").string();
  std::string filter = "--gtest_filter=Determinism.DISABLED_ChildWritesHalton";
  std::string also = "--gtest_also_run_disabled_tests";
  char* argv[] = {exe.data(), filter.data(), also.data(), nullptr};
  ::setenv("SSDF_DETERMINISM_SCENE", scene_dir().c_str(), 1);
  ::setenv("SSDF_DETERMINISM_OUT", out.c_str(), 1);
  pid_t pid = 0;
  const int rc = ::posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv, environ);
  ::unsetenv("SSDF_DETERMINISM_SCENE");
  ::unsetenv("SSDF_DETERMINISM_OUT");
  EXPECT_EQ(rc, 0) << "posix_spawn " << exe;
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child exit status " << status;
  Image img;
  std::ifstream in(out, std::ios::binary);
  const size_t n = size_t(kRes) * kRes;
  img.d.resize(n);
  img.id.resize(n);
  in.read(reinterpret_cast<char*>(img.d.data()), std::streamsize(n * 4));
  in.read(reinterpret_cast<char*>(img.id.data()), std::streamsize(n * 4));
  EXPECT_TRUE(bool(in)) << "child output " << out;
  return img;
}

}  // namespace

// The helper of SameBitsInAnotherProcess (disabled: runs only when spawned).
TEST(Determinism, DISABLED_ChildWritesHalton) {
  const char* out = std::getenv("SSDF_DETERMINISM_OUT");
  ASSERT_NE(out, nullptr);
  vgr::Package pkg = vgr::Package::open(scene_dir());
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  Image img = render(r, default_camera(scene_dir()), ssdf::KernelType::Halton, 64);
  std::ofstream f(out, std::ios::binary);
  f.write(reinterpret_cast<const char*>(img.d.data()), std::streamsize(img.d.size() * 4));
  f.write(reinterpret_cast<const char*>(img.id.data()), std::streamsize(img.id.size() * 4));
  ASSERT_TRUE(bool(f));
}

TEST(Determinism, HaltonAndRandomSameBitsAfterAnyHistoryAndInEveryExactMode) {
  vgr::Package pkg = vgr::Package::open(scene_dir());
  const ssdf::Camera cam = default_camera(scene_dir());
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  for (ssdf::KernelType k : {ssdf::KernelType::Halton, ssdf::KernelType::Random}) {
    SCOPED_TRACE(ssdf::to_string(k));
    const Image first = render(r, cam, k, 64);
    size_t finite = 0;
    for (float v : first.d) finite += std::isfinite(v);
    ASSERT_GT(finite, 500u);
    // History: other kernels, refinement frames, another D, the stencil mode.
    render(r, cam, ssdf::KernelType::Grid, 1);
    render(r, cam, ssdf::KernelType::Random, 32, ssdf::ABufferMode::TwoPass, 0, kRadius, 3);
    render(r, cam, ssdf::KernelType::Halton, 16, ssdf::ABufferMode::TwoPass, 0, 0.3f);
    render(r, cam, ssdf::KernelType::Halton, 64, ssdf::ABufferMode::StencilRouted);
    render(r, cam, ssdf::KernelType::XRay, 1);
    size_t diff = 0;
    EXPECT_TRUE(same_bits(render(r, cam, k, 64), first, &diff)) << diff << " pixels differ after history";
    EXPECT_TRUE(same_bits(render(r, cam, k, 64, ssdf::ABufferMode::LinkedList), first, &diff))
        << diff << " pixels differ in list mode";
    vgr::SceneRenderer second(pkg, ssdf_test::gl_context());
    EXPECT_TRUE(same_bits(render(second, cam, k, 64), first, &diff)) << diff << " pixels differ, second renderer";
    // The frame index seeds the samples: another frame must differ.
    same_bits(render(r, cam, k, 64, ssdf::ABufferMode::TwoPass, 1), first, &diff);
    EXPECT_GT(diff, 50u) << "frame 1 should draw other samples";
  }
}

TEST(Determinism, HaltonSameBitsInAnotherProcess) {
  vgr::Package pkg = vgr::Package::open(scene_dir());
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  const Image here = render(r, default_camera(scene_dir()), ssdf::KernelType::Halton, 64);
  const fs::path out = scene_dir() / "child_halton.bin";
  const Image child = render_in_child(out);
  size_t diff = 0;
  EXPECT_TRUE(same_bits(child, here, &diff)) << diff << " pixels differ between processes";
}

// The RNG of random/halton is seeded by the camera pixel: a guard band only
// adds candidates (samples that fall outside the image now find fragments),
// so the guarded result is <= the unguarded one and equal on most pixels.
// Seeded by the buffer pixel (before the fix) every pixel drew other samples:
// measured at 400^2 on the default factory, 31 544 pixels above and the halton
// 64 mean error moved by ~3 points.
TEST(Determinism, GuardBandOnlyAddsSamples) {
  vgr::Package pkg = vgr::Package::open(scene_dir());
  const ssdf::Camera cam = default_camera(scene_dir());
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  for (ssdf::KernelType k : {ssdf::KernelType::Halton, ssdf::KernelType::Random}) {
    SCOPED_TRACE(ssdf::to_string(k));
    const Image plain = render(r, cam, k, 64);
    const Image guarded = render(r, cam, k, 64, ssdf::ABufferMode::TwoPass, 0, kRadius, 1, 8);
    ASSERT_EQ(plain.d.size(), guarded.d.size());
    size_t above = 0, equal = 0, finite = 0;
    for (size_t i = 0; i < plain.d.size(); ++i) {
      if (std::isnan(plain.d[i]) || std::isnan(guarded.d[i])) continue;
      const float a = plain.d[i], b = guarded.d[i];
      finite += std::isfinite(a) || std::isfinite(b);
      equal += a == b;
      above += b > a * (1.0f + 1e-5f) + 1e-6f;
    }
    ASSERT_GT(finite, 500u);
    EXPECT_LE(above, plain.d.size() / 500) << "pixels where the guard band made the result worse";
    EXPECT_GE(equal, finite / 2) << "most pixels draw the same samples";
  }
}
