// Integration: the real ssdfd binary (SSDF_BIN_DIR "/ssdfd") on an ephemeral
// loopback port, serving a small package written here from analytic
// geometry (two unit boxes 0.3 m apart) with the real renderer on llvmpipe.
#include <protocol/sync_client.hpp>

#include <data_tools/package_writer.hpp>
#include <vgr/format/package.hpp>
#include <vgr/memory_budget.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <vgr/format/npy.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <random>
#include <set>
#include <atomic>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "support/http_get.hpp"
#include "support/ssdfd_process.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace protocol;
namespace fs = std::filesystem;

namespace {

using ssdf_test::add_box;

const fs::path& scene_dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("ssdfd_test_scene_" + std::to_string(::getpid()));
    fs::remove_all(d);
    data_tools::WriterOptions opt;
    opt.generator = "test_ssdfd";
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

// The real binary (tests/support/ssdfd_process.hpp) with its stderr kept
// in a log file for failure messages.
fs::path next_log_path() {
  static int n = 0;
  return fs::temp_directory_path() / ("ssdfd_test_" + std::to_string(::getpid()) + "_" + std::to_string(n++) + ".log");
}

struct Ssdfd : ssdf_test::SsdfdProcess {
  fs::path log;

  explicit Ssdfd(std::vector<std::string> extra = {}, fs::path log_path = next_log_path())
      : SsdfdProcess(std::string(SSDF_BIN_DIR) + "/ssdfd", scene_dir(), std::move(extra), log_path),
        log(std::move(log_path)) {
    if (address.empty()) ADD_FAILURE() << "ssdfd did not start; log:\n" << log_text();
  }
  ~Ssdfd() {
    if (pid > 0 && status < 0) {
      ::kill(pid, SIGKILL);  // a test that wants a clean stop calls terminate()
      ::waitpid(pid, &status, 0);
    }
    fs::remove(log);
  }
  std::string log_text() const {
    std::ifstream f(log);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  SyncClient client(const std::string& token = {}) {
    SyncClient c = SyncClient::connect(address);
    auto w = c.hello(token);
    EXPECT_EQ(w.index(), 0u) << (w.index() ? std::get<1>(w).message : "");
    return c;
  }
};

int run_ssdfd(const std::string& args) {
  const std::string cmd = std::string(SSDF_BIN_DIR) + "/ssdfd " + args + " >/dev/null 2>&1";
  int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

RenderRequest view(int size = 64, float dx = 0.0f) {
  RenderRequest r;
  r.camera.position = {0.65f + dx, 2.0f, 4.0f};
  r.camera.target = {0.65f, 0.0f, 0.0f};
  r.camera.width = size;
  r.camera.height = size;
  r.camera.near = 0.05f;
  r.camera.far = 100.0f;
  r.kernel = "grid";
  r.radius_m = 0.5f;
  return r;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
}

// The in-process twin of a grid request made by view(): same camera, D and
// samples, defaults for the rest (as ssdfd fills them).
vgr::RenderRequest in_process(const RenderRequest& req) {
  vgr::RenderRequest local;
  local.camera.position = {req.camera.position[0], req.camera.position[1], req.camera.position[2]};
  local.camera.target = {req.camera.target[0], req.camera.target[1], req.camera.target[2]};
  local.camera.width = req.camera.width;
  local.camera.height = req.camera.height;
  local.camera.near = req.camera.near;
  local.camera.far = req.camera.far;
  local.params.kernel = ssdf::KernelType::Grid;
  local.params.samples = req.samples;
  local.params.radius_m = req.radius_m;
  return local;
}

RenderResult must_render(SyncClient& c, const RenderRequest& r) {
  auto res = c.render(r);
  if (res.index() != 0) {
    ADD_FAILURE() << "render failed: " << std::get<1>(res).message;
    return {};
  }
  return std::move(std::get<0>(res));
}

ErrorCode code_of(const Frame& f) {
  if (f.type() != MessageType::Error) return ErrorCode::None;
  return decode_error(f).value().code;
}

}  // namespace

TEST(Ssdfd, CommandLineContract) {
  EXPECT_EQ(run_ssdfd("--help"), 0);
  EXPECT_EQ(run_ssdfd(""), 2);                                      // --scene missing
  EXPECT_EQ(run_ssdfd("--scene " + scene_dir().string() + " --listen 0.0.0.0:0"), 2);  // no token
  EXPECT_EQ(run_ssdfd("--scene " + scene_dir().string() + " --listen nonsense"), 2);
  EXPECT_EQ(run_ssdfd("--scene /nonexistent/scene --listen 127.0.0.1:0"), 1);
}

TEST(Ssdfd, RenderMatchesInProcessRendererAndPointQueryIsExact) {
  Ssdfd d;
  ASSERT_FALSE(d.address.empty());
  SyncClient c = d.client();
  auto si = c.scene_info();
  ASSERT_EQ(si.index(), 0u);
  ASSERT_EQ(std::get<0>(si).objects.size(), 2u);
  EXPECT_EQ(std::get<0>(si).objects[1].name, "box_b");

  const RenderRequest req = view(64);
  RenderResult remote = must_render(c, req);
  ASSERT_EQ(remote.distance.size(), 64u * 64u);
  ASSERT_FALSE(remote.color_png.empty());

  // The same render in-process.
  vgr::Package pkg = vgr::Package::open(scene_dir());
  ssdf::GlContext ctx;
  vgr::SceneRenderer renderer(pkg, ctx);
  vgr::RenderRequest local = in_process(req);
  vgr::RenderResult ref = renderer.render(local);
  EXPECT_TRUE(same_bits(remote.distance, ref.distance));
  EXPECT_EQ(remote.nearest_id, ref.nearest_id);
  // The scene really has a gap of 0.3 m < D between the boxes.
  size_t finite = 0;
  for (float v : remote.distance) finite += std::isfinite(v) ? 1 : 0;
  EXPECT_GT(finite, 0u);

  // And the same inputs through the offline ssdf-render CLI (docs/architecture.md §9).
  if (fs::exists(std::string(SSDF_BIN_DIR) + "/ssdf-render")) {
    const fs::path out = fs::temp_directory_path() / ("ssdfd_rt_" + std::to_string(::getpid()));
    fs::create_directories(out);
    std::ofstream(out / "camera.json") << ssdf::camera_to_json(local.camera);
    const std::string cmd = std::string(SSDF_BIN_DIR) + "/ssdf-render --scene " + scene_dir().string() +
                            " --camera " + (out / "camera.json").string() + " --kernel grid --radius 0.5 --out " +
                            out.string() + " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    vgr::npy::Array npy = vgr::npy::read(out / "distance.npy");
    ASSERT_EQ(npy.width, 64);
    ASSERT_EQ(npy.height, 64);
    EXPECT_TRUE(same_bits(remote.distance, npy.as_float()));
    EXPECT_EQ(remote.nearest_id, vgr::npy::read(out / "nearest_id.npy").as_uint32());
    fs::remove_all(out);
  } else {
    // A full build always has it; a targeted `ninja test_server` may not.
    std::printf("note: %s/ssdf-render not built; ssdfd == ssdf-render comparison skipped\n", SSDF_BIN_DIR);
  }

  // Point query: (0.7, 0, 0) is 0.2 m from box A and 0.1 m from box B.
  PointQuery q;
  q.points = {{0.7f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}};
  q.exclude_object = 0;
  auto pq = c.point_query(q);
  ASSERT_EQ(pq.index(), 0u) << std::get<1>(pq).message;
  const PointQueryResult& p = std::get<0>(pq);
  ASSERT_EQ(p.distance.size(), 2u);
  EXPECT_NEAR(p.distance[0], 0.1f, 1e-3f);
  EXPECT_EQ(p.object_id[0], 2u);
  EXPECT_NEAR(p.closest[0][0], 0.8f, 1e-3f);
  EXPECT_NEAR(p.distance[1], 0.5f, 1e-3f);  // centre of box A: 0.5 m to its own faces
  EXPECT_EQ(p.object_id[1], 1u);
  EXPECT_EQ(d.terminate(), 0) << d.log_text();
}

// Moving box B 0.1 m towards A through the protocol: the render equals the
// in-process renderer with the same object transform bit for bit, the point
// query follows the pose, and another session still sees the rest pose.
TEST(Ssdfd, ObjectTransformAndAnimationTimeFollowTheSession) {
  Ssdfd d;
  ASSERT_FALSE(d.address.empty());
  SyncClient c = d.client(), other = d.client();
  const RenderRequest req = view(48);
  const RenderResult rest = must_render(c, req);
  const std::array<float, 16> towards_a{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -0.1f, 0, 0, 1};
  SetObjectTransform t{2, towards_a};
  c.send(encode(101, t));
  Frame ack = c.receive(5000);
  ASSERT_EQ(ack.type(), MessageType::Ack) << (ack.type() == MessageType::Error ? decode_error(ack).value().message : "");
  c.send(encode(102, SetAnimationTime{1.5}));
  ASSERT_EQ(c.receive(5000).type(), MessageType::Ack);
  const RenderResult moved = must_render(c, req);
  EXPECT_FALSE(same_bits(rest.distance, moved.distance));

  vgr::Package pkg = vgr::Package::open(scene_dir());
  ssdf::GlContext ctx;
  vgr::SceneRenderer renderer(pkg, ctx);
  vgr::RenderRequest local = in_process(req);
  local.time = 1.5;
  local.object_transforms[2] = glm::mat4(1.0f);
  local.object_transforms[2][3] = glm::vec4(-0.1f, 0.0f, 0.0f, 1.0f);
  const vgr::RenderResult ref = renderer.render(local);
  EXPECT_TRUE(same_bits(moved.distance, ref.distance));
  EXPECT_EQ(moved.nearest_id, ref.nearest_id);

  // (0.6, 0, 0), excluding A: B's face is at 0.8 at rest, 0.7 moved.
  PointQuery q;
  q.points = {{0.6f, 0.0f, 0.0f}};
  q.exclude_object = 1;
  auto pm = c.point_query(q);
  ASSERT_EQ(pm.index(), 0u) << std::get<1>(pm).message;
  EXPECT_NEAR(std::get<0>(pm).distance[0], 0.1f, 1e-4f);
  EXPECT_NEAR(std::get<0>(pm).closest[0][0], 0.7f, 1e-4f);
  auto pr = other.point_query(q);
  ASSERT_EQ(pr.index(), 0u) << std::get<1>(pr).message;
  EXPECT_NEAR(std::get<0>(pr).distance[0], 0.2f, 1e-4f);
  EXPECT_TRUE(same_bits(must_render(other, req).distance, rest.distance));

  // Reset: back to the rest pose, bit for bit.
  SetObjectTransform reset;
  reset.object_id = 2;
  reset.reset = true;
  c.send(encode(103, reset));
  ASSERT_EQ(c.receive(5000).type(), MessageType::Ack);
  EXPECT_TRUE(same_bits(must_render(c, req).distance, rest.distance));
  EXPECT_EQ(d.terminate(), 0) << d.log_text();
}

TEST(Ssdfd, HostileInputsEachFollowedByAHealthyRequest) {
  const fs::path token = fs::temp_directory_path() / ("ssdfd_token_" + std::to_string(::getpid()));
  std::ofstream(token) << "correct horse battery\n";
  Ssdfd d({"--token-file", token.string(), "--max-frame-bytes", "65536", "--max-resolution", "2048"});
  ASSERT_FALSE(d.address.empty());
  const std::string tok = "correct horse battery";
  auto healthy = [&] {
    SyncClient c = d.client(tok);
    RenderResult r = must_render(c, view(32));
    EXPECT_EQ(r.distance.size(), 32u * 32u);
  };
  auto raw = [&](const std::vector<uint8_t>& bytes) {
    SyncClient c = SyncClient::connect(d.address);
    c.send(bytes);
    Frame f = c.receive(10000);
    EXPECT_TRUE(c.wait_closed(5000));
    return code_of(f);
  };
  EXPECT_EQ(raw({'G', 'E', 'T', ' ', '/', '\r', '\n'}), ErrorCode::BadMagic);
  healthy();
  {
    auto b = encode(1, Hello{1, 1, tok, "x"});
    b[4] = 3;  // a header version this server does not speak
    EXPECT_EQ(raw(b), ErrorCode::VersionMismatch);
  }
  healthy();
  {
    FrameHeader h;
    h.type = uint16_t(MessageType::RenderRequest);
    h.payload_length = 1u << 30;
    std::vector<uint8_t> b(kHeaderSize);
    encode_header(h, b.data());
    EXPECT_EQ(raw(b), ErrorCode::FrameTooLarge);
  }
  healthy();
  {
    SyncClient c = SyncClient::connect(d.address);
    auto b = encode(1, Hello{1, 1, tok, "x"});
    c.send_bytes(std::span<const uint8_t>(b.data(), 20));  // truncated frame, then gone
  }
  healthy();
  {
    std::mt19937 rng(3);
    std::vector<uint8_t> junk(5000);
    for (auto& x : junk) x = uint8_t(rng());
    EXPECT_NE(raw(junk), ErrorCode::None);
  }
  healthy();
  {
    SyncClient c = SyncClient::connect(d.address);
    auto w = c.hello("wrong token");
    ASSERT_EQ(w.index(), 1u);
    EXPECT_EQ(std::get<1>(w).code, ErrorCode::BadToken);
  }
  healthy();
  {
    SyncClient c = SyncClient::connect(d.address);
    c.send(encode(1, view(32)));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::Unauthenticated);
  }
  healthy();
  {
    SyncClient c = d.client(tok);
    std::vector<uint8_t> junk(100, 0x5A);
    c.send(encode_frame(MessageType::RenderRequest, 2, junk));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::VerifierFailed);
    RenderRequest r = view(32);
    r.camera.target[1] = std::nanf("");
    c.send(encode(3, r));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::InvalidValue);
    r = view(32);
    r.camera.width = 0;
    c.send(encode(4, r));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::InvalidValue);
    r = view(32);
    r.camera.width = r.camera.height = 100000;
    c.send(encode(5, r));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::InvalidValue);
    r = view(32);
    r.query_set = {7};
    c.send(encode(6, r));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::UnknownObject);
    SetObjectTransform t{1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}};
    t.matrix[15] = 2.0f;  // not affine
    c.send(encode(7, t));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::InvalidValue);
    t.object_id = 9;
    t.matrix[15] = 1.0f;
    c.send(encode(8, t));
    EXPECT_EQ(code_of(c.receive(5000)), ErrorCode::UnknownObject);
    EXPECT_EQ(must_render(c, view(32)).distance.size(), 32u * 32u);  // same session still works
  }
  healthy();
  EXPECT_EQ(d.terminate(), 0);
  fs::remove(token);
}

