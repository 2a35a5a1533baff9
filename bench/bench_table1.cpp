// bench_table1: the paper's Table 1 on this machine, with real packages.
//
// For each scene and A-buffer resolution: A-buffer ms (and per pass), kernel
// ms for random/halton at 64/128/256 samples with their mean relative error
// against the image-space exact result (the paper's "image-space ground
// truth"), exact-image, grid, xray and 1-vector (directed along the normal).
// One Markdown table per scene, all numbers from this run. The grid cell
// also names its build time (octree or binning; part of its total).
//
// The error reference is `grid`, which equals exact-image bit for bit (tested
// in tests/ssdf/test_kernels.cpp, and checked here wherever exact-image runs);
// exact-image costs ~resolution^4 and only runs up to --exact-max-res.
//
// usage: bench_table1 [--scene DIR [--camera CAM.json] [--radius D]]...
//                     [--res 200,400,800] [--exact-max-res 200]
//                     [--abuffer list|two-pass|stencil] [--capture raster|rays] [--ratio-only]
// --capture rays: the fragments by Embree ray casting (docs/architecture.md
// §12); the A-buffer column is then the ray capture (one "pass").
// --ratio-only: just grid and halton 128 (the issue-3 target ratio), for
// quick before/after measurements; the other cells print "-".
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct SceneArg {
  std::string dir, camera;
  float radius = 1.0f;
};

ssdf::Camera default_camera(const vgr::Manifest& m, const std::string& camera_file) {
  if (!camera_file.empty()) {
    std::ifstream in(camera_file);
    std::stringstream ss;
    ss << in.rdbuf();
    return ssdf::camera_from_json(ss.str());
  }
  // Diagonal view of the whole scene.
  ssdf::Camera c;
  glm::vec3 centre = m.bounds.center();
  float r = 0.5f * glm::length(m.bounds.extent());
  c.target = centre;
  c.position = centre + glm::normalize(glm::vec3(1.0f, 0.7f, 1.2f)) * (r * 1.8f);
  c.near = std::max(1e-3f, r * 0.01f);
  c.far = r * 10.0f;
  return c;
}

// Mean relative error of `a` against `ref` over pixels where ref is finite;
// a clear pixel there counts as D (saturated). The denominator is floored at
// D/1000 (as in eval_accuracy), or touching parts (ref ~ 1e-6 m) dominate.
double mean_rel_error(const std::vector<float>& a, const std::vector<float>& ref, float D) {
  double sum = 0;
  size_t n = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    if (!std::isfinite(ref[i])) continue;
    float v = std::isfinite(a[i]) ? a[i] : D;
    sum += std::abs(double(v) - ref[i]) / std::max(double(ref[i]), 1e-3 * double(D));
    ++n;
  }
  return n ? sum / n : 0.0;
}

