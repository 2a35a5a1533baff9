// ssdf-render: one distance image of a package, in-process, no server
// (docs/architecture.md §9). Exit codes: 0 success, 2 bad usage, 1 failed job with a
// one-line reason on stderr.
#include <vgr/package.hpp>
#include <vgr/render_outputs.hpp>
#include <vgr/scene_renderer.hpp>


#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ssdf-render — render a screen-space distance image of a scene package (no server)"};
  std::string scene, camera_path, kernel = "grid", abuffer = "auto", out = "out";
  int samples = 128, frames = 1, guard = 0, width = 0, height = 0;
  float radius = 1.0f, threshold_mm = 0.0f, cone_deg = 0.0f;
  std::vector<uint32_t> query, environment;
  bool quiet = false;
  app.add_option("--scene", scene, "Scene package directory")->required();
  app.add_option("--camera", camera_path, "Camera JSON (docs/architecture.md §2); default: SCENE/cameras/default.json");
  std::string truth_of = "distance";
  app.add_option("--kernel", kernel,
                 "random | halton | exact-image | grid | directed | xray | xray-back | groundtruth (Embree, "
                 "geometric exact)")
      ->capture_default_str()
      ->check(CLI::IsMember(
          {"random", "halton", "exact-image", "grid", "directed", "xray", "xray-back", "groundtruth"}));
  app.add_option("--truth-of", truth_of, "groundtruth: which quantity (distance | directed | xray | xray-back)")
      ->check(CLI::IsMember({"distance", "directed", "xray", "xray-back"}))
      ->capture_default_str();
  app.add_option("--samples", samples, "Samples per pixel per frame (random, halton; cone directions)")
      ->check(CLI::Range(1, 4096))->capture_default_str();
  app.add_option("--radius", radius, "Domain radius D in metres: distances >= D are clear")
      ->check(CLI::Range(1e-4f, 1e4f))->capture_default_str();
  app.add_option("--abuffer", abuffer, "A-buffer mode: auto (two-pass on llvmpipe, list on GPUs) | stencil | list | two-pass")
      ->check(CLI::IsMember({"auto", "stencil", "list", "two-pass"}))->capture_default_str();
  app.add_option("--frames", frames, "Refinement frames (min-combined)")->check(CLI::Range(1, 10000))->capture_default_str();
  app.add_option("--out", out, "Output directory")->capture_default_str();
  app.add_option("--guard-band", guard, "Extra pixels captured around the view (viewport-edge fix)")
      ->check(CLI::Range(0, 1024))->capture_default_str();
  app.add_option("--threshold", threshold_mm, "Safety threshold in mm: pixels below it are painted and counted")
      ->check(CLI::Range(0.0f, 1e7f));
  app.add_option("--query", query, "Query set: only these visible objects get distances");
  app.add_option("--environment", environment, "Environment set: distances only to these objects");
  app.add_option("--cone", cone_deg, "directed: cone half-angle in degrees (0 = along the normal)")
      ->check(CLI::Range(0.0f, 89.0f));
  app.add_option("--width", width, "Override the camera's width")->check(CLI::Range(1, 8192));
  app.add_option("--height", height, "Override the camera's height")->check(CLI::Range(1, 8192));
  // Streaming and scene state (docs/architecture.md §9, issue 5).
  double gpu_budget_mb = 2048.0, cache_budget_mb = 1024.0, time_s = 0.0, deadline_ms = 0.0;
  bool no_culling = false, progressive = false;
  app.add_option("--gpu-budget-mb", gpu_budget_mb, "GPU memory budget for uploaded chunks (MiB)")
      ->check(CLI::Range(1.0, 1048576.0))->capture_default_str();
  app.add_option("--cache-budget-mb", cache_budget_mb, "CPU cache budget for decoded chunks (MiB)")
      ->check(CLI::Range(0.0, 1048576.0))->capture_default_str();
  app.add_flag("--no-culling", no_culling, "Draw every chunk (the reference the culling must match)");
  app.add_option("--time", time_s, "Animation time in seconds (dynamic and deformable objects)")
      ->check(CLI::Range(-1e9, 1e9))->capture_default_str();
  app.add_flag("--progressive", progressive, "Accept an incomplete frame (flagged in stats.json) instead of waiting");
  app.add_option("--deadline-ms", deadline_ms, "Stop waiting for chunks after this long (0 = until complete)")
      ->check(CLI::Range(0.0, 1e9))->capture_default_str();
  bool no_subpixel = false;
  app.add_flag("--no-subpixel", no_subpixel,
               "exact-image, grid: no sub-pixel refinement (the pure image-space minimum of the A-buffer samples)");
  std::string subpixel_source = "auto";
  app.add_option("--subpixel-source", subpixel_source,
                 "exact-image, grid: refine to the true triangles (+4 B per fragment, +36 B per drawn triangle) or "
                 "to the fragment mesh; auto = triangles where the driver can")
      ->check(CLI::IsMember({"auto", "triangles", "mesh"}))->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "No progress lines on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  try {
    auto t0 = std::chrono::steady_clock::now();
    vgr::Package package = vgr::Package::open(scene);
    if (camera_path.empty()) camera_path = (fs::path(scene) / "cameras" / "default.json").string();
    ssdf::Camera camera = ssdf::camera_from_json(read_text(camera_path));
    if (width) camera.width = width;
    if (height) camera.height = height;

    vgr::RenderRequest req;
    req.camera = camera;
    req.groundtruth = kernel == "groundtruth";
    req.params.kernel = req.groundtruth ? (truth_of == "distance" ? ssdf::KernelType::ExactImage
                                                                   : ssdf::kernel_from_string(truth_of))
                                        : ssdf::kernel_from_string(kernel);
    req.params.samples = samples;
    req.params.radius_m = radius;
    req.params.query_set = query;
    req.params.environment_set = environment;
    req.params.threshold_m = threshold_mm * 1e-3f;
    req.params.subpixel = !no_subpixel;
    req.params.subpixel_source = subpixel_source == "triangles" ? ssdf::KernelParams::SubpixelSource::Triangles
                                 : subpixel_source == "mesh"    ? ssdf::KernelParams::SubpixelSource::FragmentMesh
                                                                : ssdf::KernelParams::SubpixelSource::Auto;
    req.params.directed_cone = cone_deg > 0.0f;
    if (cone_deg > 0.0f) req.params.cone_half_angle_deg = cone_deg;
    if (abuffer != "auto") req.abuffer = ssdf::abuffer_mode_from_string(abuffer);
    req.frames = frames;
    req.guard_px = guard;
    req.culling = !no_culling;
    req.time = time_s;
    req.progressive = progressive;
    req.deadline_ms = deadline_ms;
    vgr::SceneRendererOptions options;
    options.gpu_budget_bytes = uint64_t(gpu_budget_mb * 1048576.0);
    options.cache_budget_bytes = uint64_t(cache_budget_mb * 1048576.0);

    ssdf::GlContext context;
    if (!quiet) std::fprintf(stderr, "ssdf-render: %s (%s, EGL %s)\n", context.renderer().c_str(),
                             context.version().c_str(), context.platform().c_str());
    vgr::SceneRenderer renderer(package, context, options, [&](uint32_t done, uint32_t total) {
      if (!quiet && (done == total || done % 64 == 0))
        std::fprintf(stderr, "ssdf-render: uploaded %u/%u chunks\n", done, total);
    });
    vgr::RenderResult r = renderer.render(req);

    vgr::write_render_outputs(out, r);
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, kernel %s, %.2f s)\n",
                out.c_str(), r.width, r.height, kernel.c_str(), s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ssdf-render: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
