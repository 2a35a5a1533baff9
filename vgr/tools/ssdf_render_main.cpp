// ssdf-render: one distance image of a package, in-process, no server
// (docs/architecture.md §9). Exit codes: 0 success, 2 bad usage, 1 failed job with a
// one-line reason on stderr.
#include <vgr/format/package.hpp>
#include <vgr/format/render_options.hpp>
#include <vgr/memory_budget.hpp>
#include <vgr/render_outputs.hpp>
#include <vgr/scene_renderer.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <optional>

namespace fs = std::filesystem;


int main(int argc, char** argv) {
  CLI::App app{"ssdf-render — render a screen-space distance image of a scene package (no server)"};
  std::string scene;
  vgr::RenderOptions o;
  bool quiet = false;
  app.add_option("--scene", scene, "Scene package directory")->required();
  vgr::add_render_options(app, o, vgr::kInProcessRenderLimits, /*with_camera=*/true,
                          {.camera_default = "SCENE/cameras/default.json",
                           .abuffer_auto = "two-pass on llvmpipe, list on GPUs",
                           .threshold_also = ""});
  std::string truth_of = "distance";
  app.add_option("--truth-of", truth_of, "groundtruth: which quantity (distance | directed | xray | xray-back)")
      ->check(CLI::IsMember({"distance", "directed", "xray", "xray-back"}))
      ->capture_default_str();
  // Streaming and scene state (docs/architecture.md §9).
  // Budgets: shares of this machine's memory unless set (vgr/memory_budget.hpp).
  const vgr::DefaultBudgets budgets = vgr::default_budgets(vgr::probe_memory_limit());
  std::optional<double> gpu_budget_mb, cache_budget_mb;
  double time_s = 0.0;
  bool no_culling = false;
  app.add_option("--gpu-budget-mb", gpu_budget_mb,
                 "GPU memory budget for uploaded chunks (MiB); default " + vgr::format_bytes(budgets.gpu.bytes) + ": " +
                     budgets.gpu.source + "; 1/2 of the GPU's memory, at most 2 GiB, where the GL driver reports it")
      ->check(CLI::Range(1.0, 1048576.0));
  app.add_option("--cache-budget-mb", cache_budget_mb,
                 "CPU cache budget for decoded chunks (MiB); default " + vgr::format_bytes(budgets.chunk_cache.bytes) +
                     ": " + budgets.chunk_cache.source)
      ->check(CLI::Range(0.0, 1048576.0));
  app.add_flag("--no-culling", no_culling, "Draw every chunk (the reference the culling must match)");
  app.add_option("--time", time_s, "Animation time in seconds (dynamic and deformable objects)")
      ->check(CLI::Range(-1e9, 1e9))->capture_default_str();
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
    if (o.camera_path.empty()) o.camera_path = (fs::path(scene) / "cameras" / "default.json").string();
    ssdf::Camera camera = ssdf::camera_from_json(vgr::read_text_file(o.camera_path));
    if (o.width) camera.width = o.width;
    if (o.height) camera.height = o.height;

    vgr::RenderRequest req;
    req.camera = camera;
    req.groundtruth = o.kernel == "groundtruth";
    req.params.kernel = req.groundtruth ? (truth_of == "distance" ? ssdf::KernelType::ExactImage
                                                                   : ssdf::kernel_from_string(truth_of))
                                        : ssdf::kernel_from_string(o.kernel);
    req.params.samples = o.samples;
    req.params.radius_m = o.radius_m;
    req.params.query_set = o.query;
    req.params.environment_set = o.environment;
    req.params.threshold_m = o.threshold_mm * 1e-3f;
    req.params.subpixel = !o.no_subpixel;
    req.params.subpixel_source = subpixel_source == "triangles" ? ssdf::KernelParams::SubpixelSource::Triangles
                                 : subpixel_source == "mesh"    ? ssdf::KernelParams::SubpixelSource::FragmentMesh
                                                                : ssdf::KernelParams::SubpixelSource::Auto;
    req.params.directed_cone = o.cone_deg > 0.0f;
    if (o.cone_deg > 0.0f) req.params.cone_half_angle_deg = o.cone_deg;
    if (o.abuffer != "auto") req.abuffer = ssdf::abuffer_mode_from_string(o.abuffer);
    req.capture = vgr::capture_backend_from_string(o.capture.empty() ? "raster" : o.capture);
    req.frames = o.frames;
    req.guard_px = o.guard_px;
    req.culling = !no_culling;
    req.time = time_s;
    req.progressive = o.progressive;
    req.deadline_ms = o.deadline_ms;
    vgr::SceneRendererOptions options;
    ssdf::GlContext context;
    options.gpu_budget_bytes = gpu_budget_mb ? uint64_t(*gpu_budget_mb * 1048576.0)
                                             : vgr::default_gpu_budget(budgets.limit, vgr::query_gpu_memory()).bytes;
    options.cache_budget_bytes = cache_budget_mb ? uint64_t(*cache_budget_mb * 1048576.0) : budgets.chunk_cache.bytes;
    options.ray_bvh_budget_bytes = budgets.ray_bvh.bytes;

    if (!quiet) std::fprintf(stderr, "ssdf-render: %s (%s, EGL %s)\n", context.renderer().c_str(),
                             context.version().c_str(), context.platform().c_str());
    vgr::SceneRenderer renderer(package, context, options, [&](uint32_t done, uint32_t total) {
      if (!quiet && (done == total || done % 64 == 0))
        std::fprintf(stderr, "ssdf-render: uploaded %u/%u chunks\n", done, total);
    });
    vgr::RenderResult r = renderer.render(req);

    vgr::write_render_outputs(o.out, r);
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, kernel %s, %.2f s)\n",
                o.out.c_str(), r.width, r.height, o.kernel.c_str(), s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ssdf-render: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
