// Reconnection and fan-out against the real ssdfd (docs/architecture.md §7
// failover): the client library replays a session's scene state on another
// server; a flythrough survives its server being killed (failing over to the
// next of --server a,b, or resuming after a restart) with byte-identical
// frames; --parallel N gives the frames of a sequential run; a full disk is
// a clear error that leaves no partial frame.
#include "client_fixture.hpp"

#include <sys/mount.h>

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

namespace {

// A path of `n` frames at `size` px that also poses box B (frames with
// k % 3 == 2 list no object: B is back in its own pose there), so the replay
// of the scene state after a reconnect shows in the images.
fs::path posed_path(const std::string& name, int n, int size) {
  nlohmann::json frames = nlohmann::json::array();
  for (int k = 0; k < n; ++k) {
    nlohmann::json cam = nlohmann::json::parse(client::camera_to_json(test_camera(size)));
    cam["position"][0] = 0.4f + 0.03f * float(k);
    nlohmann::json f = {{"camera", cam}};
    if (k % 3 != 2) f["objects"] = {{{"id", 2}, {"translation", {-0.004 * k, 0.0, 0.0}}}};
    frames.push_back(f);
  }
  return write_file(name, nlohmann::json({{"frames", frames}}).dump());
}

std::string frame_name(int k) {
  char b[32];
  std::snprintf(b, sizeof b, "frame_%05d", k);
  return b;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Every frame of `got` has the image files of `want`, byte for byte
// (stats.json holds timings, so only its presence is compared).
void expect_same_frames(const fs::path& want, const fs::path& got, int n) {
  for (int k = 0; k < n; ++k) {
    const fs::path a = want / frame_name(k), b = got / frame_name(k);
    ASSERT_TRUE(client::render_files_complete(b)) << b;
    for (const char* f : {"distance.npy", "nearest_id.npy", "color.png"})
      EXPECT_EQ(bytes_of(a / f), bytes_of(b / f)) << b / f;
  }
}

// Folder names under dir ending in .part (what a killed or failed run may leave).
std::vector<std::string> part_entries(const fs::path& dir) {
  std::vector<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().string().ends_with(".part")) out.push_back(e.path().string());
  return out;
}

// `sh -c CMD` in the background; its stderr into err_file.
pid_t spawn(const std::string& cmd, const fs::path& err_file) {
  pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + cmd + " >/dev/null 2>" + err_file.string()).c_str(), nullptr);
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

bool wait_for_file(const fs::path& p, int timeout_ms = 60000) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(p)) {
    if (std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(timeout_ms)) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

constexpr int kFrames = 24;
constexpr int kSize = 80;
const char* kRender = " --kernel grid --radius 0.5 ";

// The sequential reference run of posed_path(kFrames, kSize), once.
const fs::path& reference_frames() {
  static const fs::path out = [] {
    const fs::path path = posed_path("failover_path.json", kFrames, kSize);
    const fs::path o = work_dir() / "failover_ref";
    CmdResult r = sh(cli(shared_server()) + " flythrough --path " + path.string() + kRender + "--out " + o.string());
    EXPECT_EQ(r.code, 0) << r.err;
    return o;
  }();
  return out;
}

std::string fly(const std::string& servers, const fs::path& out, const std::string& extra = "",
                const std::string& common = "") {
  return cli() + " --server " + servers + common + " flythrough --path " + (work_dir() / "failover_path.json").string() +
         kRender + "--out " + out.string() + extra;
}

}  // namespace