// halton 128 / grid; grid's time includes the optional sub-pixel refinement
// (KernelParams::subpixel, exact-image and grid only), so the ratio without
// it — the A-buffer-exact kernel against the sampler — is given too.
std::string ratio_cell(double halton128, double grid_ms, double subpixel_ms) {
  char buf[96];
  if (!(grid_ms > 0)) return "-";
  if (subpixel_ms > 0 && grid_ms > subpixel_ms)
    std::snprintf(buf, sizeof buf, "%.2f× (%.2f× without sub-pixel)", halton128 / grid_ms,
                  halton128 / (grid_ms - subpixel_ms));
  else
    std::snprintf(buf, sizeof buf, "%.2f×", halton128 / grid_ms);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_table1 — the paper's Table 1 on real packages: A-buffer ms and kernel ms per scene and "
               "resolution, with each sampler's mean relative error against the image-space exact result; one "
               "Markdown table per scene. Every kernel cell is the median of --reps timed runs after one untimed "
               "run (llvmpipe compiles a shader at its first dispatch); with --ratio-only grid and halton 128 "
               "alternate run by run."};
  std::vector<SceneArg> scenes;
  std::vector<int> resolutions = {200, 400, 800};
  int exact_max_res = 200;
  bool ratio_only = false;
  int reps = 3;
  std::string mode_name;  // empty: ssdf::preferred_abuffer_mode (the renderer's default)
  // --camera and --radius belong to the --scene before them: their callbacks
  // run as each is parsed, in command-line order.
  app.add_option_function<std::string>(
         "--scene", [&](const std::string& dir) { scenes.push_back({dir, "", 1.0f}); },
         "Scene package directory (repeatable; each followed by its own --camera and --radius)")
      ->trigger_on_parse();
  app.add_option_function<std::string>(
         "--camera",
         [&](const std::string& file) {
           if (scenes.empty()) throw CLI::ValidationError("--camera", "must follow a --scene");
           scenes.back().camera = file;
         },
         "Camera JSON of the --scene before it (default: a diagonal view of the whole scene)")
      ->trigger_on_parse();
  app.add_option_function<float>(
         "--radius",
         [&](float d) {
           if (scenes.empty()) throw CLI::ValidationError("--radius", "must follow a --scene");
           scenes.back().radius = d;
         },
         "Domain radius D (m) of the --scene before it (default 1)")
      ->trigger_on_parse();
  app.add_option("--res", resolutions, "Resolutions, comma-separated")->delimiter(',')->capture_default_str();
  app.add_option("--abuffer", mode_name, "A-buffer mode (default: the renderer's preferred mode for the driver)")
      ->check(CLI::IsMember({"stencil", "list", "two-pass"}));
  app.add_option("--exact-max-res", exact_max_res, "Largest resolution exact-image runs at (it costs ~res^4)")
      ->capture_default_str();
  std::string capture_name = "raster";
  app.add_option("--capture", capture_name, "How fragments are captured: raster | rays")
      ->check(CLI::IsMember({"raster", "rays"}))
      ->capture_default_str();
  app.add_flag("--ratio-only", ratio_only, "Just grid and halton 128 (the target ratio); the other cells print \"-\"");
  app.add_option("--reps", reps, "Timed runs per kernel cell (median; at least 1)")->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  reps = std::max(1, reps);
  std::optional<ssdf::ABufferMode> mode;
  if (!mode_name.empty()) mode = ssdf::abuffer_mode_from_string(mode_name);
  if (scenes.empty()) {
    std::fprintf(stderr, "bench_table1: give at least one --scene\n");
    return 2;
  }

  ssdf::GlContext context;
  if (!mode) mode = ssdf::preferred_abuffer_mode(context);
  const vgr::CaptureBackend capture = vgr::capture_backend_from_string(capture_name);
  std::printf("# Table 1 on %s (%s), capture %s, A-buffer mode %s\n\n", context.renderer().c_str(),
              context.platform().c_str(), capture_name.c_str(), ssdf::to_string(*mode));
  for (const SceneArg& sa : scenes) {
    vgr::Package pkg = vgr::Package::open(sa.dir);
    ssdf::Camera base = default_camera(pkg.manifest(), sa.camera.empty() && std::ifstream(sa.dir + "/cameras/default.json")
                                                           ? sa.dir + "/cameras/default.json"
                                                           : sa.camera);
    vgr::SceneRenderer renderer(pkg, context);
    std::printf("## %s — %llu triangles, %zu objects, D = %.3g m\n\n", sa.dir.c_str(),
                (unsigned long long)pkg.manifest().triangles, pkg.manifest().objects.size(), sa.radius);
    std::printf("| res | A-buffer | fragments | exact-image | grid | random 64 | random 128 | random 256 | halton 64 | "
                "halton 128 | halton 256 | xray | 1 vector | grid vs halton128 |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (int res : resolutions) {
      ssdf::Camera cam = base;
      cam.width = cam.height = res;
      double build_ms = 0, subpixel_ms = 0;
      // One untimed render (the first dispatch of a program compiles it),
      // then the median of `reps` timed ones; the grid's build and sub-pixel
      // times are those of the median run.
      struct Rep {
        double kernel, abuffer, build, subpixel;
      };
      std::map<std::pair<int, int>, std::vector<Rep>> history;  // (kernel, samples) -> timed runs so far
      auto run = [&](ssdf::KernelType k, int samples, std::vector<float>* dist, double* abuf_ms, int* passes,
                     uint64_t* frags, int timed = -1) {
        if (timed < 0) timed = reps;
        vgr::RenderRequest req;
        req.camera = cam;
        req.params.kernel = k;
        req.params.samples = samples;
        req.params.radius_m = sa.radius;
        req.abuffer = mode;
        req.capture = capture;
        std::vector<Rep>& times = history[{int(k), samples}];
        if (times.empty() || (timed == 0 && (dist || passes || frags))) {
          vgr::RenderResult res = renderer.render(req);  // untimed: compiles on first use; the image
          nlohmann::json st = nlohmann::json::parse(res.stats_json);
          if (dist) *dist = std::move(res.distance);
          const bool rays = st["abuffer"].is_null();  // --capture rays: one ray pass
          if (passes) *passes = rays ? 1 : st["abuffer"]["passes"].get<int>();
          if (frags) *frags = rays ? st["capture"]["rays"]["fragments"].get<uint64_t>() : st["abuffer"]["fragments"].get<uint64_t>();
        }
        for (int r = 0; r < timed; ++r) {
          vgr::RenderResult res = renderer.render(req);
          nlohmann::json st = nlohmann::json::parse(res.stats_json);
          Rep t{st["timings_ms"]["kernel"].get<double>(), st["timings_ms"]["abuffer"].get<double>(), 0.0, 0.0};
          if (k == ssdf::KernelType::Grid) {
            t.build = st["timings_ms"]["build"].get<double>();
            const auto& sp = st["subpixel"];
            t.subpixel = sp.is_object() && sp.value("enabled", false) ? sp["ms"].get<double>() : 0.0;
          }
          times.push_back(t);
        }
        if (times.empty()) return 0.0;
        std::vector<Rep> sorted = times;
        std::sort(sorted.begin(), sorted.end(), [](const Rep& a, const Rep& b) { return a.kernel < b.kernel; });
        const Rep& med = sorted[sorted.size() / 2];
        if (abuf_ms) *abuf_ms = med.abuffer;
        if (k == ssdf::KernelType::Grid) {
          build_ms = med.build;
          subpixel_ms = med.subpixel;
        }
        return med.kernel;
      };
      std::vector<float> exact, grid, tmp;
      double abuf_ms = 0;
      int passes = 0;
      uint64_t frags = 0;
      double grid_ms = 0;
      if (ratio_only) {
        // Alternating single timed runs, so both kernels share the machine's
        // load over the same stretch of time; the medians are taken below.
        run(ssdf::KernelType::Grid, 1, &grid, &abuf_ms, &passes, &frags, 0);
        run(ssdf::KernelType::Halton, 128, nullptr, nullptr, nullptr, nullptr, 0);
        for (int r = 0; r < reps; ++r) {
          grid_ms = run(ssdf::KernelType::Grid, 1, nullptr, &abuf_ms, nullptr, nullptr, 1);
          run(ssdf::KernelType::Halton, 128, nullptr, nullptr, nullptr, nullptr, 1);
        }
      } else {
        grid_ms = run(ssdf::KernelType::Grid, 1, &grid, &abuf_ms, &passes, &frags);
      }
      std::string exact_cell = "not run (> --exact-max-res)", grid_note;
      if (res <= exact_max_res) {
        double exact_ms = run(ssdf::KernelType::ExactImage, 1, &exact, nullptr, nullptr, nullptr);
        size_t mismatch = 0;
        for (size_t i = 0; i < exact.size(); ++i)
          if (!(exact[i] == grid[i] || (std::isnan(exact[i]) && std::isnan(grid[i])))) ++mismatch;
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.1f ms", exact_ms);
        exact_cell = buf;
        grid_note = mismatch ? " (" + std::to_string(mismatch) + " px differ from exact-image)" : " (= exact-image)";
      }
      exact = grid;  // the image-space exact reference for the sampling errors
      std::printf("| %d² | %.1f ms (%d × %.1f) | %.2f M | %s | %.1f ms (build %.1f, sub-pixel %.1f)%s |", res,
                  abuf_ms, passes, passes ? abuf_ms / passes : 0.0, frags / 1e6, exact_cell.c_str(), grid_ms,
                  build_ms, subpixel_ms, grid_note.c_str());
      double halton128 = 0;
      for (ssdf::KernelType k : {ssdf::KernelType::Random, ssdf::KernelType::Halton})
        for (int s : {64, 128, 256}) {
          if (ratio_only && !(k == ssdf::KernelType::Halton && s == 128)) {
            std::printf(" - |");
            continue;
          }
          // --ratio-only: the alternating runs above are timed; this one only
          // reads the image (and reports their median).
          double ms = run(k, s, &tmp, nullptr, nullptr, nullptr, ratio_only ? 0 : reps);
          if (k == ssdf::KernelType::Halton && s == 128) halton128 = ms;
          std::printf(" %.1f ms & %.1f%% |", ms, 100.0 * mean_rel_error(tmp, exact, sa.radius));
        }
      if (ratio_only) {
        std::printf(" - | - | %s |\n", ratio_cell(halton128, grid_ms, subpixel_ms).c_str());
        std::fflush(stdout);
        continue;
      }
      double xray_ms = run(ssdf::KernelType::XRay, 1, nullptr, nullptr, nullptr, nullptr);
      double dir_ms = run(ssdf::KernelType::Directed, 1, nullptr, nullptr, nullptr, nullptr);
      std::printf(" %.1f ms | %.1f ms | %s |\n", xray_ms, dir_ms, ratio_cell(halton128, grid_ms, subpixel_ms).c_str());
      std::fflush(stdout);
    }
    std::printf("\n");
  }
  return 0;
}
