// Integration: the client library and the ssdf-client CLI against the real
// ssdfd (SSDF_BIN_DIR) on an ephemeral loopback port, serving a small package
// written here (two unit boxes 0.3 m apart along x), rendered on llvmpipe.
#include <client/camera.hpp>
#include <client/client.hpp>
#include <client/outputs.hpp>

#include <vgr/format/npy.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/format/dynamics.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>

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

namespace {

using ssdf_test::add_box;

const fs::path& work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("ssdf_client_test_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

const fs::path& scene_dir() {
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

client::ConnectOptions opts(const Server& s) {
  client::ConnectOptions o;
  o.address = s.address;
  return o;
}

Server& shared_server() {
  static Server s;
  return s;
}

struct CmdResult {
  int code = -1;
  std::string out, err;
};

// Runs a shell command, capturing stdout and stderr.
CmdResult sh(const std::string& cmd) {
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

std::string cli() { return std::string(SSDF_BIN_DIR) + "/ssdf-client"; }
std::string cli(const Server& s) { return cli() + " --quiet --server " + s.address; }

protocol::CameraMsg test_camera(int size = 48) {
  protocol::CameraMsg c;
  c.position = {0.65f, 2.0f, 4.0f};
  c.target = {0.65f, 0.0f, 0.0f};
  c.near = 0.05f;
  c.far = 100.0f;
  c.width = c.height = size;
  return c;
}

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << text;
  return p;
}

fs::path camera_file(int size = 48) { return write_file("camera.json", client::camera_to_json(test_camera(size))); }

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
}

int free_port() {  // bound then closed: nothing listens there afterwards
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

}  // namespace

TEST(ClientCli, UsageAndUnreachableServer) {
  EXPECT_EQ(sh(cli() + " --help").code, 0);
  EXPECT_EQ(sh(cli()).code, 2);  // no subcommand
  EXPECT_EQ(sh(cli() + " render --kernel nonsense").code, 2);
  EXPECT_EQ(sh(cli() + " bogus").code, 2);
  const std::string addr = "127.0.0.1:" + std::to_string(free_port());
  CmdResult r = sh(cli() + " --server " + addr + " info");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "ssdf-client: cannot connect to " + addr + ": connection refused\n");
  r = sh(cli() + " --server nonsense info");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("nonsense"), std::string::npos) << r.err;
}

TEST(ClientCli, InfoAndPoint) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  CmdResult r = sh(cli(s) + " info");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["objects"].size(), 2u);
  EXPECT_EQ(j["objects"][1]["name"], "box_b");
  EXPECT_EQ(j["objects"][0]["triangles"], 12);
  EXPECT_EQ(fs::path(j["scene_dir"].get<std::string>()), scene_dir());

  // (0.7, 0, 0): 0.1 m from box B (closest point x = 0.8), 0.2 m from A.
  r = sh(cli(s) + " point --at 0.7,0,0 --at 0,0,3");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream csv(r.out);
  std::string header, row1, row2;
  std::getline(csv, header);
  std::getline(csv, row1);
  std::getline(csv, row2);
  EXPECT_EQ(header, "x,y,z,distance_m,object_id,object_name,closest_x,closest_y,closest_z");
  EXPECT_EQ(row1.rfind("0.699999988,0,0,0.", 0), 0u) << row1;
  EXPECT_NE(row1.find(",2,\"box_b\",0.8"), std::string::npos) << row1;
  EXPECT_NE(row2.find(",1,\"box_a\","), std::string::npos) << row2;  // 2.5 m above A's top face

  const fs::path pts = write_file("points.txt", "# x y z\n0.7 0 0\n\n0.0,0.0,0.0\n");
  r = sh(cli(s) + " point --format json --exclude 2 --file " + pts.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto pj = nlohmann::json::parse(r.out);
  ASSERT_EQ(pj["points"].size(), 2u);
  EXPECT_NEAR(pj["points"][0]["distance_m"].get<double>(), 0.2, 1e-4);  // B excluded: A's face at x = 0.5
  EXPECT_EQ(pj["points"][0]["object_id"], 1);
  EXPECT_NEAR(pj["points"][1]["distance_m"].get<double>(), 0.5, 1e-4);

  const fs::path bad = write_file("bad_points.txt", "1 2\n");
  r = sh(cli(s) + " point --file " + bad.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("bad_points.txt:1: expected three numbers"), std::string::npos) << r.err;
  EXPECT_EQ(sh(cli(s) + " point").code, 2);
}

