// tests/support/ssdfd_process.hpp — shared by the integration tests and
// bench_server: a small analytic scene and a real `ssdfd` child process.
// Header-only; POSIX. No gtest here, so benchmarks can use it too.
#pragma once

#include <data_tools/package_writer.hpp>

#include <glm/glm.hpp>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

namespace ssdf_test {

// Axis-aligned box [lo, hi] as 12 triangles, outward winding.
inline void add_box(data_tools::PackageWriter& w, uint32_t id, glm::vec3 lo, glm::vec3 hi) {
  std::vector<float> p;
  for (int i = 0; i < 8; ++i) {
    p.push_back((i & 1) ? hi.x : lo.x);
    p.push_back((i & 2) ? hi.y : lo.y);
    p.push_back((i & 4) ? hi.z : lo.z);
  }
  const std::vector<uint32_t> idx = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
                                     2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  w.add_mesh(id, p, idx);
}

// `ssdfd --scene SCENE --listen 127.0.0.1:0 EXTRA...` as a child process
// (EXTRA may give its own --listen). address is taken from its "ssdfd:
// listening on HOST:PORT" line (empty if it did not start within
// startup_timeout_ms), health_address from "ssdfd: health on HOST:PORT" (with
// --health); stderr goes to stderr_path (or /dev/null). The destructor stops
// a still-running server with SIGTERM, then SIGKILL after 10 s, and always
// reaps it.
class SsdfdProcess {
 public:
  pid_t pid = -1;
  std::string address, health_address;
  int status = -1;  // waitpid status once reaped

  SsdfdProcess(const std::string& binary, const std::filesystem::path& scene, std::vector<std::string> extra = {},
               const std::filesystem::path& stderr_path = {}, int startup_timeout_ms = 60000) {
    std::vector<std::string> args = {binary, "--scene", scene.string()};
    bool own_listen = false;
    for (const std::string& a : extra) own_listen = own_listen || a == "--listen";
    if (!own_listen) args.insert(args.end(), {"--listen", "127.0.0.1:0"});
    args.insert(args.end(), extra.begin(), extra.end());
    int out[2];
    if (::pipe(out) != 0) throw std::runtime_error("pipe failed");
    pid = ::fork();
    if (pid < 0) throw std::runtime_error("fork failed");
    if (pid == 0) {
      ::dup2(out[1], 1);
      int err = stderr_path.empty() ? ::open("/dev/null", O_WRONLY)
                                    : ::open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(err, 2);
      ::close(out[0]);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      _exit(127);
    }
    ::close(out[1]);
    // Start-up loads the scene and compiles the kernels before the line.
    static constexpr const char* kPrefix = "ssdfd: listening on ";
    std::string line;
    char c;
    pollfd p{out[0], POLLIN, 0};
    while (::poll(&p, 1, startup_timeout_ms) == 1 && ::read(out[0], &c, 1) == 1) {
      if (c != '\n') {
        line += c;
        continue;
      }
      static constexpr const char* kHealth = "ssdfd: health on ";
      if (line.rfind(kHealth, 0) == 0) health_address = line.substr(std::strlen(kHealth));
      if (line.rfind(kPrefix, 0) == 0) {
        address = line.substr(std::strlen(kPrefix));
        break;
      }
      line.clear();
    }
    ::close(out[0]);
  }
  ~SsdfdProcess() {
    if (pid <= 0 || status >= 0) return;
    ::kill(pid, SIGTERM);
    for (int i = 0; i < 1000; ++i) {
      if (::waitpid(pid, &status, WNOHANG) == pid) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  SsdfdProcess(const SsdfdProcess&) = delete;
  SsdfdProcess& operator=(const SsdfdProcess&) = delete;

  // Sends `sig`, reaps the server; its exit code (128 + signal if killed).
  int terminate(int sig = SIGTERM) {
    ::kill(pid, sig);
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
};

}  // namespace ssdf_test