// The library: a session's pose is replayed on the fallback server after its
// server is killed, so the same request gives the same image.
TEST(ClientFailover, LibraryReplaysTheSceneStateOnTheNextServer) {
  auto a = std::make_unique<Server>();
  Server b;
  ASSERT_FALSE(a->address.empty());
  ASSERT_FALSE(b.address.empty());
  client::ConnectOptions o;
  o.address = a->address;
  o.fallback_addresses = {b.address};
  o.reconnect_attempts = 3;
  o.reconnect_backoff_ms = 10;
  std::string told;
  o.on_reconnect = [&](const std::string& why, const std::string& to) { told = why + " -> " + to; };
  client::Client c = client::Client::connect(o);
  std::array<float, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -0.12f, 0, 0, 1};
  c.set_object_transform(2, m);
  c.set_animation_time(0.25);
  protocol::RenderRequest req;
  req.camera = test_camera(64);
  req.kernel = "grid";
  req.radius_m = 0.5f;
  const client::RenderOutput before = c.render(req);
  // The pose matters: a fresh session on b sees B in its own place.
  client::Client plain = client::Client::connect(opts(b));
  EXPECT_FALSE(same_bits(before.distance.pixels, plain.render(req).distance.pixels));

  EXPECT_EQ(a->terminate(SIGKILL), 128 + SIGKILL);
  const client::RenderOutput after = c.render(req);
  EXPECT_TRUE(same_bits(before.distance.pixels, after.distance.pixels));
  EXPECT_EQ(before.nearest_id.pixels, after.nearest_id.pixels);
  EXPECT_EQ(c.reconnects(), 1u);
  EXPECT_EQ(c.connected_address(), b.address);
  EXPECT_NE(told.find("connection to " + a->address + " lost -> " + b.address), std::string::npos) << told;

  // Without reconnection a lost connection is an Io error naming the server.
  Server d;
  client::Client once = client::Client::connect(opts(d));
  d.terminate(SIGKILL);
  try {
    once.render(req);
    ADD_FAILURE() << "rendered without a server";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Io);
    EXPECT_NE(std::string(e.what()).find(d.address), std::string::npos) << e.what();
  }
  // With it, but no server left: the last reason and how many attempts.
  client::ConnectOptions od = opts(d);
  od.reconnect_attempts = 3;
  od.reconnect_backoff_ms = 10;
  client::Client lost;
  {
    Server e;
    od.address = e.address;
    lost = client::Client::connect(od);
    e.terminate(SIGKILL);
  }
  try {
    lost.render(req);
    ADD_FAILURE() << "rendered without a server";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Connect);
    EXPECT_NE(std::string(e.what()).find("gave up after 3 reconnect attempts"), std::string::npos) << e.what();
  }
  // The first connection tries every address once: a dead first server is skipped.
  od.address = d.address;
  od.fallback_addresses = {b.address};
  EXPECT_EQ(client::Client::connect(od).connected_address(), b.address);
}

// kill -9 of the server in the middle of a flythrough: with --server a,b the
// client goes on on b (pose replayed); the frames equal the sequential run's.
TEST(ClientFailover, FlythroughFailsOverToTheNextServerWithIdenticalFrames) {
  const fs::path& ref = reference_frames();
  auto a = std::make_unique<Server>();
  Server b;
  ASSERT_FALSE(a->address.empty());
  const fs::path out = work_dir() / "failover_killed", err = work_dir() / "failover_killed.err";
  const pid_t pid = spawn(fly(a->address + "," + b.address, out), err);
  ASSERT_TRUE(wait_for_file(out / frame_name(2) / "stats.json"));
  a->terminate(SIGKILL);
  EXPECT_EQ(wait_exit(pid), 0) << bytes_of(err);
  const bool finished_first = bytes_of(err).find("reconnected to") == std::string::npos;
  if (finished_first) GTEST_SKIP() << "the flythrough finished before the server was killed";
  EXPECT_NE(bytes_of(err).find("reconnected to " + b.address + ", session state replayed"), std::string::npos)
      << bytes_of(err);
  expect_same_frames(ref, out, kFrames);
  EXPECT_TRUE(part_entries(out).empty());
}

