// bake-vdb (data_tools/vdb_bake.hpp) and its reader (ssdf/reference/distance_grid.hpp):
// baked grid vs the exact Embree distance on the same decoded geometry.
#include <data_tools/check.hpp>
#include <data_tools/package_writer.hpp>
#include <data_tools/vdb_bake.hpp>
#include <ssdf/reference/distance_grid.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <vgr/format/package.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/constants.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sys/wait.h>
#include <unistd.h>
#include <string>

namespace fs = std::filesystem;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

struct Mesh {
  std::vector<float> pos;
  std::vector<uint32_t> idx;
};

Mesh sphere(float r, int nlat, int nlon) {
  Mesh m;
  for (int i = 0; i <= nlat; ++i)
    for (int j = 0; j <= nlon; ++j) {
      float th = glm::pi<float>() * float(i) / float(nlat), ph = 2.0f * glm::pi<float>() * float(j) / float(nlon);
      m.pos.insert(m.pos.end(), {r * std::sin(th) * std::cos(ph), r * std::cos(th), r * std::sin(th) * std::sin(ph)});
    }
  auto at = [&](int i, int j) { return uint32_t(i * (nlon + 1) + j); };
  for (int i = 0; i < nlat; ++i)
    for (int j = 0; j < nlon; ++j) {
      if (i > 0) m.idx.insert(m.idx.end(), {at(i, j), at(i, j + 1), at(i + 1, j)});
      if (i < nlat - 1) m.idx.insert(m.idx.end(), {at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)});
    }
  return m;
}

Mesh box(glm::vec3 lo, glm::vec3 hi) {
  Mesh m;
  for (int k = 0; k < 8; ++k)
    m.pos.insert(m.pos.end(), {k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z});
  m.idx = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  return m;
}

class VdbTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("ssdf_test_vdb_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    pkg_ = root_ / "pkg";
    data_tools::WriterOptions wo;
    wo.chunk_triangles = 1024;  // several chunks per object
    data_tools::PackageWriter w(pkg_, wo);
    // 1: sphere on a stand, 2: floor slab, 3: a rod (excluded from the bake),
    // 4: a dynamic box (never baked: not static).
    uint32_t a = w.add_object("sphere", vgr::ObjectKind::Static, glm::translate(glm::mat4(1.0f), {0.0f, 0.7f, 0.0f}));
    Mesh s = sphere(0.5f, 24, 48);
    w.add_mesh(a, s.pos, s.idx);
    uint32_t b = w.add_object("floor");
    Mesh f = box({-1.5f, -0.1f, -1.5f}, {1.5f, 0.0f, 1.5f});
    w.add_mesh(b, f.pos, f.idx);
    uint32_t c = w.add_object("rod", vgr::ObjectKind::Static,
                              glm::rotate(glm::translate(glm::mat4(1.0f), {1.0f, 0.6f, 0.9f}), 0.5f, glm::vec3(0, 0, 1)));
    Mesh r = box({-0.05f, -0.4f, -0.05f}, {0.05f, 0.4f, 0.05f});
    w.add_mesh(c, r.pos, r.idx);
    uint32_t d = w.add_object("cart", vgr::ObjectKind::Dynamic, glm::translate(glm::mat4(1.0f), {-1.0f, 0.5f, 1.0f}));
    Mesh cb = box({-0.1f, -0.1f, -0.1f}, {0.1f, 0.1f, 0.1f});
    w.add_mesh(d, cb.pos, cb.idx);
    w.commit();
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  // Embree scene of the package's decoded geometry, objects in `ids`.
  static ssdf::GroundTruthScene truth(const std::vector<uint32_t>& ids) {
    vgr::Package pkg = vgr::Package::open(pkg_);
    ssdf::GroundTruthScene s;
    for (uint32_t id : ids) {
      const vgr::ObjectInfo* o = pkg.manifest().find_object(id);
      for (uint32_t ci : o->chunks) {
        vgr::ChunkMesh m = pkg.load_chunk(ci);
        s.add_mesh(id, m.positions, m.indices, o->transform);
      }
    }
    s.commit();
    return s;
  }

  static fs::path copy_package(const std::string& name) {
    fs::path dst = root_ / name;
    fs::remove_all(dst);
    fs::copy(pkg_, dst, fs::copy_options::recursive);
    return dst;
  }

  static inline fs::path root_, pkg_;
};

