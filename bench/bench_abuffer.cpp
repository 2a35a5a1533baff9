// bench_abuffer — A-buffer capture cost per mode (docs/architecture.md §3, §8).
//
// Scenes: ~20k random triangles (depth complexity ~ 15 at the centre) and 16
// stacked full-view quads; buffers 200², 400², 800². Per cell: one warm-up
// capture, then the faster of `--reps` timed captures (glFinish-bounded, see
// ABufferStats). Prints one Markdown table; never asserts on time.
//
//   bench_abuffer [--reps N] [--sizes 200,400,800] [--modes stencil,list,two-pass]
#include <ssdf/abuffer.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  CLI::App app{"bench_abuffer — A-buffer capture cost per mode (docs/architecture.md §3, §8); prints one Markdown "
               "table, never asserts on time"};
  int reps = 2;
  std::vector<int> sizes = {200, 400, 800};
  std::vector<std::string> mode_names = {"stencil", "list", "two-pass"};
  app.add_option("--reps", reps, "Timed captures per cell after one warm-up; the fastest is kept (at least 1)")
      ->capture_default_str();
  app.add_option("--sizes", sizes, "Square buffer sizes, comma-separated")->delimiter(',')->capture_default_str();
  app.add_option("--modes", mode_names, "A-buffer modes, comma-separated")
      ->delimiter(',')
      ->check(CLI::IsMember({"stencil", "list", "two-pass"}))
      ->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  reps = std::max(1, reps);
  std::vector<ssdf::ABufferMode> modes;
  for (const std::string& m : mode_names) modes.push_back(ssdf::abuffer_mode_from_string(m));

  try {
    ssdf::GlContext context;
    std::printf("renderer: %s (%s, %s)\n", context.renderer().c_str(), context.version().c_str(),
                context.platform().c_str());

    // Random triangles: centres in a 4 x 4 x 4 m box around the target,
    // vertices within 0.25 m of the centre.
    std::mt19937 rng(1234);
    std::uniform_real_distribution<float> c(-2.0f, 2.0f), d(-0.25f, 0.25f);
    std::vector<float> pos;
    std::vector<uint32_t> idx;
    const int kTriangles = 20000;
    for (int t = 0; t < kTriangles; ++t) {
      float cx = c(rng), cy = c(rng), cz = c(rng);
      for (int v = 0; v < 3; ++v) {
        pos.insert(pos.end(), {cx + d(rng), cy + d(rng), cz + d(rng)});
        idx.push_back(uint32_t(idx.size()));
      }
    }
    ssdf::GpuMesh random_mesh(pos, idx);
    const float qp[] = {-20, -20, 0, 20, -20, 0, 20, 20, 0, -20, 20, 0};
    const uint32_t qi[] = {0, 1, 2, 0, 2, 3};
    ssdf::GpuMesh quad(qp, qi);

    struct Scene {
      const char* name;
      std::vector<ssdf::DrawItem> draws;
    };
    std::vector<Scene> scenes(2);
    scenes[0].name = "random 20k tris";
    // Four objects of 5k triangles would need four meshes; one object keeps
    // the draw count at one (the capture cost is per fragment).
    scenes[0].draws.push_back({&random_mesh, 1, glm::mat4(1.0f)});
    scenes[1].name = "16 stacked quads";
    for (int i = 0; i < 16; ++i)
      scenes[1].draws.push_back({&quad, uint32_t(1 + i), glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.1f * float(i)))});

    std::vector<std::unique_ptr<ssdf::ABuffer>> buffers;
    for (ssdf::ABufferMode m : modes) {
      ssdf::ABufferOptions o;
      o.mode = m;
      buffers.push_back(std::make_unique<ssdf::ABuffer>(context, o));
      if (m == ssdf::ABufferMode::StencilRouted) std::printf("%s\n", buffers.back()->self_test_report().c_str());
    }
    std::printf("\n| scene | buffer | mode | passes | fragments | max depth | visible ms | capture ms | ms/pass | "
                "M fragments/s | misrouted px |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const Scene& scene : scenes) {
      for (int size : sizes) {
        ssdf::Camera cam;
        cam.position = {0, 0, 5};
        cam.target = {0, 0, 0};
        cam.width = cam.height = size;
        cam.near = 0.1f;
        cam.far = 50.0f;
        ssdf::ViewParams view = ssdf::make_view(cam);
        for (size_t m = 0; m < modes.size(); ++m) {
          ssdf::ABuffer& ab = *buffers[m];
          ab.capture(view, scene.draws);  // warm-up: allocations, pool growth
          ssdf::ABufferStats best;
          for (int r = 0; r < reps; ++r) {
            ab.capture(view, scene.draws);
            if (r == 0 || ab.stats().capture_ms < best.capture_ms) best = ab.stats();
          }
          std::printf("| %s | %d² | %s | %d | %llu | %u | %.1f | %.1f | %.1f | %.1f | %llu |\n", scene.name, size,
                      ssdf::to_string(modes[m]), best.passes, (unsigned long long)best.fragments,
                      best.max_depth_complexity, best.visible_ms, best.capture_ms, best.ms_per_pass,
                      double(best.fragments) / (best.capture_ms * 1e3), (unsigned long long)best.misrouted_pixels);
          std::fflush(stdout);
        }
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_abuffer: %s\n", e.what());
    return 1;
  }
  return 0;
}
