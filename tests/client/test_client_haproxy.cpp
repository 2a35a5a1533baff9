// Three ssdfd replicas behind HAProxy on loopback, with the shipped
// configuration (server/deploy/haproxy/haproxy.cfg): fan-out of a
// flythrough over three connections, a rolling restart (drain, restart)
// under a client's load with no failed request, and a replica killed in the
// middle of a flythrough — frames byte-identical to a lone server's in
// every case. Skipped where Debian's haproxy is not installed
// (scripts/install-deps.sh installs it).
#include "client_fixture.hpp"

#include "support/http_get.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

namespace {

std::string haproxy_binary() {
  for (const char* p : {"/usr/sbin/haproxy", "/usr/bin/haproxy", "/usr/local/sbin/haproxy"})
    if (fs::exists(p)) return p;
  return {};
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

std::string frame_dir_name(int k) {
  char b[32];
  std::snprintf(b, sizeof b, "frame_%05d", k);
  return b;
}

void expect_frames_equal(const fs::path& want, const fs::path& got, int n) {
  for (int k = 0; k < n; ++k) {
    const fs::path a = want / frame_dir_name(k), b = got / frame_dir_name(k);
    ASSERT_TRUE(client::render_files_complete(b)) << b;
    for (const char* f : {"distance.npy", "nearest_id.npy", "color.png"})
      EXPECT_EQ(slurp(a / f), slurp(b / f)) << b / f;
  }
}

// One replica on fixed ports, so that it can be restarted where HAProxy
// expects it.
struct Replica {
  int port = free_port(), health_port = free_port();
  std::unique_ptr<Server> proc;
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }
  std::string health() const { return "127.0.0.1:" + std::to_string(health_port); }
  void start() {
    proc = std::make_unique<Server>(std::vector<std::string>{"--listen", address(), "--health", health(),
                                                             "--drain-linger", "0.3"});
    ASSERT_EQ(proc->address, address());
  }
  bool wait_ready(int timeout_ms = 20000) const {
    for (int waited = 0; waited < timeout_ms; waited += 20) {
      if (ssdf_test::http_get(health(), "/health", 1000).status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  // Sessions the replica holds now, besides the one asking.
  int sessions() const {
    client::ConnectOptions o;
    o.address = address();
    try {
      client::Client c = client::Client::connect(o);
      const auto j = nlohmann::json::parse(c.stats().json);
      return j.value("sessions", 0) - 1;
    } catch (const std::exception&) {
      return -1;
    }
  }
  uint64_t sessions_total() const {
    client::ConnectOptions o;
    o.address = address();
    client::Client c = client::Client::connect(o);
    return nlohmann::json::parse(c.stats().json).value("sessions_total", uint64_t(0));
  }
};

// haproxy -db -f server/deploy/haproxy/haproxy.cfg with the replicas'
// addresses in its environment.
struct Haproxy {
  pid_t pid = -1;
  int port = free_port();
  fs::path log = work_dir() / "haproxy.log";
  Haproxy(const std::string& binary, const std::vector<Replica>& r) {
    const std::string cfg = std::string(SSDF_SOURCE_DIR) + "/server/deploy/haproxy/haproxy.cfg";
    pid = ::fork();
    if (pid == 0) {
      ::setenv("SSDF_LB_BIND", ("127.0.0.1:" + std::to_string(port)).c_str(), 1);
      for (size_t i = 0; i < r.size(); ++i) {
        const std::string n = "SSDF_R" + std::to_string(i + 1);
        ::setenv(n.c_str(), r[i].address().c_str(), 1);
        ::setenv((n + "_HEALTH").c_str(), std::to_string(r[i].health_port).c_str(), 1);
      }
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::execl(binary.c_str(), binary.c_str(), "-db", "-f", cfg.c_str(), nullptr);
      _exit(127);
    }
  }
  ~Haproxy() {
    if (pid <= 0) return;
    ::kill(pid, SIGTERM);
    int st = 0;
    ::waitpid(pid, &st, 0);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }
};

constexpr int kFrames = 24, kSize = 80;

fs::path lb_path() {
  nlohmann::json frames = nlohmann::json::array();
  for (int k = 0; k < kFrames; ++k) {
    nlohmann::json cam = nlohmann::json::parse(client::camera_to_json(test_camera(kSize)));
    cam["position"][0] = 0.3f + 0.04f * float(k);
    nlohmann::json f = {{"camera", cam}};
    if (k % 4 != 3) f["objects"] = {{{"id", 2}, {"translation", {-0.005 * k, 0.002 * k, 0.0}}}};
    frames.push_back(f);
  }
  return write_file("lb_path.json", nlohmann::json({{"frames", frames}}).dump());
}

std::string fly_cmd(const std::string& server, const fs::path& out, const std::string& extra = "",
                    const std::string& common = "") {
  return cli() + " --server " + server + common + " flythrough --path " + (work_dir() / "lb_path.json").string() +
         " --kernel grid --radius 0.5 --out " + out.string() + extra;
}

}  // namespace

TEST(ClientHaproxy, FanOutRollingRestartAndFailoverBehindHaproxy) {
  const std::string binary = haproxy_binary();
  if (binary.empty()) GTEST_SKIP() << "haproxy is not installed (scripts/install-deps.sh installs it)";
  lb_path();
  // The lone reference: a sequential run against one server.
  const fs::path ref = work_dir() / "lb_ref";
  CmdResult r = sh(fly_cmd(shared_server().address, ref, "", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;

  std::vector<Replica> replicas(3);
  for (auto& x : replicas) x.start();
  for (auto& x : replicas) ASSERT_TRUE(x.wait_ready()) << x.health();
  Haproxy lb(binary, replicas);
  client::ConnectOptions via_lb;
  via_lb.address = lb.address();
  via_lb.reconnect_attempts = 20;
  via_lb.reconnect_backoff_ms = 50;
  {  // HAProxy is up once a session through it is greeted.
    client::ConnectOptions once = via_lb;
    once.reconnect_attempts = 0;
    bool up = false;
    for (int i = 0; i < 200 && !up; ++i) {
      ::waitpid(lb.pid, nullptr, WNOHANG);
      if (::kill(lb.pid, 0) != 0) break;  // it exited: its log says why
      try {
        client::Client c = client::Client::connect(once);
        c.scene_info();
        up = true;
      } catch (const client::Error&) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    }
    ASSERT_TRUE(up) << slurp(lb.log);
  }

  // Fan-out: three connections through HAProxy land on three replicas
  // (leastconn); the frames are the sequential run's.
  std::vector<uint64_t> before;
  for (auto& x : replicas) before.push_back(x.sessions_total());
  const fs::path fan = work_dir() / "lb_fan";
  r = sh(fly_cmd(lb.address(), fan, " --parallel 3", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;
  expect_frames_equal(ref, fan, kFrames);
  for (size_t i = 0; i < replicas.size(); ++i)
    EXPECT_GE(replicas[i].sessions_total() - before[i], 2u) << "replica " << i << " got no flythrough connection";

  // Rolling restart: each replica in turn drains (SIGTERM), exits 0 and
  // comes back, while a client renders through HAProxy without pause.
  {
    protocol::RenderRequest req;
    req.camera = test_camera(48);
    req.kernel = "grid";
    req.radius_m = 0.5f;
    std::atomic<bool> stop{false};
    std::atomic<int> ok{0}, failed{0}, differ{0};
    std::string first_failure;
    uint64_t reconnects = 0;
    std::thread load([&] {
      client::Client c = client::Client::connect(via_lb);
      std::vector<float> want;
      while (!stop) {
        try {
          const client::RenderOutput o = c.render(req);
          if (want.empty()) want = o.distance.pixels;
          if (same_bits(want, o.distance.pixels)) ++ok;
          else ++differ;
        } catch (const client::Error& e) {
          if (failed++ == 0) first_failure = e.what();
        }
      }
      reconnects = c.reconnects();
    });
    for (auto& x : replicas) {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      EXPECT_EQ(x.proc->terminate(SIGTERM), 0);  // drained, exit 0
      x.start();
      ASSERT_TRUE(x.wait_ready());
      // HAProxy marks it up after `rise 2` checks `inter 1s` apart.
      std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    }
    stop = true;
    load.join();
    EXPECT_EQ(failed.load(), 0) << first_failure;
    EXPECT_EQ(differ.load(), 0);
    EXPECT_GE(ok.load(), 20);
    EXPECT_GE(reconnects, 1u) << "the load never had to move";
  }

  // Failover: kill -9 the replica serving a flythrough in its middle.
  const fs::path killed = work_dir() / "lb_killed", err = work_dir() / "lb_killed.err";
  pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + fly_cmd(lb.address(), killed) + " >/dev/null 2>" + err.string()).c_str(),
            nullptr);
    _exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(killed / frame_dir_name(2) / "stats.json") &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  int victim = -1;
  for (size_t i = 0; i < replicas.size(); ++i)
    if (replicas[i].sessions() >= 1) victim = int(i);
  ASSERT_GE(victim, 0) << "no replica holds the flythrough's session";
  replicas[size_t(victim)].proc->terminate(SIGKILL);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(err);
  if (slurp(err).find("reconnected to") == std::string::npos)
    GTEST_SKIP() << "the flythrough finished before the replica was killed";
  expect_frames_equal(ref, killed, kFrames);
}

#endif  // SSDF_HAVE_SSDFD
