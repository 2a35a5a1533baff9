// bench_scale — ssdfd replicas behind HAProxy (server/deploy/haproxy), issue
// 15's figures (prints tables, asserts nothing):
//   1. latency of one request through HAProxy against the same request
//      straight to a replica (interleaved, medians; target <= 1.05x);
//   2. throughput of C clients through HAProxy over 1, 2 and 3 replicas (on
//      a machine of few cores the replicas share the CPU: CPU-bound);
//   3. a bounded soak (--soak-s): 16 clients through HAProxy over 3
//      replicas, mixed renders / point queries / moves / clearance
//      analyses; p50 / p99 per kind, errors, every answer compared with a
//      lone reference server's, replicas' RSS over time.
// Usage: bench_scale [--scene DIR | --triangles T] [--soak-s S] [--clients C]
//                    [--throughput-s S] [--reps N] [--size PX]
#include <client/client.hpp>

#include <data_tools/factory.hpp>
#include <vgr/format/package.hpp>

#include "../tests/support/ssdfd_process.hpp"
#include "bench_cli.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))];
}

int free_port() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

double rss_mib(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/statm");
  uint64_t total = 0, resident = 0;
  f >> total >> resident;
  return double(resident) * double(::sysconf(_SC_PAGESIZE)) / 1048576.0;
}

struct Replica {
  int port = free_port(), health = free_port();
  std::unique_ptr<ssdf_test::SsdfdProcess> proc;
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }
  void start(const fs::path& scene) {
    proc = std::make_unique<ssdf_test::SsdfdProcess>(
        std::string(SSDF_BIN_DIR) + "/ssdfd", scene,
        std::vector<std::string>{"--listen", address(), "--health", "127.0.0.1:" + std::to_string(health),
                                 "--max-sessions", "128"},
        fs::path{}, 600000);
    if (proc->address.empty()) throw std::runtime_error("ssdfd did not start");
  }
};

// haproxy with the shipped configuration, its backend cut to the first n
// server lines.
struct Haproxy {
  pid_t pid = -1;
  int port = free_port();
  fs::path cfg;
  Haproxy(const std::vector<Replica>& r, size_t n, const fs::path& work) {
    std::ifstream in(std::string(SSDF_SOURCE_DIR) + "/server/deploy/haproxy/haproxy.cfg");
    std::stringstream out;
    std::string line;
    while (std::getline(in, line)) {
      bool drop = false;
      for (size_t i = n; i < 3; ++i)
        drop = drop || line.find("server r" + std::to_string(i + 1) + " ") != std::string::npos;
      if (!drop) out << line << "\n";
    }
    cfg = work / ("haproxy_" + std::to_string(n) + ".cfg");
    std::ofstream(cfg) << out.str();
    pid = ::fork();
    if (pid == 0) {
      ::setenv("SSDF_LB_BIND", ("127.0.0.1:" + std::to_string(port)).c_str(), 1);
      for (size_t i = 0; i < n; ++i) {
        const std::string v = "SSDF_R" + std::to_string(i + 1);
        ::setenv(v.c_str(), r[i].address().c_str(), 1);
        ::setenv((v + "_HEALTH").c_str(), std::to_string(r[i].health).c_str(), 1);
      }
      const int fd = ::open("/dev/null", O_WRONLY);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::execlp("haproxy", "haproxy", "-db", "-f", cfg.c_str(), nullptr);
      _exit(127);
    }
    client::ConnectOptions o;
    o.address = address();
    for (int i = 0; i < 200; ++i) {
      try {
        client::Client::connect(o).scene_info();
        return;
      } catch (const client::Error&) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    }
    throw std::runtime_error("haproxy did not come up (is it installed? scripts/install-deps.sh)");
  }
  ~Haproxy() {
    ::kill(pid, SIGTERM);
    ::waitpid(pid, nullptr, 0);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }
};

client::ConnectOptions to(const std::string& address) {
  client::ConnectOptions o;
  o.address = address;
  o.reconnect_attempts = 5;
  o.timeout_ms = 30000;
  return o;
}

// The soak's finite menu of requests, so that a lone reference server can
// answer each once.
struct Menu {
  std::vector<protocol::RenderRequest> views;
  std::vector<protocol::PointQuery> points;
  uint32_t moved_object = 0;
  std::array<float, 16> moved_matrix{};
  protocol::ClearanceRequest clearance;
};