TEST(Ssdfd, EightClientsTimesTwentyRequestsAndGracefulShutdown) {
  Ssdfd d;
  ASSERT_FALSE(d.address.empty());
  // Reference image per client camera, rendered once.
  std::vector<std::vector<float>> ref(8);
  {
    SyncClient c = d.client();
    for (int k = 0; k < 8; ++k) ref[size_t(k)] = must_render(c, view(32, 0.05f * float(k))).distance;
  }
  std::vector<std::future<int>> done;
  for (int k = 0; k < 8; ++k)
    done.push_back(std::async(std::launch::async, [&, k] {
      SyncClient c = d.client();
      int good = 0;
      for (int i = 0; i < 20; ++i) {
        auto res = c.render(view(32, 0.05f * float(k)));
        if (res.index() == 0 && same_bits(std::get<0>(res).distance, ref[size_t(k)])) ++good;
      }
      return good;
    }));
  for (auto& f : done) EXPECT_EQ(f.get(), 20);

  // A client that disconnects mid-request does not disturb the server.
  {
    SyncClient c = d.client();
    c.send(encode(1, view(64)));
  }
  // Graceful shutdown: the render in flight is answered, then exit 0.
  SyncClient c = d.client();
  SyncClient watcher = d.client();
  c.send(encode(1, view(128)));
  for (int i = 0; i < 2000; ++i) {  // until the server has admitted it
    auto st = watcher.stats();
    if (st.index() == 0 && std::get<0>(st).json.find("\"pending_requests\":1") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ::kill(d.pid, SIGTERM);
  Frame f = c.receive(20000);
  EXPECT_EQ(f.type(), MessageType::RenderResult) << to_string(code_of(f));
  ::waitpid(d.pid, &d.status, 0);
  EXPECT_TRUE(WIFEXITED(d.status) && WEXITSTATUS(d.status) == 0) << d.log_text();
  EXPECT_NE(d.log_text().find("event=shutdown_done"), std::string::npos);
}

// Stats reports each memory budget (as configured: flags, else the shares
// of this machine's memory that --help states) and what it holds, each use
// within its budget after a render, a point query and a clearance analysis.
TEST(Ssdfd, StatsReportsTheBudgetsAndTheirUse) {
  const vgr::MemoryLimit limit = vgr::probe_memory_limit();
  const vgr::DefaultBudgets derived = vgr::default_budgets(limit);
  auto budget_of = [](const Stats& st, const std::string& name) -> const MemoryBudget* {
    for (const MemoryBudget& b : st.budgets)
      if (b.name == name) return &b;
    ADD_FAILURE() << "no budget " << name;
    return nullptr;
  };
  {
    Ssdfd d({"--gpu-budget-mb", "64", "--cache-budget-mb", "32", "--ray-bvh-mb", "16"});
    ASSERT_FALSE(d.address.empty());
    SyncClient c = d.client();
    must_render(c, view(32));
    PointQuery q;
    q.points = {{0.7f, 0.0f, 0.0f}};
    ASSERT_EQ(c.point_query(q).index(), 0u);
    ClearanceRequest cr;
    cr.threshold_m = 0.5f;
    ASSERT_EQ(c.clearance(cr).index(), 0u);
    auto sv = c.stats();
    ASSERT_EQ(sv.index(), 0u);
    const Stats& st = std::get<0>(sv);
    ASSERT_EQ(st.budgets.size(), 4u);
    const MemoryBudget *gpu = budget_of(st, "gpu"), *cache = budget_of(st, "chunk_cache"),
                       *rays = budget_of(st, "ray_bvh"), *clr = budget_of(st, "clearance_cache");
    ASSERT_TRUE(gpu && cache && rays && clr);
    EXPECT_EQ(gpu->budget_bytes, 64ull << 20);
    EXPECT_EQ(gpu->source, "--gpu-budget-mb");
    EXPECT_EQ(cache->budget_bytes, 32ull << 20);
    EXPECT_EQ(cache->source, "--cache-budget-mb");
    EXPECT_EQ(rays->budget_bytes, 16ull << 20);
    EXPECT_EQ(clr->budget_bytes, derived.clearance_cache.bytes);  // no flag: this machine's share
    EXPECT_EQ(clr->source, derived.clearance_cache.source);
    // The render uploaded and cached both boxes' chunks, the point query built their BVHs.
    EXPECT_GT(gpu->used_bytes, 0u);
    EXPECT_GT(cache->used_bytes, 0u);
    EXPECT_GT(rays->used_bytes, 0u);
    for (const MemoryBudget& b : st.budgets) EXPECT_LE(b.used_bytes, b.budget_bytes) << b.name;
    EXPECT_EQ(clr->used_bytes, 0u);  // no analysis running
    EXPECT_EQ(st.memory_limit_bytes, limit.bytes);
    EXPECT_EQ(st.memory_limit_source, limit.source);
    EXPECT_GT(st.resident_bytes, 0u);
    const nlohmann::json j = nlohmann::json::parse(st.json);
    EXPECT_EQ(j["memory"]["budgets"]["gpu"]["budget_bytes"], 64ull << 20);
    EXPECT_EQ(j["memory"]["budgets"]["ray_bvh"]["used_bytes"], rays->used_bytes);
    EXPECT_EQ(j["memory"]["rss_bytes"], st.resident_bytes);
    EXPECT_EQ(d.terminate(), 0) << d.log_text();
  }
  {
    // No flags: the derived defaults (llvmpipe reports no GPU memory, so the
    // GPU's is a share of system memory too; a driver that reports some gets
    // half of it).
    Ssdfd d;
    ASSERT_FALSE(d.address.empty());
    SyncClient c = d.client();
    auto sv = c.stats();
    ASSERT_EQ(sv.index(), 0u);
    const Stats& st = std::get<0>(sv);
    ASSERT_EQ(st.budgets.size(), 4u);
    const MemoryBudget* cache = budget_of(st, "chunk_cache");
    ASSERT_TRUE(cache);
    EXPECT_EQ(cache->budget_bytes, derived.chunk_cache.bytes);
    EXPECT_EQ(cache->source, derived.chunk_cache.source);
    uint64_t sum = 0;
    for (const MemoryBudget& b : st.budgets) sum += b.budget_bytes;
    EXPECT_LT(sum, limit.bytes / 2);
    EXPECT_EQ(d.terminate(), 0) << d.log_text();
  }
  // --help states the derived values and where they came from.
  const std::string cmd = std::string(SSDF_BIN_DIR) + "/ssdfd --help";
  std::string help;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) help.append(buf, n);
    ::pclose(p);
  }
  // CLI11 wraps long descriptions: compare without the line breaks and indents.
  std::string flat;
  for (char ch : help)
    if (ch != '\n' && !(ch == ' ' && !flat.empty() && flat.back() == ' ')) flat += ch;
  EXPECT_NE(flat.find("default " + vgr::format_bytes(derived.chunk_cache.bytes) + ": " + derived.chunk_cache.source),
            std::string::npos)
      << help;
}

