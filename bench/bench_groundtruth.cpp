// bench_groundtruth: Embree ground-truth cost on a package (issue 4).
//
//   bench_groundtruth PACKAGE [CAMERA.json] [--radius D] [--threads N]
//
// Loads every chunk of every object at rest (object transforms applied),
// builds the Embree scene, then renders one view per ground-truth mode and
// runs world-space point queries; if the package has a distance grid, samples
// it at the same points and reports the grid-vs-exact error. Prints a table;
// asserts nothing (CONTRIBUTING.md). Without a camera file: 400x400 from above one
// corner of the package bounds, looking at its centre.
#include <ssdf/stopwatch.hpp>
#include <ssdf/reference/distance_grid.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <vgr/format/package.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

namespace {
using ssdf::Clock;  // ssdf/stopwatch.hpp
using ssdf::ms_since;
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_groundtruth — Embree ground-truth cost on a package: BVH build, one view per ground-truth "
               "mode, point queries, the distance grid against the exact distance; prints a table"};
  std::string pkg_dir, cam_file;
  float D = 0.5f;
  int threads = 0;
  app.add_option("package", pkg_dir, "Scene package directory")->required();
  app.add_option("camera", cam_file, "Camera JSON (default: 400x400 from above one corner of the package bounds, "
                                     "looking at its centre)");
  app.add_option("--radius", D, "Domain radius D (m)")->capture_default_str();
  app.add_option("--threads", threads, "Embree threads (0 = all cores)")->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  try {
    auto t0 = Clock::now();
    vgr::Package pkg = vgr::Package::open(pkg_dir);
    const vgr::Manifest& m = pkg.manifest();
    ssdf::GroundTruthScene scene(threads);
    double decode_ms = 0.0;
    for (const vgr::ObjectInfo& o : m.objects)
      for (uint32_t ci : o.chunks) {
        auto td = Clock::now();
        vgr::ChunkMesh mesh = pkg.load_chunk(ci);
        decode_ms += ms_since(td);
        scene.add_mesh(o.id, mesh.positions, mesh.indices, o.transform);
      }
    double load_ms = ms_since(t0);
    auto tb = Clock::now();
    scene.commit();
    double build_ms = ms_since(tb);
    std::printf("package %s: %zu objects, %llu triangles in %zu meshes\n", pkg_dir.c_str(), m.objects.size(),
                (unsigned long long)scene.triangle_count(), scene.mesh_count());
    std::printf("load+decode+transform %.1f ms (decode %.1f ms), Embree BVH build %.1f ms\n", load_ms, decode_ms,
                build_ms);

    ssdf::Camera cam;
    if (!cam_file.empty()) {
      std::ifstream in(cam_file);
      std::stringstream ss;
      ss << in.rdbuf();
      cam = ssdf::camera_from_json(ss.str());
    } else {
      glm::vec3 c = m.bounds.center(), e = m.bounds.extent();
      cam.position = glm::vec3(m.bounds.min.x + 0.1f * e.x, m.bounds.max.y * 0.8f + 1.0f, m.bounds.min.z + 0.1f * e.z);
      cam.target = glm::vec3(c.x, 0.0f, c.z);
      cam.width = cam.height = 400;
      cam.fov_y_deg = 60.0f;
    }
    std::printf("camera %s, D = %.3f m\n", ssdf::camera_to_json(cam).c_str(), D);
    ssdf::ViewParams view = ssdf::make_view(cam);

    struct Mode { const char* name; ssdf::KernelType kernel; bool cone; };
    const Mode modes[] = {{"distance", ssdf::KernelType::Grid, false},
                          {"directed", ssdf::KernelType::Directed, false},
                          {"directed-cone16", ssdf::KernelType::Directed, true},
                          {"xray", ssdf::KernelType::XRay, false},
                          {"xray-back", ssdf::KernelType::XRayBack, false}};
    std::printf("\n| mode | ms (%dx%d) | surface px | finite px | min (m) |\n|---|---|---|---|---|\n", cam.width,
                cam.height);
    std::vector<glm::vec3> visible;
    for (const Mode& md : modes) {
      ssdf::KernelParams p;
      p.kernel = md.kernel;
      p.radius_m = D;
      p.directed_cone = md.cone;
      p.samples = 16;
      ssdf::GroundTruthImage img = scene.render(view, p, threads);
      size_t surf = 0, fin = 0;
      float mn = std::numeric_limits<float>::infinity();
      for (size_t i = 0; i < img.distance.size(); ++i) {
        surf += img.visible_id[i] != 0;
        if (std::isfinite(img.distance[i])) {
          ++fin;
          mn = std::min(mn, img.distance[i]);
        }
      }
      std::printf("| %s | %.1f | %zu | %zu | %.4f |\n", md.name, img.ms, surf, fin, mn);
      if (visible.empty()) {
        glm::mat4 inv = glm::inverse(view.view);
        for (int y = 0; y < img.height; ++y)
          for (int x = 0; x < img.width; ++x) {
            float z = img.visible_depth[size_t(y) * img.width + x];
            if (std::isfinite(z)) visible.push_back(glm::vec3(inv * glm::vec4(view.view_position(float(x), float(y), z), 1.0f)));
          }
      }
    }

    // World-space point queries: random points in the bounds, D-bounded and
    // unbounded.
    std::mt19937 rng(1);
    std::vector<glm::vec3> pts(200000);
    for (auto& q : pts)
      for (int a = 0; a < 3; ++a)
        q[a] = std::uniform_real_distribution<float>(m.bounds.min[a], m.bounds.max[a])(rng);
    auto tq = Clock::now();
    auto exact = scene.query_points(pts, D, 0, {}, threads);
    double q_ms = ms_since(tq);
    tq = Clock::now();
    auto unbounded = scene.query_points(pts, std::numeric_limits<float>::infinity(), 0, {}, threads);
    double qu_ms = ms_since(tq);
    std::printf("\npoint queries (Embree exact): %zu points, radius D %.1f ms (%.2f M/s), unbounded %.1f ms (%.2f M/s)\n",
                pts.size(), q_ms, pts.size() / q_ms * 1e-3, qu_ms, pts.size() / qu_ms * 1e-3);

    // Spot check on the real scene: the first points vs brute force over
    // every triangle (double-precision distances via ssdf's closest point).
    {
      std::vector<glm::vec3> tri;  // world vertices, 3 per triangle
      for (const vgr::ObjectInfo& o : m.objects)
        for (uint32_t ci : o.chunks) {
          vgr::ChunkMesh mesh = pkg.load_chunk(ci);
          for (uint32_t idx : mesh.indices)
            tri.push_back(glm::vec3(o.transform * glm::vec4(mesh.positions[3 * idx], mesh.positions[3 * idx + 1],
                                                            mesh.positions[3 * idx + 2], 1.0f)));
        }
      const size_t n = std::min<size_t>(200, pts.size());
      double worst = 0.0;
      for (size_t i = 0; i < n; ++i) {
        float best = std::numeric_limits<float>::infinity();
        for (size_t t = 0; t < tri.size(); t += 3)
          best = std::min(best, glm::length(pts[i] - ssdf::closest_point_on_triangle(pts[i], tri[t], tri[t + 1], tri[t + 2])));
        worst = std::max(worst, double(std::abs(best - unbounded[i].distance)));
      }
      std::printf("brute force check: %zu points x %zu triangles, max |embree - brute| = %.3g m\n", n, tri.size() / 3,
                  worst);
    }

    if (!m.distance_grid.empty()) {
      ssdf::DistanceGrid grid = ssdf::DistanceGrid::open(pkg.dir() / m.distance_grid);
      const auto& gi = grid.info();
      auto tg = Clock::now();
      std::vector<float> g = grid.sample(pts, threads);
      double g_ms = ms_since(tg);
      // Compare against exactly what was baked: static objects not excluded.
      std::vector<uint32_t> env;
      for (const vgr::ObjectInfo& o : m.objects)
        if (o.kind == vgr::ObjectKind::Static &&
            std::find(gi.excluded_objects.begin(), gi.excluded_objects.end(), o.id) == gi.excluded_objects.end())
          env.push_back(o.id);
      unbounded = scene.query_points(pts, std::numeric_limits<float>::infinity(), 0, env, threads);
      double worst = 0, sum = 0;
      size_t n = 0, false_clear = 0;
      for (size_t i = 0; i < pts.size(); ++i) {
        float e = unbounded[i].distance;
        if (e < gi.band_m - gi.voxel_m) {
          if (!std::isfinite(g[i])) ++false_clear;
          else {
            double err = std::abs(double(g[i]) - e);
            worst = std::max(worst, err);
            sum += err;
            ++n;
          }
        }
      }
      std::printf("distance grid %s: voxel %.1f mm, band %.3f m, %llu active voxels; %zu samples %.1f ms (%.2f M/s); "
                  "inside band: %zu points, mean |err| %.2f mm, max %.2f mm, %zu clear but exact < band\n",
                  gi.file.c_str(), gi.voxel_m * 1e3, gi.band_m, (unsigned long long)gi.active_voxels, pts.size(), g_ms,
                  pts.size() / g_ms * 1e-3, n, n ? sum / n * 1e3 : 0.0, worst * 1e3, false_clear);
      // The grid at the visible points of the view (the evaluation's VDB column).
      tg = Clock::now();
      std::vector<float> gv = grid.sample(visible, threads);
      std::printf("distance grid at %zu visible points of the view: %.1f ms\n", visible.size(), ms_since(tg));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_groundtruth: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
