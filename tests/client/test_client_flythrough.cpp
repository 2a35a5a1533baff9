// ssdf-client's frame sequences and scene state against the real ssdfd:
// flythrough (with --resume after a killed run, per-frame object poses),
// move, animate.
#include "client_fixture.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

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

#endif  // SSDF_HAVE_SSDFD