TEST(ClientCli, RenderWritesTheSameFilesAsSsdfRender) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const fs::path cam = camera_file(48);
  const fs::path out = work_dir() / "render_client";
  CmdResult r = sh(cli(s) + " render --camera " + cam.string() + " --kernel grid --radius 0.5 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto dist = vgr::npy::read(out / "distance.npy");
  ASSERT_EQ(dist.width, 48);
  ASSERT_EQ(dist.height, 48);
  const auto ids = vgr::npy::read(out / "nearest_id.npy");
  EXPECT_EQ(ids.dtype, "<u4");
  std::ifstream png(out / "color.png", std::ios::binary);
  char magic[8] = {};
  png.read(magic, 8);
  EXPECT_EQ(std::memcmp(magic, "\x89PNG\r\n\x1a\n", 8), 0);
  std::ifstream st(out / "stats.json");
  const auto stats = nlohmann::json::parse(st);
  EXPECT_EQ(stats["kernel"], "grid");
  size_t finite = 0;
  for (float v : dist.as_float()) finite += std::isfinite(v) ? 1 : 0;
  EXPECT_GT(finite, 0u);  // the 0.3 m gap is inside D = 0.5

  const std::string render_bin = std::string(SSDF_BIN_DIR) + "/ssdf-render";
  if (!fs::exists(render_bin)) {
    std::printf("note: %s not built; client == ssdf-render comparison skipped\n", render_bin.c_str());
    return;
  }
  const fs::path ref = work_dir() / "render_local";
  r = sh(render_bin + " --quiet --scene " + scene_dir().string() + " --camera " + cam.string() +
         " --kernel grid --radius 0.5 --out " + ref.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(same_bits(dist.as_float(), vgr::npy::read(ref / "distance.npy").as_float()));
  EXPECT_EQ(ids.as_uint32(), vgr::npy::read(ref / "nearest_id.npy").as_uint32());
}

// The clearance report against what the images imply: A(x) from query-set
// renders (pixels of query set {k} are exactly those whose visible object is
// k), n(x) and d(x) from the plain render.
TEST(ClientLibrary, ClearanceReportEqualsWhatTheDistanceImageImplies) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
  const protocol::SceneInfo si = c.scene_info();
  protocol::RenderRequest req;
  req.camera = test_camera(48);
  req.kernel = "grid";
  req.radius_m = 0.5f;
  req.threshold_m = 0.4f;
  const client::RenderOutput all = c.render(req);
  std::vector<uint32_t> visible(all.distance.pixels.size(), 0);
  for (uint32_t k : {1u, 2u}) {
    protocol::RenderRequest q = req;
    q.query_set = {k};
    const client::RenderOutput only = c.render(q);
    for (size_t i = 0; i < visible.size(); ++i)
      if (!std::isnan(only.distance.pixels[i])) visible[i] = k;
  }
  struct Truth {
    float min = INFINITY;
    int px = -1, py = -1;
    uint64_t pixels = 0;
  };
  std::map<std::pair<uint32_t, uint32_t>, Truth> truth;
  uint64_t under = 0;
  for (size_t i = 0; i < visible.size(); ++i) {
    const float d = all.distance.pixels[i];
    if (!(std::isfinite(d) && d < req.threshold_m)) continue;
    ++under;
    Truth& t = truth[{visible[i], all.nearest_id.pixels[i]}];
    ++t.pixels;
    if (d < t.min) {
      t.min = d;
      t.px = int(i % 48);
      t.py = int(i / 48);
    }
  }
  ASSERT_GT(under, 0u);
  const client::ClearanceReport rep = client::clearance_report(c, req.camera, all, req.threshold_m, &si);
  EXPECT_EQ(rep.pixels_under, under);
  EXPECT_EQ(rep.pixels_unresolved, 0u);
  ASSERT_EQ(rep.pairs.size(), truth.size());
  for (const auto& p : rep.pairs) {
    auto it = truth.find({p.a, p.b});
    ASSERT_NE(it, truth.end()) << p.a << "," << p.b;
    EXPECT_EQ(p.min_m, it->second.min);
    EXPECT_EQ(p.pixels, it->second.pixels);
    EXPECT_EQ(all.distance.at(p.pixel_x, p.pixel_y), it->second.min);
    EXPECT_EQ(p.name_a, p.a == 1 ? "box_a" : "box_b");
    // The witness point lies on the visible box's surface.
    const float lo = p.a == 1 ? -0.5f : 0.8f, hi = p.a == 1 ? 0.5f : 1.8f;
    EXPECT_GE(p.world[0], lo - 1e-3f);
    EXPECT_LE(p.world[0], hi + 1e-3f);
    EXPECT_NEAR(std::max({std::abs(p.world[1]), std::abs(p.world[2]), std::abs(p.world[0] - 0.5f * (lo + hi))}),
                0.5f, 1e-3f);
  }
  // CSV: header + one row per pair.
  const std::string csv = client::clearance_csv(rep);
  EXPECT_EQ(size_t(std::count(csv.begin(), csv.end(), '\n')), rep.pairs.size() + 1);
}