TEST_F(VdbTest, BakedGridWithinOneVoxelOfExactInsideTheBand) {
  fs::path dir = copy_package("bake");
  data_tools::VdbBakeOptions opt;
  opt.voxel_m = 0.02f;
  opt.band_m = 0.12f;
  opt.exclude = {3};
  std::vector<std::string> messages;
  data_tools::VdbBakeReport r = data_tools::bake_vdb(dir, opt, [&](const std::string& m) { messages.push_back(m); });
  EXPECT_FALSE(messages.empty());
  EXPECT_EQ(r.objects_baked, 2u);
  EXPECT_EQ(r.objects_excluded, 1u);
  EXPECT_EQ(r.objects_skipped, 1u);  // the dynamic cart
  EXPECT_GT(r.active_voxels, 10000u);
  EXPECT_GT(r.peak_rss_bytes, 0u);
  EXPECT_TRUE(fs::exists(dir / "distance.vdb"));
  // The manifest names the grid, the package still checks, no temp files left.
  EXPECT_EQ(vgr::Package::open(dir).manifest().distance_grid, "distance.vdb");
  EXPECT_NO_THROW(data_tools::check_package(dir));
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();

  ssdf::DistanceGrid grid = ssdf::DistanceGrid::open(dir / "distance.vdb");
  EXPECT_FLOAT_EQ(grid.info().voxel_m, 0.02f);
  EXPECT_FLOAT_EQ(grid.info().band_m, 0.12f);
  EXPECT_EQ(grid.info().excluded_objects, std::vector<uint32_t>{3});

  // Random points near the surfaces: exact (Embree, same decoded triangles,
  // without the excluded rod) vs trilinear VDB sample.
  ssdf::GroundTruthScene env = truth({1, 2});
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(-1.7f, 1.7f), uy(-0.3f, 1.4f);
  std::vector<glm::vec3> pts;
  for (int i = 0; i < 60000; ++i) pts.push_back({ux(rng), uy(rng), ux(rng)});
  std::vector<ssdf::PointQueryResult> exact = env.query_points(pts);
  std::vector<float> vdb = grid.sample(pts);
  int inside = 0, outside = 0;
  double worst = 0.0;
  const float h = opt.voxel_m;
  for (size_t i = 0; i < pts.size(); ++i) {
    const float e = exact[i].distance;
    if (e < opt.band_m - h) {
      ++inside;
      ASSERT_TRUE(std::isfinite(vdb[i])) << "point " << i << " exact " << e;
      worst = std::max(worst, double(std::abs(vdb[i] - e)));
      EXPECT_LE(std::abs(vdb[i] - e), h) << "point " << i << " exact " << e << " vdb " << vdb[i];
      EXPECT_EQ(grid.sample(pts[i]), vdb[i]);  // single == batch
    } else if (e > opt.band_m + h) {
      ++outside;
      EXPECT_EQ(vdb[i], kInf) << "point " << i << " exact " << e;
    }
  }
  EXPECT_GT(inside, 3000);
  EXPECT_GT(outside, 3000);
  std::printf("vdb vs exact: %d points inside the band, worst |error| %.2f mm (voxel %.0f mm)\n", inside,
              worst * 1e3, h * 1e3);

  // The excluded rod really is absent: points next to it (but far from the
  // sphere and the floor) are clear in the grid.
  ssdf::GroundTruthScene all = truth({1, 2, 3});
  std::vector<ssdf::PointQueryResult> with_rod = all.query_points(pts);
  int near_rod = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (with_rod[i].object_id == 3 && with_rod[i].distance < 0.5f * opt.band_m &&
        exact[i].distance > opt.band_m + h) {
      ++near_rod;
      EXPECT_EQ(vdb[i], kInf) << "point " << i;
    }
  }
  EXPECT_GT(near_rod, 20);
  // Non-finite points are clear, not a crash.
  EXPECT_EQ(grid.sample(glm::vec3(std::nanf(""), 0.0f, 0.0f)), kInf);
}