TEST(Ssdfd, UnixSocket) {
  const std::string path = (fs::temp_directory_path() / ("ssdfd_" + std::to_string(::getpid()) + ".sock")).string();
  Ssdfd d({"--unix", path});
  ASSERT_FALSE(d.address.empty());
  SyncClient c = SyncClient::connect("unix:" + path);
  ASSERT_EQ(c.hello().index(), 0u);
  EXPECT_EQ(must_render(c, view(16)).distance.size(), 256u);
  EXPECT_EQ(d.terminate(SIGINT), 0);
  EXPECT_FALSE(fs::exists(path));  // removed on shutdown
}

// SIGTERM under load on the real server: eight clients (four with one
// request in flight, four pipelining three), renders of the real renderer.
// Every request sent is answered — its result, bit-identical to the
// reference of its view, or ShuttingDown once the drain began — and no
// connection closes before its requests are answered. The health endpoint
// says ready before and 503 (draining) during the drain; exit code 0.
TEST(Ssdfd, SigtermUnderLoadAnswersEveryRequest) {
  Ssdfd d({"--health", "127.0.0.1:0", "--drain-linger", "0.5"});
  ASSERT_FALSE(d.address.empty());
  ASSERT_FALSE(d.health_address.empty());
  ssdf_test::HttpAnswer h;
  for (int i = 0; i < 500 && h.status != 200; ++i) {
    h = ssdf_test::http_get(d.health_address, "/health");
    if (h.status != 200) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(h.status, 200) << h.body;
  std::vector<std::vector<float>> ref(8);
  {
    SyncClient c = d.client();
    for (int k = 0; k < 8; ++k) ref[size_t(k)] = must_render(c, view(24, 0.05f * float(k))).distance;
  }
  struct Tally {
    int sent = 0, results = 0, refused = 0, superseded = 0, wrong = 0;
    bool cut_off = false;
  };
  std::atomic<int> answered{0};
  auto client_loop = [&](int k, int in_flight) {
    Tally t;
    SyncClient c = d.client();
    uint64_t next = 1;
    std::set<uint64_t> outstanding;
    bool stop = false;
    while (!stop || !outstanding.empty()) {
      while (!stop && int(outstanding.size()) < in_flight) {
        try {
          // Pipelined clients mix in stats requests (a session keeps one queued render: more would supersede).
          if (in_flight > 1 && next % 2 == 0)
            c.send(encode(next, StatsRequest{}));
          else
            c.send(encode(next, view(24, 0.05f * float(k))));
        } catch (const ClientError&) {
          t.cut_off = true;
          return t;
        }
        outstanding.insert(next++);
        ++t.sent;
      }
      Frame f;
      try {
        f = c.receive(30000);
      } catch (const ClientError&) {
        t.cut_off = true;
        return t;
      }
      if (!outstanding.erase(f.request_id())) {
        ++t.wrong;
        continue;
      }
      ++answered;
      if (f.type() == MessageType::RenderResult) {
        auto r = decode_render_result(f);
        if (r.ok() && same_bits(r.value().distance, ref[size_t(k)])) ++t.results;
        else ++t.wrong;
      } else if (f.type() == MessageType::Stats) {
        ++t.results;
      } else if (code_of(f) == ErrorCode::ShuttingDown) {
        ++t.refused;
        stop = true;
      } else if (code_of(f) == ErrorCode::Superseded) {
        ++t.superseded;  // a pipelined render replaced by the next one: answered too
      } else {
        ++t.wrong;
      }
    }
    t.cut_off = !c.wait_closed(10000);
    return t;
  };
  std::vector<std::future<Tally>> clients;
  for (int k = 0; k < 8; ++k) clients.push_back(std::async(std::launch::async, client_loop, k, k < 4 ? 1 : 3));
  while (answered.load() < 40) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ::kill(d.pid, SIGTERM);
  bool saw_draining = false;
  for (int i = 0; i < 100 && !saw_draining; ++i) {
    h = ssdf_test::http_get(d.health_address, "/health", 1000);
    saw_draining = h.status == 503 && h.body.find("draining") != std::string::npos;
    if (h.status == 0) break;  // already gone
  }
  int results = 0;
  for (auto& f : clients) {
    const Tally t = f.get();
    EXPECT_FALSE(t.cut_off) << "a connection closed with requests unanswered";
    EXPECT_EQ(t.wrong, 0);
    EXPECT_EQ(t.sent, t.results + t.refused + t.superseded);
    EXPECT_GE(t.refused, 1);
    results += t.results;
  }
  EXPECT_GE(results, 10);
  EXPECT_TRUE(saw_draining) << "the health endpoint never said draining";
  ::waitpid(d.pid, &d.status, 0);
  EXPECT_TRUE(WIFEXITED(d.status) && WEXITSTATUS(d.status) == 0) << d.log_text();
}

// A chunk file corrupted, then deleted, under the running server: renders
// that need it are refused with DataError naming the file, every other
// render is served, `ssdf-data check` names the file, and once the file is
// back the view renders again. Box C sits 50 m away so that no other view
// (nor the start-up probe) ever loads its chunk.
TEST(Ssdfd, DamagedChunkFailsOnlyTheRendersThatNeedIt) {
  const fs::path dir = fs::temp_directory_path() / ("ssdfd_damaged_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  {
    data_tools::WriterOptions opt;
    opt.generator = "test_ssdfd";
    data_tools::PackageWriter w(dir, opt);
    add_box(w, w.add_object("box_a"), {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f});
    add_box(w, w.add_object("box_b"), {0.8f, -0.5f, -0.5f}, {1.8f, 0.5f, 0.5f});
    add_box(w, w.add_object("box_c"), {50.0f, -0.5f, -0.5f}, {51.0f, 0.5f, 0.5f});
    w.commit();
  }
  std::string c_file;
  {
    std::ifstream f(dir / "scene.json");
    const nlohmann::json manifest = nlohmann::json::parse(f);
    for (const auto& c : manifest["chunks"])
      if (c["object"] == 3) c_file = c["file"];
  }
  ASSERT_FALSE(c_file.empty());
  const fs::path log = next_log_path();
  ssdf_test::SsdfdProcess d(std::string(SSDF_BIN_DIR) + "/ssdfd", dir, {}, log);
  ASSERT_FALSE(d.address.empty());
  SyncClient c = SyncClient::connect(d.address);
  ASSERT_EQ(c.hello().index(), 0u);
  RenderRequest of_c = view(32);
  of_c.camera.position = {50.5f, 2.0f, 4.0f};
  of_c.camera.target = {50.5f, 0.0f, 0.0f};
  of_c.camera.far = 20.0f;
  of_c.camera.near = 0.05f;
  const std::vector<float> a_before = must_render(c, view(32)).distance;
  const std::string bytes = [&] {
    std::ifstream f(dir / c_file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }();
  auto expect_refused = [&](const char* what) {
    auto r = c.render(of_c);
    ASSERT_EQ(r.index(), 1u) << what << ": rendered a view of a damaged chunk";
    EXPECT_EQ(std::get<1>(r).code, ErrorCode::DataError) << std::get<1>(r).message;
    EXPECT_NE(std::get<1>(r).message.find(c_file), std::string::npos) << std::get<1>(r).message;
    // Every other request is served, the same as before.
    EXPECT_TRUE(same_bits(must_render(c, view(32)).distance, a_before)) << what;
    EXPECT_EQ(c.scene_info().index(), 0u);
  };
  std::ofstream(dir / c_file, std::ios::binary | std::ios::trunc) << std::string(bytes.size(), '\x5a');
  expect_refused("corrupted");
  const int rc = std::system((std::string(SSDF_BIN_DIR) + "/ssdf-data check " + dir.string() + " >" +
                              (dir.string() + ".check") + " 2>&1").c_str());
  EXPECT_NE(rc, 0);
  {
    std::ifstream f(dir.string() + ".check");
    const std::string out(std::istreambuf_iterator<char>(f), {});
    EXPECT_NE(out.find(c_file), std::string::npos) << out;
  }
  fs::remove(dir / c_file);
  expect_refused("deleted");
  std::ofstream(dir / c_file, std::ios::binary) << bytes;  // restored: served again
  auto r = c.render(of_c);
  EXPECT_EQ(r.index(), 0u) << (r.index() ? std::get<1>(r).message : "");
  EXPECT_EQ(d.terminate(), 0);
  fs::remove_all(dir);
  fs::remove(dir.string() + ".check");
  fs::remove(log);
}

#endif  // SSDF_HAVE_SSDFD