TEST(ClientLibrary, DeadlineCancellationAndAsync) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
  protocol::RenderRequest big;
  big.camera = test_camera(256);
  big.kernel = "random";
  big.samples = 512;
  big.radius_m = 0.5f;
  client::CallOptions quick;
  quick.timeout_ms = 1;
  try {
    c.render(big, quick);
    ADD_FAILURE() << "a 256^2 render answered within 1 ms";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Timeout) << e.what();
  }
  client::CallOptions cancelled;
  cancelled.cancel = client::CancelToken();
  cancelled.cancel->cancel();
  try {
    c.render(big, cancelled);
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Cancelled) << e.what();
  }
  // The connection is still in step: late answers of both were dropped.
  protocol::RenderRequest small;
  small.camera = test_camera(16);
  small.radius_m = 0.5f;
  EXPECT_EQ(c.render(small).distance.pixels.size(), 256u);

  // Async: two submits; the second supersedes the first if it was still queued.
  const uint64_t a = c.submit_render(big), b = c.submit_render(small);
  std::map<uint64_t, bool> answers;
  while (answers.size() < 2) {
    auto ans = c.poll(60000);
    ASSERT_TRUE(ans.has_value());
    if (!ans->ok()) {
      const auto& e = std::get<client::Error>(ans->result);
      EXPECT_TRUE(e.code() == protocol::ErrorCode::Superseded) << e.what();
    }
    answers[ans->request_id] = ans->ok();
  }
  EXPECT_TRUE(answers.count(a) && answers.count(b));
  EXPECT_TRUE(answers[b]);
  EXPECT_EQ(c.outstanding(), 0u);
}

TEST(ClientCli, WrongTokenAndMissingCamera) {
  const fs::path token = write_file("token", "s3cret\n");
  const fs::path wrong = write_file("wrong_token", "guess\n");
  Server s({"--token-file", token.string()});
  ASSERT_FALSE(s.address.empty());
  CmdResult r = sh(cli(s) + " --token-file " + wrong.string() + " info");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "ssdf-client: server " + s.address + " refused the token (wrong token)\n");
  r = sh(cli(s) + " info");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("refused the token (none given; use --token-file)"), std::string::npos) << r.err;
  r = sh(cli(s) + " --token-file " + (work_dir() / "no_such_token").string() + " info");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no_such_token: cannot read"), std::string::npos) << r.err;
  EXPECT_EQ(sh(cli(s) + " --token-file " + token.string() + " info").code, 0);
  // The test scene has no cameras/default.json: --camera is required.
  r = sh(cli(s) + " --token-file " + token.string() + " render --out " + (work_dir() / "nocam").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--camera is required"), std::string::npos) << r.err;
}