TEST_F(VdbTest, BadOptionsLeaveThePackageUntouched) {
  fs::path dir = copy_package("bad_options");
  const std::string before = [&] {
    std::ifstream in(dir / "scene.json");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  data_tools::VdbBakeOptions opt;
  opt.voxel_m = 0.0f;
  EXPECT_THROW(data_tools::bake_vdb(dir, opt), std::invalid_argument);
  opt.voxel_m = 0.02f;
  opt.exclude = {9};
  try {
    data_tools::bake_vdb(dir, opt);
    ADD_FAILURE() << "unknown object id accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("9"), std::string::npos) << e.what();
  }
  opt.exclude = {1, 2, 3};  // only the dynamic cart is left: nothing static to bake
  EXPECT_THROW(data_tools::bake_vdb(dir, opt), std::invalid_argument);
  opt.exclude = {};
  opt.voxel_m = 0.0005f;  // ~10^10 voxels: refused by the estimate, not by the OOM killer
  EXPECT_THROW(data_tools::bake_vdb(dir, opt), std::invalid_argument);
  std::ifstream in(dir / "scene.json");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), before);
  EXPECT_FALSE(fs::exists(dir / "distance.vdb"));
  EXPECT_THROW(data_tools::bake_vdb(root_ / "no_such_package", data_tools::VdbBakeOptions{}), vgr::PackageError);
}

TEST_F(VdbTest, MissingOrCorruptGridGivesAClearError) {
  auto expect_error = [](const fs::path& file, const std::string& needle) {
    try {
      ssdf::DistanceGrid::open(file);
      ADD_FAILURE() << file << " opened";
    } catch (const ssdf::DistanceGridError& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    }
  };
  expect_error(root_ / "missing.vdb", "no such file");
  {
    std::ofstream(root_ / "garbage.vdb") << "this is not an OpenVDB file";
  }
  expect_error(root_ / "garbage.vdb", "OpenVDB");

  // A real grid, truncated.
  fs::path dir = copy_package("corrupt");
  data_tools::VdbBakeOptions opt;
  opt.voxel_m = 0.04f;
  opt.band_m = 0.1f;
  data_tools::bake_vdb(dir, opt);
  const auto size = fs::file_size(dir / "distance.vdb");
  fs::copy_file(dir / "distance.vdb", root_ / "truncated.vdb", fs::copy_options::overwrite_existing);
  fs::resize_file(root_ / "truncated.vdb", size / 2);
  expect_error(root_ / "truncated.vdb", "OpenVDB");
  // The package check names the missing grid file.
  fs::remove(dir / "distance.vdb");
  EXPECT_THROW(data_tools::check_package(dir), vgr::PackageError);
}

TEST_F(VdbTest, CommandLine) {
  fs::path dir = copy_package("cli");
  const std::string exe = std::string(SSDF_BIN_DIR) + "/ssdf-data";
  auto run = [&](const std::string& args) {
    int rc = std::system((exe + " " + args + " > " + (root_ / "cli.out").string() + " 2>&1").c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(run("bake-vdb " + dir.string() + " --voxel-mm 30 --band-m 0.1 --exclude 3 4"), 0);
  std::ifstream in(root_ / "cli.out");
  std::string out(std::istreambuf_iterator<char>(in), {});
  EXPECT_NE(out.find("peak"), std::string::npos) << out;
  ssdf::DistanceGrid g = ssdf::DistanceGrid::open(dir / "distance.vdb");
  EXPECT_NEAR(g.info().voxel_m, 0.03f, 1e-7f);
  EXPECT_EQ(g.info().excluded_objects, (std::vector<uint32_t>{3, 4}));
  EXPECT_EQ(run("bake-vdb " + dir.string() + " --voxel-mm -1"), 2);
  EXPECT_EQ(run("bake-vdb"), 2);
  EXPECT_EQ(run("bake-vdb " + (root_ / "nope").string()), 1);
  EXPECT_EQ(run("bake-vdb " + dir.string() + " --exclude 77"), 1);
}

}  // namespace