Menu make_menu(const vgr::Manifest& m, int size) {
  Menu menu;
  const glm::vec3 c = m.bounds.center(), e = m.bounds.extent();
  const float r = 0.5f * std::max({e.x, e.z, 1.0f});
  for (int k = 0; k < 8; ++k) {
    protocol::RenderRequest q;
    const float a = 0.785f * float(k);
    q.camera.target = {c.x, c.y, c.z};
    q.camera.position = {c.x + 0.7f * r * std::cos(a), c.y + 0.3f * std::max(e.y, 1.0f) + 2.0f,
                         c.z + 0.7f * r * std::sin(a)};
    q.camera.far = 10.0f * std::max({e.x, e.y, e.z, 1.0f});
    q.camera.width = q.camera.height = k % 2 ? size : size / 2;
    q.kernel = "grid";
    q.radius_m = 0.5f;
    q.outputs = protocol::kOutDistance | protocol::kOutNearestId;
    menu.views.push_back(q);
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(m.bounds.min.x, m.bounds.max.x), uy(m.bounds.min.y, m.bounds.max.y),
      uz(m.bounds.min.z, m.bounds.max.z);
  for (int k = 0; k < 4; ++k) {
    protocol::PointQuery p;
    for (int i = 0; i < 64; ++i) p.points.push_back({ux(rng), uy(rng), uz(rng)});
    p.max_distance_m = 2.0f;
    menu.points.push_back(p);
  }
  // The smallest static object moves up 5 cm; it is the clearance set too.
  const vgr::ObjectInfo* pick = nullptr;
  for (const auto& o : m.objects)
    if (o.triangles > 0 && (!pick || o.triangles < pick->triangles)) pick = &o;
  menu.moved_object = pick->id;
  menu.moved_matrix = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0.05f, 0, 1};
  menu.clearance.threshold_m = 0.05f;
  menu.clearance.set_a = {pick->id};
  return menu;
}