// parse_path must refuse `text` with a message containing `what`.
static void fails_with(const std::string& text, const std::string& what) {
  try {
    client::parse_path(text, "p.json");
  } catch (const client::Error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "accepted: " << text;
}

TEST(CameraPath, KeyframesSplineAndSlerp) {
  // Two keyframes: the camera orbits a quarter turn about +Y while moving.
  const std::string text = R"({"fps":4,"keyframes":[
    {"t":0,"camera":{"position":[0,0,5],"target":[0,0,0],"width":32,"height":24}},
    {"t":1,"camera":{"position":[5,0,0],"target":[0,0,0]}}]})";
  const auto frames = client::parse_path(text, "p.json");
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_EQ(frames[0].camera.width, 32);
  EXPECT_NEAR(frames[0].camera.position[2], 5.0f, 1e-5f);
  EXPECT_NEAR(frames[4].camera.position[0], 5.0f, 1e-5f);
  EXPECT_NEAR(frames[4].camera.target[0], 0.0f, 1e-4f);
  EXPECT_DOUBLE_EQ(frames[2].time, 0.5);
  // Midway: slerp gives the view direction rotated by 45 degrees.
  const auto& m = frames[2].camera;
  const float fx = m.target[0] - m.position[0], fz = m.target[2] - m.position[2];
  EXPECT_NEAR(std::atan2(-fx, -fz), float(M_PI) / 4.0f, 1e-4f);  // forward (-1,0,-1)/sqrt2
  // Two keyframes: the spline is the Hermite cubic with chord tangents, i.e.
  // the straight line here.
  EXPECT_NEAR(m.position[0], 2.5f, 1e-5f);
  EXPECT_NEAR(m.position[2], 2.5f, 1e-5f);

  fails_with("{\"fps\":30,", "p.json: not valid JSON");
  fails_with(R"({"keyframes":[]})", "p.json: fps: missing");
  fails_with(R"({"fps":30,"keyframes":[{"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]}},
                                        {"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]}}]})",
             "p.json: keyframes[1].t: must increase");
  fails_with(R"({"frames":[{"camera":{"position":[0,0,5],"target":[0,0,5]}}]})",
             "p.json: frames[0].camera.target: equals position");
  fails_with(R"({"frames":[{"time":0}]})", "p.json: frames[0].camera: missing");
}

