// bench_capture — the ray-cast capture vs the rasterised A-buffer, and the
// out-of-core point queries (docs/architecture.md §11).
//
//   bench_capture --scene DIR [--scene DIR2 ...] [--size W H] [--frames N] [--kernel K]
//                 [--camera default|overview] [--point-queries N] [--whole-scene-truth]
//     For each scene, one renderer, the walk of bench_vgr (0.6 m per frame
//     from the package's camera, the view swinging) at W x H (200 x 200):
//     after one loading frame per backend, every frame rendered with
//     --capture raster and then rays (paired: the same load on both), grid
//     kernel, D = 0.5 m. Prints per-backend medians of the frame time, the
//     capture, the plan and the kernel, frames/s, and the rays/raster ratios.
//   --point-queries N: then, on a fresh renderer, N random points' first
//     point query (cold: builds the BVHs it needs), its time and the RSS
//     before and after; --whole-scene-truth also builds one Embree BVH over
//     the whole scene (what the point queries used before) and reports its
//     build time, the RSS it adds and whether the answers agree.
// Prints tables; asserts nothing (CONTRIBUTING.md).
#include "bench_cli.hpp"

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/stopwatch.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using ssdf::Clock;
using ssdf::ms_since;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

double rss_mb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return -1.0;
}

ssdf::Camera read_camera(const fs::path& p) {
  std::vector<uint8_t> b = vgr::read_file_bytes(p);
  return ssdf::camera_from_json(std::string(b.begin(), b.end()));
}

// bench_vgr's walk: 0.6 m per frame along +x, the view swinging slowly.
std::vector<ssdf::Camera> camera_path(const ssdf::Camera& base, int frames) {
  std::vector<ssdf::Camera> out;
  for (int f = 0; f < frames; ++f) {
    ssdf::Camera c = base;
    c.position += glm::vec3(0.6f * f, 0.0f, 0.0f);
    const float a = 0.25f * std::sin(0.4f * f);
    glm::vec3 d = base.target - base.position;
    d = glm::vec3(std::cos(a) * d.x - std::sin(a) * d.z, d.y, std::sin(a) * d.x + std::cos(a) * d.z);
    c.target = c.position + d;
    out.push_back(c);
  }
  return out;
}

struct Samples {
  std::vector<double> total, capture, plan, kernel, tris, fragments;
};

