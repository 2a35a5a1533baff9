// The command-line contract of ssdf-render (docs/architecture.md §9) end to end: a real
// generated package, the real binaries, the files they write.
#include <vgr/format/npy.hpp>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

const fs::path kBin = SSDF_BIN_DIR;

struct ProcessResult {
  int code;
  std::string err;
};

ProcessResult run(const std::string& args) {
  static int n = 0;
  fs::path err = fs::temp_directory_path() / ("ssdf_cli_err_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
  int status = std::system((args + " >/dev/null 2>" + err.string()).c_str());
  std::ifstream in(err);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  fs::remove(err);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text};
}

class RenderCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("ssdf_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    ProcessResult g = run((kBin / "ssdf-data").string() + " -q generate-factory --out " + (dir_ / "scene").string() +
                " --triangles 30000 --seed 3");
    ASSERT_EQ(g.code, 0) << g.err;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string render(const std::string& extra) {
    return (kBin / "ssdf-render").string() + " -q --scene " + (dir_ / "scene").string() + " --width 64 --height 48 " +
           extra;
  }
  static fs::path dir_;
};
fs::path RenderCli::dir_;

}  // namespace

TEST_F(RenderCli, WritesTheFourFilesWithTheContractedShapes) {
  fs::path out = dir_ / "grid";
  ProcessResult r = run(render("--kernel grid --radius 0.5 --threshold 50 --out " + out.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  vgr::npy::Array d = vgr::npy::read(out / "distance.npy");
  vgr::npy::Array n = vgr::npy::read(out / "nearest_id.npy");
  EXPECT_EQ(d.dtype, "<f4");
  EXPECT_EQ(n.dtype, "<u4");
  EXPECT_EQ(d.height, 48);
  EXPECT_EQ(d.width, 64);
  EXPECT_EQ(n.height, 48);
  EXPECT_TRUE(fs::file_size(out / "color.png") > 100);
  std::vector<float> dist = d.as_float();
  std::vector<uint32_t> ids = n.as_uint32();
  size_t finite = 0;
  for (size_t i = 0; i < dist.size(); ++i) {
    if (std::isfinite(dist[i])) {
      ++finite;
      EXPECT_GE(dist[i], 0.0f);
      EXPECT_LT(dist[i], 0.5f);
      EXPECT_NE(ids[i], 0u) << "a finite distance needs its nearest object";
    } else {
      EXPECT_EQ(ids[i], 0u);
    }
  }
  EXPECT_GT(finite, 0u) << "the default camera should see objects within 0.5 m of each other";

  std::ifstream in(out / "stats.json");
  nlohmann::json st = nlohmann::json::parse(in);
  EXPECT_EQ(st["complete"], true);
  EXPECT_EQ(st["kernel"], "grid");
  EXPECT_GT(st["abuffer"]["fragments"].get<uint64_t>(), 0u);
  for (const char* k : {"abuffer", "kernel", "total"}) EXPECT_TRUE(st["timings_ms"].contains(k)) << k;
  // The reported minimum is the image's minimum, and the threshold count
  // matches the image.
  float min_d = INFINITY;
  size_t under = 0;
  for (float v : dist)
    if (std::isfinite(v)) {
      min_d = std::min(min_d, v);
      under += v < 0.05f;
    }
  EXPECT_FLOAT_EQ(st["min_distance"]["m"].get<float>(), min_d);
  EXPECT_EQ(st["pixels_under_threshold"].get<size_t>(), under);
  int px = st["min_distance"]["pixel"][0], py = st["min_distance"]["pixel"][1];
  EXPECT_EQ(dist[size_t(py) * 64 + px], min_d) << "pixel (x, y) with row 0 = top";
  EXPECT_EQ(st["min_distance"]["objects"][1].get<uint32_t>(), ids[size_t(py) * 64 + px]);
}

TEST_F(RenderCli, GroundTruthAndGridAgreeWithinAFewPixelFootprints) {
  // grid without the sub-pixel refinement: the pure image-space minimum,
  // never below the truth; with it (the default): never above that, and
  // below the truth only by the concave-curvature allowance
  // (ssdf/shaders/kernel_subpixel.comp).
  fs::path a = dir_ / "g", b = dir_ / "t", c = dir_ / "s";
  ASSERT_EQ(run(render("--kernel grid --no-subpixel --radius 0.5 --out " + a.string())).code, 0);
  ASSERT_EQ(run(render("--kernel grid --radius 0.5 --out " + c.string())).code, 0);
  ProcessResult r = run(render("--kernel groundtruth --radius 0.5 --out " + b.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  std::vector<float> g = vgr::npy::read(a / "distance.npy").as_float();
  std::vector<float> t = vgr::npy::read(b / "distance.npy").as_float();
  std::vector<float> s = vgr::npy::read(c / "distance.npy").as_float();
  ASSERT_EQ(s.size(), g.size());
  // Pixel footprint at the camera's focus distance: the view-space size of
  // one pixel there, 2 z tan(fov/2) / H (H = 48 here).
  std::ifstream cam_in(dir_ / "scene" / "cameras" / "default.json");
  nlohmann::json cam = nlohmann::json::parse(cam_in);
  float z = 0;
  for (int k = 0; k < 3; ++k) z += std::pow(cam["target"][k].get<float>() - cam["position"][k].get<float>(), 2.0f);
  const float footprint = 2.0f * std::sqrt(z) * std::tan(cam["fov_y_deg"].get<float>() * float(M_PI) / 360.0f) / 48;
  size_t both = 0, close = 0;
  for (size_t i = 0; i < g.size(); ++i)
    if (std::isfinite(g[i]) && std::isfinite(t[i])) {
      ++both;
      // The truth is over the real triangles, so it is never larger than
      // the A-buffer's estimate by more than rounding (where both see the
      // same visible point); the estimate is typically within a pixel
      // footprint (the sampled surface points are pixel-centre samples).
      EXPECT_LE(t[i], g[i] + 1e-4f);
      close += g[i] - t[i] < 1.5f * footprint;
      EXPECT_LE(s[i], g[i]);
      EXPECT_LE(t[i], s[i] + 1e-4f + 0.25f * footprint);  // measured: 2.6 mm = 0.03 fp on one pixel
    }
  ASSERT_GT(both, 100u);
  EXPECT_GT(double(close) / both, 0.9) << "footprint " << footprint << " m";
}

TEST_F(RenderCli, BadUsageExitsTwoAndFailedJobsExitOneWithAReason) {
  EXPECT_EQ(run((kBin / "ssdf-render").string() + " --help").code, 0);
  EXPECT_EQ(run(render("--kernel nonsense")).code, 2);
  EXPECT_EQ(run(render("--radius -1")).code, 2);
  EXPECT_EQ(run((kBin / "ssdf-render").string() + " --kernel grid").code, 2);  // --scene missing

  ProcessResult missing = run((kBin / "ssdf-render").string() + " --scene " + (dir_ / "nope").string());
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("nope"), std::string::npos) << missing.err;

  fs::path cam = dir_ / "bad_camera.json";
  std::ofstream(cam) << R"({"position":[0,1,2],"target":[0,1,2],"fov_y_deg":60})";
  ProcessResult bad_cam = run(render("--camera " + cam.string() + " --out " + (dir_ / "x").string()));
  EXPECT_EQ(bad_cam.code, 1);
  EXPECT_NE(bad_cam.err.find("camera.target"), std::string::npos) << bad_cam.err;

  std::ofstream(cam) << R"({"position":[0,1,2],"target":[0,0,0],"fov_y_deg":NaN})";
  EXPECT_EQ(run(render("--camera " + cam.string())).code, 1);
}