TEST(CameraPath, ObjectPosesInFramesAndKeyframes) {
  // Keyframes: translation linear, rotation slerp (90 degrees about +Z over the segment).
  const float h = std::sqrt(0.5f);
  const std::string text = R"({"fps":2,"keyframes":[
    {"t":0,"camera":{"position":[0,0,5],"target":[0,0,0]},"objects":[{"id":2,"translation":[0,0,0]}]},
    {"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]},
     "objects":[{"id":2,"translation":[1,2,0],"rotation":[)" + std::to_string(h) + ",0,0," + std::to_string(h) + R"(]}]}]})";
  const auto frames = client::parse_path(text, "p.json");
  ASSERT_EQ(frames.size(), 3u);
  ASSERT_EQ(frames[1].objects.size(), 1u);
  const std::array<float, 16>& m = frames[1].objects.at(2);
  EXPECT_NEAR(m[12], 0.5f, 1e-5f);  // translation column
  EXPECT_NEAR(m[13], 1.0f, 1e-5f);
  EXPECT_NEAR(m[14], 0.0f, 1e-6f);
  EXPECT_NEAR(m[0], std::cos(float(M_PI) / 4.0f), 1e-4f);  // 45 degrees about +Z midway
  EXPECT_NEAR(m[1], std::sin(float(M_PI) / 4.0f), 1e-4f);
  EXPECT_NEAR(m[10], 1.0f, 1e-5f);
  EXPECT_NEAR(m[15], 1.0f, 0.0f);
  EXPECT_NEAR(frames[2].objects.at(2)[0], 0.0f, 1e-4f);
  // Explicit frames take a matrix as given; a frame without "objects" lists none.
  const auto ex = client::parse_path(R"({"frames":[
    {"camera":{"position":[0,0,5],"target":[0,0,0]},"objects":[{"id":3,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,4,5,6,1]}]},
    {"camera":{"position":[0,0,5],"target":[0,0,0]}}]})", "p.json");
  ASSERT_EQ(ex.size(), 2u);
  EXPECT_EQ(ex[0].objects.at(3)[14], 6.0f);
  EXPECT_TRUE(ex[1].objects.empty());

  const std::string cam = R"("camera":{"position":[0,0,5],"target":[0,0,0]})";
  fails_with(R"({"fps":1,"keyframes":[{"t":0,)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0]}]},{"t":1,)" + cam + "}]}",
             "p.json: keyframes[1].objects: object 2 is in keyframes[0] but not here");
  fails_with(R"({"fps":1,"keyframes":[{"t":0,)" + cam + R"(,"objects":[{"id":2,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]}]}]})",
             "keyframes[0].objects[0].matrix: keyframes interpolate");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0],"rotation":[2,0,0,0]}]}]})",
             "frames[0].objects[0].rotation: must be a unit quaternion");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0]},{"id":2,"translation":[1,0,0]}]}]})",
             "frames[0].objects[1].id: object 2 listed twice");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":0,"translation":[0,0,0]}]}]})", "frames[0].objects[0].id");
}

