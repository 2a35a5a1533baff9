// Shared by the tests/client/test_*.cpp files: the client library and the
// ssdf-client CLI against the real ssdfd (SSDF_BIN_DIR) on an ephemeral
// loopback port, serving a small package written here (two unit boxes 0.3 m
// apart along x), rendered on llvmpipe. One work folder, one package and one
// shared server for the whole test executable (inline functions' statics).
#pragma once

#include <client/camera.hpp>
#include <client/client.hpp>
#include <client/outputs.hpp>

#include <vgr/format/npy.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/format/dynamics.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>


#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include "support/ssdfd_process.hpp"

#ifdef SSDF_HAVE_SSDFD

namespace fs = std::filesystem;

namespace client_test {

using ssdf_test::add_box;

inline const fs::path& work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("ssdf_client_test_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

inline const fs::path& scene_dir() {
  static const fs::path dir = [] {
    fs::path d = work_dir() / "scene";
    data_tools::WriterOptions opt;
    opt.generator = "test_client";
    data_tools::PackageWriter w(d, opt);
    uint32_t a = w.add_object("box_a");
    uint32_t b = w.add_object("box_b");
    add_box(w, a, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f});
    add_box(w, b, {0.8f, -0.5f, -0.5f}, {1.8f, 0.5f, 0.5f});
    w.commit();
    return d;
  }();
  return dir;
}

// ssdfd as a child process (tests/support/ssdfd_process.hpp).
struct Server : ssdf_test::SsdfdProcess {
  explicit Server(std::vector<std::string> extra = {})
      : SsdfdProcess(std::string(SSDF_BIN_DIR) + "/ssdfd", scene_dir(), std::move(extra)) {}
};

inline client::ConnectOptions opts(const Server& s) {
  client::ConnectOptions o;
  o.address = s.address;
  return o;
}

inline Server& shared_server() {
  static Server s;
  return s;
}

struct CmdResult {
  int code = -1;
  std::string out, err;
};

// Runs a shell command, capturing stdout and stderr.
inline CmdResult sh(const std::string& cmd) {
  static int n = 0;
  const fs::path o = work_dir() / ("cmd_" + std::to_string(n) + ".out");
  const fs::path e = work_dir() / ("cmd_" + std::to_string(n++) + ".err");
  const int rc = std::system((cmd + " >" + o.string() + " 2>" + e.string()).c_str());
  CmdResult r;
  r.code = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
  std::ifstream fo(o), fe(e);
  r.out.assign(std::istreambuf_iterator<char>(fo), {});
  r.err.assign(std::istreambuf_iterator<char>(fe), {});
  return r;
}

inline std::string cli() { return std::string(SSDF_BIN_DIR) + "/ssdf-client"; }
inline std::string cli(const Server& s) { return cli() + " --quiet --server " + s.address; }

inline protocol::CameraMsg test_camera(int size = 48) {
  protocol::CameraMsg c;
  c.position = {0.65f, 2.0f, 4.0f};
  c.target = {0.65f, 0.0f, 0.0f};
  c.near = 0.05f;
  c.far = 100.0f;
  c.width = c.height = size;
  return c;
}

inline fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << text;
  return p;
}

inline fs::path camera_file(int size = 48) { return write_file("camera.json", client::camera_to_json(test_camera(size))); }

inline bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
}

inline int free_port() {  // bound then closed: nothing listens there afterwards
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

}  // namespace client_test

#endif  // SSDF_HAVE_SSDFD