std::string bytes_of(const client::RenderOutput& o) {
  std::string s(reinterpret_cast<const char*>(o.distance.pixels.data()), o.distance.pixels.size() * 4);
  s.append(reinterpret_cast<const char*>(o.nearest_id.pixels.data()), o.nearest_id.pixels.size() * 4);
  return s;
}
std::string bytes_of(const protocol::PointQueryResult& r) {
  std::string s(reinterpret_cast<const char*>(r.distance.data()), r.distance.size() * 4);
  s.append(reinterpret_cast<const char*>(r.object_id.data()), r.object_id.size() * 4);
  for (const auto& p : r.closest) s.append(reinterpret_cast<const char*>(p.data()), 12);
  return s;
}
std::string bytes_of(const protocol::ClearanceResult& r) {
  std::string s;
  for (const auto& p : r.pairs) {
    s.append(reinterpret_cast<const char*>(&p.a), 8);
    s.append(reinterpret_cast<const char*>(&p.distance_m), 4);
    s.append(reinterpret_cast<const char*>(p.witness_a.data()), 12);
    s.append(reinterpret_cast<const char*>(p.witness_b.data()), 12);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_scale — ssdfd replicas behind HAProxy: latency through the proxy vs direct, throughput over "
               "1/2/3 replicas, a bounded mixed soak against a lone reference; prints tables"};
  fs::path scene;
  uint64_t triangles = 200000;
  int reps = 40, size = 160, clients = 6, soak_clients = 16;
  double throughput_s = 15.0, soak_s = 0.0;
  app.add_option("--scene", scene, "Scene package (default: a factory of --triangles, generated)");
  app.add_option("--triangles", triangles, "Triangles of the generated factory")->capture_default_str();
  app.add_option("--reps", reps, "Requests per latency figure")->capture_default_str();
  app.add_option("--size", size, "Render size (px)")->capture_default_str();
  app.add_option("--clients", clients, "Concurrent clients of the throughput runs")->capture_default_str();
  app.add_option("--throughput-s", throughput_s, "Seconds per throughput run")->capture_default_str();
  app.add_option("--soak-s", soak_s, "Seconds of the soak (0 = no soak)")->capture_default_str();
  app.add_option("--soak-clients", soak_clients, "Clients of the soak")->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  const fs::path work = fs::temp_directory_path() / ("bench_scale_" + std::to_string(::getpid()));
  fs::create_directories(work);
  if (scene.empty()) {
    scene = work / "scene";
    data_tools::FactoryOptions fo;
    fo.target_triangles = triangles;
    data_tools::generate_factory(scene, fo);
  }
  const vgr::Package pkg = vgr::Package::open(scene);
  const Menu menu = make_menu(pkg.manifest(), size);
  std::printf("scene %s: %llu triangles, %zu objects; %u hardware threads\n", scene.c_str(),
              (unsigned long long)pkg.manifest().triangles, pkg.manifest().objects.size(),
              std::thread::hardware_concurrency());

  std::vector<Replica> replicas(3);
  for (auto& r : replicas) r.start(scene);

  // ---- 1. latency: direct vs through HAProxy (3 replicas, one client) ----
  {
    Haproxy lb(replicas, 3, work);
    client::Client direct = client::Client::connect(to(replicas[0].address()));
    client::Client proxied = client::Client::connect(to(lb.address()));
    protocol::RenderRequest small = menu.views[0];
    small.camera.width = small.camera.height = 32;
    std::printf("\n1. latency, one client, interleaved, %d reps each (median / p90 ms)\n", reps);
    std::printf("   %-28s %10s %10s %10s %10s %8s\n", "request", "direct", "p90", "haproxy", "p90", "ratio");
    auto row = [&](const char* name, auto&& call) {
      std::vector<double> d, p;
      call(direct), call(proxied);  // warm-up
      for (int i = 0; i < reps; ++i) {
        auto t0 = Clock::now();
        call(direct);
        d.push_back(ms_since(t0));
        t0 = Clock::now();
        call(proxied);
        p.push_back(ms_since(t0));
      }
      std::printf("   %-28s %10.3f %10.3f %10.3f %10.3f %8.3f\n", name, pct(d, 0.5), pct(d, 0.9), pct(p, 0.5),
                  pct(p, 0.9), pct(p, 0.5) / pct(d, 0.5));
    };
    row("stats (no render)", [](client::Client& c) { c.stats(); });
    row("render 32x32 grid", [&](client::Client& c) { c.render(small); });
    const std::string big = "render " + std::to_string(size) + "x" + std::to_string(size) + " grid";
    row(big.c_str(), [&](client::Client& c) { c.render(menu.views[1]); });
  }

  // ---- 2. throughput over 1, 2, 3 replicas ----
  std::printf("\n2. throughput, %d clients through HAProxy, %gs per run, renders of %dx%d and %dx%d\n", clients,
              throughput_s, size, size, size / 2, size / 2);
  std::printf("   (all replicas share this machine's %u hardware threads: CPU-bound, llvmpipe)\n",
              std::thread::hardware_concurrency());
  std::printf("   %-10s %10s %12s %10s %10s\n", "replicas", "renders", "renders/s", "p50 ms", "p99 ms");
  for (size_t n = 1; n <= 3; ++n) {
    Haproxy lb(replicas, n, work);
    std::atomic<bool> stop{false};
    std::mutex m;
    std::vector<double> lat;
    int errors = 0;
    std::vector<std::thread> ts;
    const auto t0 = Clock::now();
    for (int k = 0; k < clients; ++k)
      ts.emplace_back([&, k] {
        client::Client c = client::Client::connect(to(lb.address()));
        for (int i = 0; !stop; ++i) {
          const auto t = Clock::now();
          try {
            c.render(menu.views[size_t(k + i) % menu.views.size()]);
            std::lock_guard lock(m);
            lat.push_back(ms_since(t));
          } catch (const client::Error&) {
            std::lock_guard lock(m);
            ++errors;
          }
        }
      });
    std::this_thread::sleep_for(std::chrono::duration<double>(throughput_s));
    stop = true;
    for (auto& t : ts) t.join();
    const double s = ms_since(t0) / 1000.0;
    std::printf("   %-10zu %10zu %12.2f %10.1f %10.1f%s\n", n, lat.size(), double(lat.size()) / s, pct(lat, 0.5),
                pct(lat, 0.99), errors ? (" errors " + std::to_string(errors)).c_str() : "");
  }

  // ---- 3. soak ----
  if (soak_s > 0) {
    // The lone reference: one more server, each distinct request once.
    ssdf_test::SsdfdProcess lone(std::string(SSDF_BIN_DIR) + "/ssdfd", scene, {}, {}, 600000);
    client::Client ref = client::Client::connect(to(lone.address));
    std::vector<std::string> ref_view(menu.views.size()), ref_moved(menu.views.size()), ref_point(menu.points.size());
    for (size_t i = 0; i < menu.views.size(); ++i) ref_view[i] = bytes_of(ref.render(menu.views[i]));
    for (size_t i = 0; i < menu.points.size(); ++i) ref_point[i] = bytes_of(ref.point_query(menu.points[i]));
    const auto tc = Clock::now();
    const std::string ref_clear = bytes_of(ref.clearance(menu.clearance));  // in the scene's own pose
    const double clearance_ms = ms_since(tc);
    ref.set_object_transform(menu.moved_object, menu.moved_matrix);
    for (size_t i = 0; i < menu.views.size(); ++i) ref_moved[i] = bytes_of(ref.render(menu.views[i]));
    ref.reset_object_transform(menu.moved_object);

    Haproxy lb(replicas, 3, work);
    std::atomic<bool> stop{false};
    std::mutex m;
    std::map<std::string, std::vector<double>> lat;
    std::map<std::string, int> errors, mismatches;
    std::string first_error;
    std::vector<std::thread> ts;
    for (int k = 0; k < soak_clients; ++k)
      ts.emplace_back([&, k] {
        std::mt19937 rng(uint32_t(1000 + k));
        client::Client c = client::Client::connect(to(lb.address()));
        while (!stop) {
          const int pick = int(rng() % 100);
          // 60 % render, 25 % point query, 13 % move (pose, render, reset), 2 % clearance of one object.
          const char* kind = pick < 60 ? "render" : pick < 85 ? "point" : pick < 98 ? "move+render" : "clearance";
          const auto t = Clock::now();
          bool same = true;
          try {
            if (pick < 60) {
              const size_t v = rng() % menu.views.size();
              same = bytes_of(c.render(menu.views[v])) == ref_view[v];
            } else if (pick < 85) {
              const size_t p = rng() % menu.points.size();
              same = bytes_of(c.point_query(menu.points[p])) == ref_point[p];
            } else if (pick < 98) {
              const size_t v = rng() % menu.views.size();
              c.set_object_transform(menu.moved_object, menu.moved_matrix);
              same = bytes_of(c.render(menu.views[v])) == ref_moved[v];
              c.reset_object_transform(menu.moved_object);
            } else {
              same = bytes_of(c.clearance(menu.clearance)) == ref_clear;
            }
            std::lock_guard lock(m);
            lat[kind].push_back(ms_since(t));
            if (!same) ++mismatches[kind];
          } catch (const client::Error& e) {
            std::lock_guard lock(m);
            if (errors[kind]++ == 0 && first_error.empty()) first_error = e.what();
          }
        }
      });
    std::vector<std::array<double, 4>> rss;  // t, r1, r2, r3
    const auto t0 = Clock::now();
    for (;;) {
      const double el = ms_since(t0) / 1000.0;
      rss.push_back({el, rss_mib(replicas[0].proc->pid), rss_mib(replicas[1].proc->pid),
                     rss_mib(replicas[2].proc->pid)});
      if (el >= soak_s) break;
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(10.0, soak_s - el)));
    }
    stop = true;
    for (auto& t : ts) t.join();
    const double s = ms_since(t0) / 1000.0;
    std::printf("\n3. soak: %d clients through HAProxy over 3 replicas, %.0f s (reference clearance %.0f ms)\n",
                soak_clients, s, clearance_ms);
    std::printf("   %-14s %8s %8s %10s %10s %8s %10s\n", "kind", "count", "per s", "p50 ms", "p99 ms", "errors",
                "mismatch");
    size_t total = 0;
    int total_err = 0, total_mis = 0;
    for (const char* kind : {"render", "point", "move+render", "clearance"}) {
      const auto& v = lat[kind];
      total += v.size();
      total_err += errors[kind];
      total_mis += mismatches[kind];
      std::printf("   %-14s %8zu %8.2f %10.1f %10.1f %8d %10d\n", kind, v.size(), double(v.size()) / s, pct(v, 0.5),
                  pct(v, 0.99), errors[kind], mismatches[kind]);
    }
    std::printf("   %-14s %8zu %8.2f %21s %8d %10d\n", "all", total, double(total) / s, "", total_err, total_mis);
    if (!first_error.empty()) std::printf("   first error: %s\n", first_error.c_str());
    std::printf("\n   replicas' RSS over time (MiB)\n   %8s %8s %8s %8s\n", "t s", "r1", "r2", "r3");
    for (const auto& r : rss) std::printf("   %8.0f %8.1f %8.1f %8.1f\n", r[0], r[1], r[2], r[3]);
  }
  replicas.clear();
  fs::remove_all(work);
  return 0;
}