TEST(ClientCli, FlythroughWithResumeAfterAKilledRun) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  nlohmann::json frames = nlohmann::json::array();
  for (int k = 0; k < 8; ++k) {
    nlohmann::json cam = nlohmann::json::parse(client::camera_to_json(test_camera(64)));
    cam["position"][0] = 0.65f + 0.1f * float(k);
    frames.push_back({{"camera", cam}});
  }
  const fs::path path = write_file("path.json", nlohmann::json({{"frames", frames}}).dump());
  const fs::path out = work_dir() / "fly";
  const std::string cmd = cli(s) + " flythrough --path " + path.string() +
                          " --kernel random --samples 512 --radius 0.5 --threshold 400 --out " + out.string();

  // Kill the first run once two frames are on disk.
  pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + cmd + " >/dev/null 2>&1").c_str(), nullptr);
    _exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(out / "frame_00001" / "stats.json") &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ::kill(pid, SIGKILL);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(fs::exists(out / "frame_00000" / "stats.json"));
  const bool finished_anyway = fs::exists(out / "frames.csv");
  EXPECT_FALSE(finished_anyway) << "the first run finished before it was killed";
  const auto stamp = fs::last_write_time(out / "frame_00000" / "distance.npy");
  const auto before = vgr::npy::read(out / "frame_00000" / "distance.npy").as_float();

  CmdResult r = sh(cmd + " --resume");
  ASSERT_EQ(r.code, 0) << r.err;
  if (!finished_anyway) {
    EXPECT_NE(r.out.find(" resumed)"), std::string::npos) << r.out;
  }
  EXPECT_EQ(r.out.find(" 0 resumed"), std::string::npos) << r.out;
  EXPECT_EQ(fs::last_write_time(out / "frame_00000" / "distance.npy"), stamp);  // not redone
  EXPECT_TRUE(same_bits(before, vgr::npy::read(out / "frame_00000" / "distance.npy").as_float()));

  std::ifstream csv(out / "frames.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "frame,ms,min_distance_m,object_a,object_b,pixels_under_threshold,complete");
  int rows = 0;
  double worst = INFINITY;
  while (std::getline(csv, line)) {
    EXPECT_EQ(line.rfind(std::to_string(rows) + ",", 0), 0u) << line;
    EXPECT_NE(line.find(",true"), std::string::npos) << line;
    worst = std::min(worst, std::stod(line.substr(line.find(',', line.find(',') + 1) + 1)));
    ++rows;
  }
  EXPECT_EQ(rows, 8);
  for (int k = 0; k < 8; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d", k);
    EXPECT_TRUE(client::render_files_complete(out / name)) << name;
    EXPECT_TRUE(fs::exists(out / name / "clearance.json")) << name;
  }
  EXPECT_NE(r.out.find("worst frame"), std::string::npos) << r.out;
  EXPECT_LT(worst, 0.4);
  // Whole-run clearance: the minimum over frames per pair equals the frames' minimum.
  std::ifstream cj(out / "clearance.json");
  const auto clear = nlohmann::json::parse(cj);
  ASSERT_FALSE(clear["pairs"].empty());
  EXPECT_FLOAT_EQ(clear["pairs"][0]["min_distance_m"].get<float>(), float(worst));

  // Malformed path file: exit 1 naming the file.
  const fs::path bad = write_file("bad_path.json", R"({"fps":30,"keyframes":[{"t":0}]})");
  r = sh(cli(s) + " flythrough --path " + bad.string() + " --out " + (work_dir() / "fly_bad").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("bad_path.json: keyframes[0].camera: missing"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(work_dir() / "fly_bad"));
}

// `move`: the server keeps the pose per session, so the command sets it and
// renders in one session. Rotating the cube B 90 degrees about the centre of
// its bounds must give back the same image (pivot = bounds centre), a
// translation towards A must shrink the minimum distance by about the offset,
// and unknown objects / malformed matrices are usage errors.
TEST(ClientCli, MoveRendersTheMovedObjectInItsOwnSession) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const fs::path cam = camera_file(96);
  const std::string common = " --camera " + cam.string() + " --kernel grid --radius 0.5 --out ";
  const fs::path rest = work_dir() / "move_rest", turned = work_dir() / "move_turned", moved = work_dir() / "move_moved";
  CmdResult r = sh(cli(s) + " render" + common + rest.string());
  ASSERT_EQ(r.code, 0) << r.err;
  r = sh(cli(s) + " move --object 2 --rotate-deg 0,0,90" + common + turned.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("moved box_b (2)"), std::string::npos) << r.out;
  const auto d_rest = vgr::npy::read(rest / "distance.npy").as_float();
  const auto d_turned = vgr::npy::read(turned / "distance.npy").as_float();
  ASSERT_EQ(d_rest.size(), d_turned.size());
  size_t differ = 0;
  for (size_t i = 0; i < d_rest.size(); ++i) {
    const bool both_nan = std::isnan(d_rest[i]) && std::isnan(d_turned[i]);
    const bool same_inf = std::isinf(d_rest[i]) && std::isinf(d_turned[i]);
    if (!both_nan && !same_inf && !(std::abs(d_rest[i] - d_turned[i]) <= 1e-4f)) ++differ;
  }
  EXPECT_LE(differ, d_rest.size() / 200) << "a cube turned about its centre should look the same";

  r = sh(cli(s) + " move --object 2 --translate -0.1,0,0" + common + moved.string());
  ASSERT_EQ(r.code, 0) << r.err;
  auto min_of = [](const fs::path& dir) {
    std::ifstream f(dir / "stats.json");
    return nlohmann::json::parse(f)["min_distance"]["m"].get<double>();
  };
  const double m_rest = min_of(rest), m_moved = min_of(moved);
  EXPECT_NEAR(m_rest - m_moved, 0.1, 0.03) << m_rest << " -> " << m_moved;
  // The move stayed in that command's session: a plain render is the rest pose again.
  const fs::path again = work_dir() / "move_again";
  ASSERT_EQ(sh(cli(s) + " render" + common + again.string()).code, 0);
  EXPECT_TRUE(same_bits(d_rest, vgr::npy::read(again / "distance.npy").as_float()));

  r = sh(cli(s) + " move --object 9 --translate 1,0,0" + common + (work_dir() / "move_bad").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("object 9 is not in the scene"), std::string::npos) << r.err;
  r = sh(cli(s) + " move --object 2 --matrix 1,0,0" + common + (work_dir() / "move_bad").string());
  EXPECT_EQ(r.code, 2) << r.err;
  r = sh(cli(s) + " move --object 2 --reset --translate 1,0,0" + common + (work_dir() / "move_bad").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("give one of"), std::string::npos) << r.err;
  r = sh(cli(s) + " move --object 2 --matrix 1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,2" + common + (work_dir() / "move_bad").string());
  EXPECT_EQ(r.code, 1);  // the server refuses it
  EXPECT_NE(r.err.find("affine"), std::string::npos) << r.err;
}

