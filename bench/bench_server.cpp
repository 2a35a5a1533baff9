// bench_server — ssdfd figures for issue 6 (prints a table, asserts nothing):
//   * loopback latency of a render through ssdfd vs the same render in-process
//     (vgr::SceneRenderer in this process), median of N;
//   * throughput with 1, 4, 8 concurrent clients;
//   * ssdfd resident memory with 64 idle sessions.
// Usage: bench_server [--scene DIR] [--size PX] [--reps N] [--triangles T]
// Without --scene a factory scene of T triangles (default 200000) is generated
// in a temporary directory.
#include <ssdf/stopwatch.hpp>
#include <protocol/sync_client.hpp>

#ifdef SSDF_HAVE_SSDFD
#include <data_tools/factory.hpp>
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/gl_context.hpp>

#include "../tests/support/ssdfd_process.hpp"

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"
#endif

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <string>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef SSDF_HAVE_SSDFD
int main() {
  std::printf("bench_server: ssdfd is not built in this tree (render path missing)\n");
  return 0;
}
#else

namespace fs = std::filesystem;
using ssdf::Clock;  // ssdf/stopwatch.hpp
using ssdf::ms_since;
using namespace protocol;

namespace {


double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// The real server, started once (a 16 M scene takes minutes to load).
struct Daemon : ssdf_test::SsdfdProcess {
  Daemon(const fs::path& scene, const std::vector<std::string>& extra)
      : SsdfdProcess(std::string(SSDF_BIN_DIR) + "/ssdfd", scene, extra, {}, 300000) {}
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_server — ssdfd loopback latency against the same render in-process, throughput with 1, 4 "
               "and 8 clients, resident memory with 64 idle sessions; prints a table"};
  fs::path scene;
  int size = 400, reps = 7;
  uint64_t triangles = 200000;
  app.add_option("--scene", scene, "Scene package directory (default: a factory of --triangles generated in a "
                                   "temporary directory)");
  app.add_option("--size", size, "Image width and height (px)")->capture_default_str();
  app.add_option("--reps", reps, "Renders per latency figure (median)")->capture_default_str();
  app.add_option("--triangles", triangles, "Target triangles of the generated scene")->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  bool temp = false;
  if (scene.empty()) {
    scene = fs::temp_directory_path() / ("bench_server_scene_" + std::to_string(::getpid()));
    data_tools::FactoryOptions opt;
    opt.target_triangles = triangles;
    const auto t0 = Clock::now();
    data_tools::generate_factory(scene, opt);
    std::printf("generated factory scene: %llu triangles target, %.0f ms\n", (unsigned long long)triangles,
                ms_since(t0));
    temp = true;
  }
  vgr::Package pkg = vgr::Package::open(scene);
  const vgr::Aabb b = pkg.manifest().bounds;
  const glm::vec3 c = b.center(), e = b.extent();
  RenderRequest req;
  req.camera.target = {c.x, c.y, c.z};
  req.camera.position = {c.x + 0.6f * e.x, c.y + 0.5f * std::max(e.y, 1.0f) + 2.0f, c.z + 0.6f * e.z};
  req.camera.width = req.camera.height = size;
  req.camera.far = 10.0f * std::max({e.x, e.y, e.z, 1.0f});
  req.kernel = "grid";
  req.radius_m = 0.5f;

  // In-process reference and the two loopback variants, interleaved rep by
  // rep so that they share the machine's load (one renders at a time: the
  // in-process renderer idles while ssdfd works and vice versa).
  ssdf::GlContext ctx;
  vgr::SceneRenderer renderer(pkg, ctx);
  vgr::RenderRequest r;
  r.camera.position = {req.camera.position[0], req.camera.position[1], req.camera.position[2]};
  r.camera.target = {req.camera.target[0], req.camera.target[1], req.camera.target[2]};
  r.camera.width = r.camera.height = size;
  r.camera.far = req.camera.far;
  r.params.kernel = ssdf::KernelType::Grid;
  r.params.radius_m = req.radius_m;
  renderer.render(r);  // warm-up

