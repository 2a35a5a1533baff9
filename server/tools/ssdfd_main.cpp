// ssdfd — the SSDF server (docs/architecture.md §7, §9). Thin main over server::Server
// with the scene backend. Exit codes: 0 success (including a graceful
// SIGTERM/SIGINT shutdown), 2 bad usage, 1 failed start (scene, bind, GL).
#include <server/scene_backend.hpp>
#include <server/server.hpp>

#include <protocol/version.hpp>

#include <vgr/memory_budget.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

namespace {

// "HOST:PORT" or "[V6]:PORT".
bool parse_listen(const std::string& s, std::string& host, int& port) {
  const size_t colon = s.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= s.size()) return false;
  host = s.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const std::string p = s.substr(colon + 1);
  if (p.find_first_not_of("0123456789") != std::string::npos || p.size() > 5) return false;
  port = std::stoi(p);
  return port >= 0 && port <= 65535;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ssdfd: serves screen-space distance fields of a scene package over TCP / Unix sockets "
               "(protocol " + std::string(protocol::version_string()) + ")"};
  std::string scene, listen = "127.0.0.1:7450", unix_path, token_file;
  server::ServerConfig cfg;
  int max_resolution = 4096;
  double idle_timeout_s = 300.0, drain_timeout_s = 30.0;
  double max_write_queue_mb = 64.0;
  // Budgets: shares of this machine's memory unless a flag sets them
  // (vgr/memory_budget.hpp); --help shows the derived values and their source.
  server::SceneBackendOptions bo = server::machine_scene_backend_options();
  std::optional<double> gpu_budget_mb, cache_budget_mb, clearance_cache_mb, ray_bvh_mb;
  auto derived = [](uint64_t bytes, const std::string& source) {
    return "; default " + vgr::format_bytes(bytes) + ": " + source;
  };
  unsigned decode_workers = 0;
  std::string health;
  double drain_linger_s = 0.5;
  app.add_option("--scene", scene, "scene package directory")->required();
  auto* listen_opt = app.add_option("--listen", listen, "TCP listen address HOST:PORT (default 127.0.0.1:7450; "
                                                        "port 0 = ephemeral)");
  app.add_option("--unix", unix_path, "also (or, without --listen, only) listen on this Unix socket path");
  std::string http;
  app.add_option("--http", http, "also serve the browser page at http://HOST:PORT/ and the protocol over a WebSocket "
                                 "at /ws (off by default; the --listen loopback / token rule applies)");
  app.add_option("--allow-origin", cfg.allow_origins,
                 "a cross-origin page allowed to open /ws, e.g. http://review.example:8080 (repeatable)");
  app.add_option("--token-file", token_file, "file holding the auth token (required for a non-loopback --listen)");
  app.add_option("--max-sessions", cfg.max_sessions, "maximum concurrent authenticated sessions")
      ->check(CLI::Range(1, 100000));
  app.add_option("--max-sessions-per-peer", cfg.max_sessions_per_peer,
                 "maximum authenticated sessions from one address (0 = no per-address cap)")
      ->check(CLI::Range(0, 100000));
  app.add_option("--max-handshakes", cfg.max_handshakes,
                 "connections held before their hello; beyond it the oldest is dropped")
      ->check(CLI::Range(1, 100000));
  app.add_option("--max-handshakes-per-peer", cfg.max_handshakes_per_peer,
                 "connections from one address held before their hello; beyond it its oldest is dropped")
      ->check(CLI::Range(1, 100000));
  double handshake_timeout_s = 10.0;
  app.add_option("--handshake-timeout", handshake_timeout_s, "close connections that send no hello this long, seconds")
      ->check(CLI::Range(0.01, 1e6));
  app.add_option("--max-queued", cfg.max_queued_per_session, "maximum pending requests per session")
      ->check(CLI::Range(1, 1024));
  app.add_option("--max-queue", cfg.max_queue_total, "maximum queued jobs over all sessions")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--max-resolution", max_resolution, "maximum image width and height in pixels")
      ->check(CLI::Range(1, 16384));
  app.add_option("--max-samples", cfg.limits.max_samples, "maximum samples per pixel per frame")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--max-frames", cfg.limits.max_frames, "maximum refinement frames in one request")
      ->check(CLI::Range(1, 4096));
  app.add_option("--max-frame-bytes", cfg.max_frame_bytes, "maximum size of an incoming frame in bytes")
      ->check(CLI::Range(uint32_t(64), uint32_t(1) << 30));
  app.add_option("--max-write-queue-mb", max_write_queue_mb,
                 "unsent answers per session before the server stops reading it")
      ->check(CLI::Range(0.001, 65536.0));
  app.add_option("--idle-timeout", idle_timeout_s, "close sessions idle (or not reading) this long, seconds")
      ->check(CLI::Range(0.01, 1e7));
  app.add_option("--drain-timeout", drain_timeout_s, "on SIGTERM/SIGINT, wait at most this long for in-flight work")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--health", health,
                 "HTTP health endpoint HOST:PORT: GET /health 200 once the start-up probe render succeeded, 503 "
                 "while starting or draining; GET /live 200 unless the probe failed");
  app.add_option("--drain-linger", drain_linger_s,
                 "on shutdown, after the drain, keep sessions open this long answering ShuttingDown, seconds")
      ->check(CLI::Range(0.0, 600.0));
  app.add_option("--gpu-budget-mb", gpu_budget_mb,
                 "GPU memory for resident chunk meshes, MiB (LRU beyond it)" +
                     derived(bo.gpu_budget_bytes, bo.gpu_budget_source) +
                     "; a GL driver that reports its memory (GL_NVX_gpu_memory_info, GL_ATI_meminfo) gets 1/2 of "
                     "it instead, at most 2 GiB")
      ->check(CLI::Range(1.0, 1048576.0));
  app.add_option("--cache-budget-mb", cache_budget_mb,
                 "CPU cache of decoded chunks, MiB (LRU beyond it)" +
                     derived(bo.cache_budget_bytes, bo.cache_budget_source))
      ->check(CLI::Range(1.0, 1048576.0));
  app.add_option("--clearance-cache-mb", clearance_cache_mb,
                 "CPU cache of a clearance analysis (decoded chunks' BVHs), MiB, besides the renderer's" +
                     derived(bo.clearance_cache_bytes, bo.clearance_cache_source))
      ->check(CLI::Range(1.0, 1048576.0));
  app.add_option("--decode-workers", decode_workers, "Draco decode threads (0 = one per hardware thread)")
      ->check(CLI::Range(0u, 256u));
  std::string capture = "raster";
  app.add_option("--capture", capture,
                 "capture backend for requests that name none: raster (GL A-buffer) | rays (Embree rays through the "
                 "pixel centres) | auto (measured on the first frame)")
      ->check(CLI::IsMember({"raster", "rays", "auto"}))
      ->capture_default_str();
  app.add_option("--ray-bvh-mb", ray_bvh_mb,
                 "CPU budget of the ray capture's and point queries' per-chunk Embree BVHs, MiB (LRU)" +
                     derived(bo.ray_bvh_budget_bytes, bo.ray_bvh_budget_source))
      ->check(CLI::Range(1.0, 1048576.0));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << "ssdfd: " << e.what() << "\n(see ssdfd --help)\n";
    return 2;
  }

  if (listen_opt->count() > 0 || unix_path.empty()) {
    if (!parse_listen(listen, cfg.listen_host, cfg.listen_port)) {
      std::cerr << "ssdfd: --listen \"" << listen << "\": expected HOST:PORT\n";
      return 2;
    }
  } else {
    cfg.listen_host.clear();  // Unix socket only
  }
  cfg.unix_path = unix_path;
  if (!health.empty() && !parse_listen(health, cfg.health_host, cfg.health_port)) {
    std::cerr << "ssdfd: --health \"" << health << "\": expected HOST:PORT\n";
    return 2;
  }
  cfg.drain_linger = std::chrono::milliseconds(int64_t(drain_linger_s * 1000.0));
  if (!http.empty() && !parse_listen(http, cfg.http_host, cfg.http_port)) {
    std::cerr << "ssdfd: --http \"" << http << "\": expected HOST:PORT\n";
    return 2;
  }
  cfg.limits.max_width = cfg.limits.max_height = max_resolution;
  cfg.idle_timeout = std::chrono::milliseconds(int64_t(idle_timeout_s * 1000.0));
  cfg.handshake_timeout = std::chrono::milliseconds(int64_t(handshake_timeout_s * 1000.0));
  cfg.drain_timeout = std::chrono::milliseconds(int64_t(drain_timeout_s * 1000.0));
  cfg.max_write_queue_bytes = size_t(max_write_queue_mb * 1024.0 * 1024.0);
  if (!token_file.empty()) {
    std::ifstream f(token_file, std::ios::binary);
    if (!f) {
      std::cerr << "ssdfd: --token-file " << token_file << ": cannot read\n";
      return 1;
    }
    std::stringstream ss;
    ss << f.rdbuf();
    cfg.token = ss.str();
    while (!cfg.token.empty() && (cfg.token.back() == '\n' || cfg.token.back() == '\r' || cfg.token.back() == ' ' ||
                                  cfg.token.back() == '\t'))
      cfg.token.pop_back();
    if (cfg.token.empty()) {
      std::cerr << "ssdfd: --token-file " << token_file << ": token is empty\n";
      return 1;
    }
  }
  try {
    server::check_listen_policy(cfg);
  } catch (const std::exception& e) {
    std::cerr << "ssdfd: " << e.what() << "\n";
    return 2;
  }

  try {
    auto mib = [](double v) { return uint64_t(v * 1024.0 * 1024.0); };
    if (gpu_budget_mb) {
      bo.gpu_budget_bytes = mib(*gpu_budget_mb);
      bo.gpu_budget_source = "--gpu-budget-mb";
      bo.derive_gpu_budget = false;
    }
    if (cache_budget_mb) bo.cache_budget_bytes = mib(*cache_budget_mb), bo.cache_budget_source = "--cache-budget-mb";
    if (clearance_cache_mb)
      bo.clearance_cache_bytes = mib(*clearance_cache_mb), bo.clearance_cache_source = "--clearance-cache-mb";
    if (ray_bvh_mb) bo.ray_bvh_budget_bytes = mib(*ray_bvh_mb), bo.ray_bvh_budget_source = "--ray-bvh-mb";
    bo.decode_workers = decode_workers;
    bo.capture = capture;
    server::Server srv(cfg, server::make_scene_backend(scene, bo));
    srv.start();
    // Before the listening line: tools that wait for that line stop reading there.
    if (srv.health_port() >= 0)
      std::printf("ssdfd: health on %s:%d\n", cfg.health_host.c_str(), srv.health_port());
    if (srv.port() >= 0) std::printf("ssdfd: listening on %s\n", srv.tcp_endpoint().c_str());
    if (!cfg.unix_path.empty()) std::printf("ssdfd: listening on unix:%s\n", cfg.unix_path.c_str());
    if (srv.http_port() >= 0) {
      const bool v6 = cfg.http_host.find(':') != std::string::npos;
      std::printf("ssdfd: page at http://%s%s%s:%d/\n", v6 ? "[" : "", cfg.http_host.c_str(), v6 ? "]" : "",
                  srv.http_port());
    }
    std::fflush(stdout);
    srv.wait();
  } catch (const std::exception& e) {
    std::cerr << "ssdfd: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