void add(Samples& s, const vgr::RenderResult& r, double wall_ms) {
  const nlohmann::json j = nlohmann::json::parse(r.stats_json);
  const nlohmann::json& t = j["timings_ms"];
  s.total.push_back(wall_ms);
  s.capture.push_back(t.value("abuffer", 0.0));
  s.plan.push_back(t.value("plan", 0.0));
  s.kernel.push_back(t.value("kernel", 0.0));
  s.tris.push_back(double(r.vgr.triangles_drawn));
  const nlohmann::json& c = j["capture"];
  s.fragments.push_back(c.contains("rays") ? c["rays"].value("fragments", 0.0)
                                           : j["abuffer"].value("fragments", 0.0));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_capture — ray-cast vs rasterised capture, out-of-core point queries"};
  std::vector<std::string> scenes;
  std::vector<int> size = {200, 200};
  int frames = 20, point_queries = 0;
  std::string kernel = "grid", camera = "default";
  bool whole_scene_truth = false;
  app.add_option("--scene", scenes, "scene package directories")->required();
  app.add_option("--size", size, "image width and height")->expected(2);
  app.add_option("--frames", frames, "frames of the walk")->check(CLI::Range(1, 10000));
  app.add_option("--kernel", kernel, "distance kernel")->capture_default_str();
  app.add_option("--camera", camera, "default | overview (cameras/<name>.json)")->capture_default_str();
  app.add_option("--point-queries", point_queries, "random points for the cold point-query measurement")
      ->check(CLI::Range(0, 10000000));
  app.add_flag("--whole-scene-truth", whole_scene_truth, "also build one Embree BVH over the whole scene");
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;

  ssdf::GlContext ctx;
  std::printf("renderer: %s, %u hardware threads\n", ctx.renderer().c_str(), std::thread::hardware_concurrency());
  for (const std::string& dir : scenes) {
    vgr::Package pkg = vgr::Package::open(dir);
    ssdf::Camera base = read_camera(fs::path(dir) / "cameras" / (camera + ".json"));
    base.width = size[0];
    base.height = size[1];
    const std::vector<ssdf::Camera> path = camera_path(base, frames);
    std::printf("\n== %s: %llu triangles, %zu chunks, %dx%d, kernel %s, camera %s, %d frames\n", dir.c_str(),
                (unsigned long long)pkg.manifest().triangles, pkg.manifest().chunks.size(), size[0], size[1],
                kernel.c_str(), camera.c_str(), frames);
    {
      vgr::SceneRenderer renderer(pkg, ctx);
      auto request = [&](const ssdf::Camera& c, vgr::CaptureBackend b) {
        vgr::RenderRequest r;
        r.camera = c;
        r.params.kernel = ssdf::kernel_from_string(kernel);
        r.params.radius_m = 0.5f;
        r.capture = b;
        return r;
      };
      // Loading frames (chunks decoded and uploaded; BVHs built).
      for (auto b : {vgr::CaptureBackend::Raster, vgr::CaptureBackend::Rays}) {
        auto t0 = Clock::now();
        vgr::RenderResult r = renderer.render(request(path[0], b));
        std::printf("loading frame, %-6s %9.1f ms (complete %d)\n", vgr::to_string(b), ms_since(t0), r.complete);
      }
      Samples raster, rays;
      size_t differing = 0, pixels = 0;
      for (const ssdf::Camera& c : path) {
        auto t0 = Clock::now();
        vgr::RenderResult a = renderer.render(request(c, vgr::CaptureBackend::Raster));
        add(raster, a, ms_since(t0));
        t0 = Clock::now();
        vgr::RenderResult b = renderer.render(request(c, vgr::CaptureBackend::Rays));
        add(rays, b, ms_since(t0));
        for (size_t p = 0; p < a.visible_id.size(); ++p) {
          pixels += a.visible_id[p] != 0;
          differing += a.visible_id[p] != b.visible_id[p];
        }
      }
      std::printf("%-8s %10s %8s %10s %9s %9s %12s %12s\n", "backend", "frame_ms", "fps", "capture_ms", "plan_ms",
                  "kernel_ms", "triangles", "fragments");
      for (auto [name, s] : {std::pair<const char*, Samples*>{"raster", &raster}, {"rays", &rays}})
        std::printf("%-8s %10.1f %8.2f %10.1f %9.1f %9.1f %12.0f %12.0f\n", name, median(s->total),
                    1000.0 / median(s->total), median(s->capture), median(s->plan), median(s->kernel),
                    median(s->tris), median(s->fragments));
      std::printf("ratio rays/raster: frame %.3f, capture %.3f (medians over %d paired frames); visible id "
                  "differs on %.3f %% of surface pixels\n",
                  median(rays.total) / median(raster.total), median(rays.capture) / median(raster.capture), frames,
                  pixels ? 100.0 * double(differing) / double(pixels) : 0.0);
    }
    if (point_queries > 0) {
      std::mt19937 rng(5);
      const vgr::Aabb& bb = pkg.manifest().bounds;
      std::uniform_real_distribution<float> ux(bb.min.x, bb.max.x), uy(bb.min.y, bb.max.y), uz(bb.min.z, bb.max.z);
      std::vector<glm::vec3> pts(static_cast<size_t>(point_queries));
      for (glm::vec3& p : pts) p = glm::vec3(ux(rng), uy(rng), uz(rng));
      std::vector<ssdf::PointQueryResult> got;
      {
        vgr::SceneRenderer renderer(pkg, ctx);
        const double before = rss_mb();
        auto t0 = Clock::now();
        got = renderer.point_query(pts, std::numeric_limits<float>::infinity(), 0, {}, 0.0, {});
        const double first = ms_since(t0);
        const double after = rss_mb();
        t0 = Clock::now();
        renderer.point_query(pts, std::numeric_limits<float>::infinity(), 0, {}, 0.0, {});
        const double second = ms_since(t0);
        std::printf("out-of-core point query, %d points: first %.1f ms, again %.1f ms; RSS %.0f -> %.0f MB "
                    "(budget %.0f MB)\n",
                    point_queries, first, second, before, after,
                    double(renderer.options().ray_bvh_budget_bytes) / 1048576.0);
      }
      if (whole_scene_truth) {
        const double before = rss_mb();
        auto t0 = Clock::now();
        vgr::SceneState state(pkg);
        state.update(0.0, {});
        ssdf::GroundTruthScene whole;
        const vgr::Manifest& m = pkg.manifest();
        for (uint32_t c = 0; c < m.chunks.size(); ++c) {
          if (state.chunk_is_deformable(c)) continue;
          vgr::ChunkMesh mesh = pkg.load_chunk(c);
          whole.add_mesh(m.chunks[c].object_id, mesh.positions, mesh.indices, state.transform(m.chunks[c].object_id));
        }
        for (const auto& d : state.deformables())
          whole.add_mesh(d.object_id, d.positions, d.model->indices(), state.transform(d.object_id));
        whole.commit();
        auto want = whole.query_points(pts);
        const double ms = ms_since(t0);
        size_t differ = 0;
        float worst = 0.0f;
        for (size_t i = 0; i < pts.size(); ++i) {
          const float diff = std::abs(got[i].distance - want[i].distance);
          differ += diff > 2e-5f + 2e-6f * want[i].distance;
          worst = std::max(worst, diff);
        }
        std::printf("whole-scene BVH: decode + build + query %.1f ms, RSS %.0f -> %.0f MB; distances differ beyond "
                    "float rounding on %zu of %zu points (largest difference %.2g m)\n",
                    ms, before, rss_mb(), differ, pts.size(), double(worst));
      }
    }
  }
  return 0;
}