  Daemon d(scene, {"--max-sessions", "80"});
  if (d.address.empty()) {
    std::fprintf(stderr, "bench_server: ssdfd did not start\n");
    return 1;
  }
  SyncClient cl = SyncClient::connect(d.address);
  cl.hello();
  const uint64_t rss_start = std::get<0>(cl.stats()).resident_bytes;
  std::vector<double> local_ms, remote_ms, remote_render_ms, remote_png_ms;
  RenderRequest dist_only = req;
  dist_only.outputs = kOutDistance | kOutNearestId;
  cl.render(dist_only);  // warm-up
  for (int i = 0; i < reps; ++i) {
    auto t0 = Clock::now();
    vgr::RenderResult res = renderer.render(r);
    local_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    auto rd = cl.render(dist_only, 600000);
    remote_ms.push_back(ms_since(t0));
    if (rd.index() == 0) remote_render_ms.push_back(std::get<0>(rd).render_ms);
    t0 = Clock::now();
    cl.render(req, 600000);
    remote_png_ms.push_back(ms_since(t0));
  }
  std::printf("\n%dx%d grid kernel, D = %.2f m, median of %d interleaved reps (after one warm-up)\n", size, size, req.radius_m, reps);
  std::printf("  in-process SceneRenderer::render        %8.1f ms\n", median(local_ms));
  std::printf("  ssdfd loopback (distance + id)          %8.1f ms  (server render %.1f ms)  ratio %.3f\n",
              median(remote_ms), median(remote_render_ms), median(remote_ms) / median(local_ms));
  std::printf("  ssdfd loopback (distance + id + PNG)    %8.1f ms  ratio %.3f\n", median(remote_png_ms),
              median(remote_png_ms) / median(local_ms));

  // Throughput: N clients, each `per` renders of a slightly different view.
  std::printf("\nthroughput (%dx%d, distance + id):\n", size / 2, size / 2);
  for (int n : {1, 4, 8}) {
    const int per = 4;
    auto t0 = Clock::now();
    std::vector<std::future<int>> fs_;
    for (int k = 0; k < n; ++k)
      fs_.push_back(std::async(std::launch::async, [&, k] {
        SyncClient c = SyncClient::connect(d.address);
        c.hello();
        int ok = 0;
        for (int i = 0; i < per; ++i) {
          RenderRequest r = dist_only;
          r.camera.width = r.camera.height = size / 2;
          r.camera.position[0] += 0.01f * float(k * per + i);
          ok += c.render(r, 600000).index() == 0 ? 1 : 0;
        }
        return ok;
      }));
    int ok = 0;
    for (auto& f : fs_) ok += f.get();
    const double s = ms_since(t0) / 1000.0;
    std::printf("  %d client(s): %3d renders in %6.2f s = %6.2f renders/s\n", n, ok, s, double(ok) / s);
  }

  // Memory with 64 idle (authenticated) sessions.
  const uint64_t rss_before = std::get<0>(cl.stats()).resident_bytes;
  std::vector<SyncClient> idle;
  for (int i = 0; i < 64; ++i) {
    idle.push_back(SyncClient::connect(d.address));
    idle.back().hello();
  }
  auto st = std::get<0>(cl.stats());
  std::printf("\nssdfd resident: %.1f MiB at start, %.1f MiB before idle sessions, %.1f MiB with %d sessions "
              "(+%.1f KiB per idle session)\n",
              double(rss_start) / 1048576.0, double(rss_before) / 1048576.0, double(st.resident_bytes) / 1048576.0,
              st.sessions, (double(st.resident_bytes) - double(rss_before)) / 1024.0 / 64.0);
  idle.clear();
  if (temp) fs::remove_all(scene);
  return 0;
}

#endif  // SSDF_HAVE_SSDFD