// kill -9, restart on the same port, --resume: the frames on disk are whole
// (a frame is written to frame_NNNNN.part/ and renamed), the resumed run
// redoes only the missing ones, and the result equals the sequential run.
TEST(ClientFailover, KilledServerRestartedThenResumeGivesIdenticalFrames) {
  const fs::path& ref = reference_frames();
  const std::string listen = "127.0.0.1:" + std::to_string(free_port());
  auto s = std::make_unique<Server>(std::vector<std::string>{"--listen", listen});
  ASSERT_EQ(s->address, listen);
  const fs::path out = work_dir() / "failover_resume", err = work_dir() / "failover_resume.err";
  // The first run must not fail over: one server, no reconnect. (--resume
  // on an empty folder is a plain run.)
  const pid_t pid = spawn(fly(listen, out, " --resume", " --reconnect 0"), err);
  ASSERT_TRUE(wait_for_file(out / frame_name(2) / "stats.json"));
  s->terminate(SIGKILL);
  const int rc = wait_exit(pid);
  if (rc == 0) GTEST_SKIP() << "the flythrough finished before the server was killed";
  EXPECT_EQ(rc, 1) << bytes_of(err);
  EXPECT_NE(bytes_of(err).find(listen), std::string::npos) << bytes_of(err);
  int whole = 0;
  for (int k = 0; k < kFrames; ++k)
    if (fs::exists(out / frame_name(k))) {
      EXPECT_TRUE(client::render_files_complete(out / frame_name(k))) << frame_name(k) << " is partial";
      ++whole;
    }
  EXPECT_GE(whole, 3);
  EXPECT_LT(whole, kFrames);

  s = std::make_unique<Server>(std::vector<std::string>{"--listen", listen});
  ASSERT_EQ(s->address, listen);
  CmdResult r = sh(fly(listen, out, " --resume", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find(std::to_string(whole) + " resumed)"), std::string::npos) << r.out;
  expect_same_frames(ref, out, kFrames);
  EXPECT_TRUE(part_entries(out).empty()) << part_entries(out).front();
}

// --parallel N over one server, over a list of servers, and with --resume:
// the same files as the sequential run.
TEST(ClientFailover, ParallelFlythroughEqualsSequential) {
  const fs::path& ref = reference_frames();
  Server b;
  const std::string a = shared_server().address;
  const fs::path one = work_dir() / "parallel_one", two = work_dir() / "parallel_two";
  CmdResult r = sh(fly(a, one, " --parallel 3", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;
  expect_same_frames(ref, one, kFrames);
  std::ifstream csv(one / "frames.csv");
  std::string line;
  int rows = 0;
  std::getline(csv, line);
  while (std::getline(csv, line)) EXPECT_EQ(line.rfind(std::to_string(rows++) + ",", 0), 0u) << line;
  EXPECT_EQ(rows, kFrames);

  r = sh(fly(a + "," + b.address, two, " --parallel 2", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;
  expect_same_frames(ref, two, kFrames);
  for (int k : {1, 7, 8, 20}) fs::remove_all(two / frame_name(k));
  r = sh(fly(a + "," + b.address, two, " --parallel 2 --resume", " --quiet"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("(4 rendered, " + std::to_string(kFrames - 4) + " resumed)"), std::string::npos) << r.out;
  expect_same_frames(ref, two, kFrames);
}

namespace {
// A tmpfs of `kib` KiB at dir, unmounted in the destructor; ok() is false
// where mounting is not allowed (not root, no CAP_SYS_ADMIN).
struct TinyTmpfs {
  fs::path dir;
  bool mounted = false;
  TinyTmpfs(fs::path d, int kib) : dir(std::move(d)) {
    fs::create_directories(dir);
    mounted = ::mount("tmpfs", dir.c_str(), "tmpfs", MS_NOSUID | MS_NODEV,
                      ("size=" + std::to_string(kib) + "k").c_str()) == 0;
  }
  ~TinyTmpfs() {
    if (mounted) ::umount2(dir.c_str(), MNT_DETACH);
  }
};
}  // namespace

// A full disk under the output: a clear error naming the file and the
// reason, exit 1, and no partial frame (no *.part, no folder that is not
// whole, no stats.json beside the planes of a failed write).
TEST(ClientFailover, FullDiskIsAClearErrorAndLeavesNoPartialFrame) {
  TinyTmpfs disk(work_dir() / "tiny_disk", 96);
  if (!disk.mounted) GTEST_SKIP() << "cannot mount a tmpfs here (needs root): " << std::strerror(errno);
  reference_frames();  // writes the path file (each test may run alone)
  Server& s = shared_server();
  const fs::path cam = camera_file(200);  // distance.npy alone is 160 KB
  CmdResult r = sh(cli(s) + " render --camera " + cam.string() + kRender + "--out " + (disk.dir / "r").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find((disk.dir / "r").string()), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(disk.dir / "r" / "stats.json"));
  EXPECT_TRUE(part_entries(disk.dir).empty()) << part_entries(disk.dir).front();

  // A flythrough fills the disk after a few frames: those stay whole.
  fs::remove_all(disk.dir / "r");
  const fs::path out = disk.dir / "fly";
  r = sh(fly(s.address, out, "", " --quiet"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_TRUE(part_entries(disk.dir).empty()) << part_entries(disk.dir).front();
  int whole = 0;
  for (int k = 0; k < kFrames; ++k)
    if (fs::exists(out / frame_name(k))) {
      EXPECT_TRUE(client::render_files_complete(out / frame_name(k))) << frame_name(k);
      ++whole;
    }
  EXPECT_LT(whole, kFrames);
}

#endif  // SSDF_HAVE_SSDFD