// A flythrough with per-frame object poses: frames 0 and 2 move B, frame 1
// lists nothing, so B is back in its own pose there (the client resets it).
TEST(ClientCli, FlythroughPosesObjectsPerFrame) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const auto cam = nlohmann::json::parse(client::camera_to_json(test_camera(64)));
  const nlohmann::json moved = {{{"id", 2}, {"translation", {-0.1, 0.0, 0.0}}}};
  const nlohmann::json frames = {{{"camera", cam}, {"objects", moved}}, {{"camera", cam}}, {{"camera", cam}, {"objects", moved}}};
  const fs::path path = write_file("pose_path.json", nlohmann::json({{"frames", frames}}).dump());
  const fs::path out = work_dir() / "fly_pose", rest = work_dir() / "fly_pose_rest";
  CmdResult r = sh(cli(s) + " flythrough --path " + path.string() + " --kernel grid --radius 0.5 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const fs::path camf = write_file("pose_cam.json", cam.dump());
  ASSERT_EQ(sh(cli(s) + " render --camera " + camf.string() + " --kernel grid --radius 0.5 --out " + rest.string()).code, 0);
  const auto f0 = vgr::npy::read(out / "frame_00000" / "distance.npy").as_float();
  const auto f1 = vgr::npy::read(out / "frame_00001" / "distance.npy").as_float();
  const auto f2 = vgr::npy::read(out / "frame_00002" / "distance.npy").as_float();
  EXPECT_TRUE(same_bits(f0, f2));
  EXPECT_FALSE(same_bits(f0, f1));
  EXPECT_TRUE(same_bits(f1, vgr::npy::read(rest / "distance.npy").as_float()));
  std::ifstream fj(out / "frame_00000" / "frame.json");
  const auto meta = nlohmann::json::parse(fj);
  ASSERT_EQ(meta["objects"].size(), 1u);
  EXPECT_EQ(meta["objects"][0]["id"], 2);
  EXPECT_NEAR(meta["objects"][0]["matrix"][12].get<double>(), -0.1, 1e-6);
  // A path naming an object the scene does not have fails before rendering.
  const nlohmann::json bad = {{{"camera", cam}, {"objects", {{{"id", 7}, {"translation", {0, 0, 0}}}}}}};
  const fs::path bad_path = write_file("pose_bad.json", nlohmann::json({{"frames", bad}}).dump());
  r = sh(cli(s) + " flythrough --path " + bad_path.string() + " --out " + (work_dir() / "fly_pose_bad").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("path frame 0: object 7 is not in the scene"), std::string::npos) << r.err;
}

