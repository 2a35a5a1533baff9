// ssdf-client's command-line contract against the real ssdfd: usage and
// exit codes, info, point, render (the same files as ssdf-render), tokens.
#include "client_fixture.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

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
  // The test scene has no cameras/default.json: the server's default camera
  // (framing the bounds) is used.
  r = sh(cli(s) + " --token-file " + token.string() + " render --width 64 --height 64 --out " +
         (work_dir() / "nocam").string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(work_dir() / "nocam" / "stats.json"));
}

#endif  // SSDF_HAVE_SSDFD