// `animate`: a scene whose box B moves 0.1 m towards A over one second
// (motion file, clamped); frames at t = 0, 0.5, 1 from one camera.
TEST(ClientCli, AnimateRendersTheSceneOverTime) {
  const fs::path dir = work_dir() / "moving_scene";
  {
    data_tools::WriterOptions opt;
    opt.generator = "test_client";
    data_tools::PackageWriter w(dir, opt);
    const uint32_t a = w.add_object("box_a");
    const uint32_t b = w.add_object("box_b", vgr::ObjectKind::Dynamic);
    add_box(w, a, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f});
    add_box(w, b, {0.8f, -0.5f, -0.5f}, {1.8f, 0.5f, 0.5f});
    vgr::Motion m;
    m.object = "box_b";
    m.wrap = vgr::MotionWrap::Clamp;
    m.keys = {vgr::MotionKey{0.0, glm::vec3(0.0f), glm::quat(1, 0, 0, 0)},
              vgr::MotionKey{1.0, glm::vec3(-0.1f, 0.0f, 0.0f), glm::quat(1, 0, 0, 0)}};
    const std::string text = vgr::serialize_motion(m);
    w.add_file("motion/box_b.json", std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
    w.set_motion(b, "motion/box_b.json");
    w.commit();
  }
  ssdf_test::SsdfdProcess srv(std::string(SSDF_BIN_DIR) + "/ssdfd", dir, {});
  ASSERT_FALSE(srv.address.empty());
  const fs::path cam = camera_file(96), out = work_dir() / "animate";
  CmdResult r = sh(cli() + " --quiet --server " + srv.address + " animate --from 0 --to 1 --fps 2 --camera " +
                   cam.string() + " --kernel grid --radius 0.5 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  std::vector<double> mins;
  for (int k = 0; k < 3; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d", k);
    std::ifstream fj(out / name / "frame.json");
    EXPECT_DOUBLE_EQ(nlohmann::json::parse(fj)["time"].get<double>(), 0.5 * k);
    std::ifstream st(out / name / "stats.json");
    mins.push_back(nlohmann::json::parse(st)["min_distance"]["m"].get<double>());
  }
  EXPECT_GT(mins[0], mins[1]);
  EXPECT_GT(mins[1], mins[2]);
  EXPECT_NEAR(mins[0] - mins[2], 0.1, 0.03);
  EXPECT_EQ(sh(cli() + " --server " + srv.address + " animate --from 2 --to 1 --camera " + cam.string() +
               " --out " + (work_dir() / "animate_bad").string()).code, 2);
}

// The viewer under Xvfb (docs/architecture.md §8): start, show frames, screenshot, quit.
// The screenshot must be the server's colour image (legend included) pixel
// for pixel: the blit is 1:1 with rows flipped exactly once.
TEST(Viewer, ScriptedFramesUnderXvfbShowTheImageAndLegend) {
  if (std::system("command -v xvfb-run >/dev/null 2>&1") != 0) GTEST_SKIP() << "xvfb-run not installed (Debian xvfb)";
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  const fs::path cam = camera_file(96);
  const fs::path shot = work_dir() / "viewer_shot.png", ref = work_dir() / "viewer_ref";
  CmdResult r = sh("xvfb-run -a " + cli(s) + " viewer --camera " + cam.string() +
                   " --radius 0.5 --threshold 400 --show-frames 3 --screenshot " + shot.string());
  ASSERT_EQ(r.code, 0) << r.err;
  r = sh(cli(s) + " render --no-clearance --camera " + cam.string() + " --radius 0.5 --threshold 400 --out " + ref.string());
  ASSERT_EQ(r.code, 0) << r.err;
  auto load = [](const fs::path& p, int& w, int& h) {
    int n = 0;
    uint8_t* px = stbi_load(p.c_str(), &w, &h, &n, 4);
    std::vector<uint8_t> v;
    if (px) v.assign(px, px + size_t(w) * size_t(h) * 4);
    stbi_image_free(px);
    return v;
  };
  int sw = 0, sh_ = 0, rw = 0, rh = 0;
  const auto a = load(shot, sw, sh_), b = load(ref / "color.png", rw, rh);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(sw, rw);
  ASSERT_EQ(sh_, rh);
  EXPECT_GT(rh, 96);  // legend rows below the 96-row image
  EXPECT_TRUE(a == b) << "screenshot differs from the server's color.png";
  // Not blank: the image part and the legend part each have several colours.
  auto colours = [&](int y0, int y1) {
    std::set<uint32_t> c;
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < sw; ++x) {
        uint32_t v;
        std::memcpy(&v, &a[(size_t(y) * sw + x) * 4], 4);
        c.insert(v);
      }
    return c.size();
  };
  EXPECT_GE(colours(0, 96), 3u);
  EXPECT_GE(colours(96, sh_), 3u);
}

#endif  // SSDF_HAVE_SSDFD
