// generate-factory: determinism, triangle budget, package validity, the
// dynamic and deformable objects and their files, cameras.
#include <data_tools/check.hpp>
#include <data_tools/factory.hpp>
#include <vgr/format/dynamics.hpp>
#include <vgr/format/package.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <map>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("ssdf_factory_" + name + "_" + std::to_string(::getpid()));
}

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) : path(temp_path(name)) { fs::remove_all(path); }
  ~TempDir() { fs::remove_all(path); }
};

data_tools::FactoryReport generate(const fs::path& out, uint64_t triangles, uint64_t seed) {
  data_tools::FactoryOptions opt;
  opt.target_triangles = triangles;
  opt.seed = seed;
  return data_tools::generate_factory(out, opt);
}


// Relative path -> bytes of every file under dir.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = vgr::read_text_file(e.path());
  return out;
}

// One 150k-triangle package shared by the tests that only read it.
class FactoryPackage : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("shared");
    report_ = generate(dir_->path, 150000, 42);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static const fs::path& dir() { return dir_->path; }
  static TempDir* dir_;
  static data_tools::FactoryReport report_;
};
TempDir* FactoryPackage::dir_ = nullptr;
data_tools::FactoryReport FactoryPackage::report_;

}  // namespace

TEST(Factory, SameSeedGivesByteIdenticalPackage) {
  TempDir a("det_a"), b("det_b"), c("det_c");
  generate(a.path, 20000, 7);
  generate(b.path, 20000, 7);
  std::map<std::string, std::string> sa = snapshot(a.path), sb = snapshot(b.path);
  ASSERT_GT(sa.size(), 10u);
  ASSERT_EQ(sa.size(), sb.size());
  for (const auto& [name, bytes] : sa) {
    auto it = sb.find(name);
    ASSERT_NE(it, sb.end()) << name << " missing in the second package";
    EXPECT_TRUE(bytes == it->second) << name << " differs";
  }
  generate(c.path, 20000, 8);
  EXPECT_NE(vgr::read_text_file(a.path / "scene.json"), vgr::read_text_file(c.path / "scene.json"));
}

TEST(Factory, HoldsAtLeastTheTargetTriangleCount) {
  for (uint64_t n : {1000ull, 20000ull, 300000ull}) {
    TempDir d("count_" + std::to_string(n));
    std::vector<std::string> lines;
    data_tools::FactoryOptions opt;
    opt.target_triangles = n;
    opt.seed = 3;
    data_tools::FactoryReport r = data_tools::generate_factory(d.path, opt, [&](const std::string& l) { lines.push_back(l); });
    vgr::Package pkg = vgr::Package::open(d.path);
    EXPECT_EQ(pkg.manifest().triangles, r.triangles);
    EXPECT_GE(pkg.manifest().triangles, n) << "target " << n;
    EXPECT_EQ(pkg.manifest().objects.size(), r.objects);
    // Progress lines came through the callback ("hall 1/1, station ...").
    EXPECT_TRUE(std::any_of(lines.begin(), lines.end(), [](const std::string& l) { return l.rfind("hall 1/", 0) == 0; }));
    if (n == 300000) {
      // Large enough for the planner to fill the rest with spare parts:
      // it ends within a few hundred triangles of the target.
      EXPECT_LE(r.triangles, n + 1000);
    }
    EXPECT_NO_THROW(data_tools::check_package(d.path));
  }
}

TEST_F(FactoryPackage, PassesCheckAndLooksLikeAFactory) {
  data_tools::CheckReport r = data_tools::check_package(dir());
  EXPECT_EQ(r.triangles, report_.triangles);
  EXPECT_GE(r.extra_files, 2u);  // at least one motion and one deformable file
  const vgr::Package pkg = vgr::Package::open(dir());
  const vgr::Manifest& m = pkg.manifest();
  for (const char* part : {"car_body_", "robot_", "/upper_arm", "/gripper", "fence_", "/panel_", "rack_", "/pallet_",
                           "/pipe_", "/elbow", "/conveyor_", "/rollers", "skid_", "/column_", "/truss_", "/floor",
                           "/cable_tray_", "/cabinet"})
    EXPECT_TRUE(std::any_of(m.objects.begin(), m.objects.end(),
                            [&](const vgr::ObjectInfo& o) { return o.name.find(part) != std::string::npos; }))
        << "no object named *" << part << "*";
  // A hall of tens of metres, metres and +Y up: floor at y = 0.
  EXPECT_GT(m.bounds.extent().x, 20.0f);
  EXPECT_GT(m.bounds.extent().z, 20.0f);
  EXPECT_NEAR(m.bounds.min.y, 0.0f, 0.01f);
  EXPECT_LT(m.bounds.max.y, 12.0f);
}

TEST_F(FactoryPackage, DynamicCarMovesAlongItsPath) {
  vgr::Package pkg = vgr::Package::open(dir());
  int dynamic = 0;
  for (const vgr::ObjectInfo& o : pkg.manifest().objects) {
    if (o.kind != vgr::ObjectKind::Dynamic) continue;
    ++dynamic;
    ASSERT_FALSE(o.motion.empty()) << o.name;
    vgr::Motion motion = vgr::parse_motion(vgr::read_text_file(dir() / o.motion), (dir() / o.motion).string());
    // t = 0 is the package's rest pose.
    glm::mat4 t0 = vgr::motion_transform(motion, 0.0);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) EXPECT_NEAR(t0[i][j], o.transform[i][j], 1e-5f) << o.name;
    // It moves, stays on the key polyline, and the period brings it back.
    glm::vec3 p0(t0[3]);
    glm::vec3 p1(vgr::motion_transform(motion, 0.4 * motion.period())[3]);
    EXPECT_GT(glm::length(p1 - p0), 1.0f) << o.name;
    glm::vec3 a = motion.keys.front().translation, b = motion.keys.back().translation;
    float u = glm::dot(p1 - a, b - a) / glm::dot(b - a, b - a);
    EXPECT_LT(glm::length(p1 - (a + u * (b - a))), 1e-3f);
    glm::vec3 p2(vgr::motion_transform(motion, motion.period())[3]);
    EXPECT_LT(glm::length(p2 - p0), 1e-4f);
    // Its swept box contains the object at every sampled time.
    vgr::Aabb local;
    for (uint32_t c : o.chunks) local.add(pkg.manifest().chunks[c].bounds);
    vgr::Aabb swept = vgr::motion_swept_bounds(motion, local);
    for (int s = 0; s <= 20; ++s)
      EXPECT_TRUE(swept.contains(local.transformed(vgr::motion_transform(motion, motion.period() * s / 20.0)), 1e-3f));
  }
  EXPECT_GE(dynamic, 1);
}

TEST_F(FactoryPackage, DeformableChunksAreTheRefinedCageAtRest) {
  vgr::Package pkg = vgr::Package::open(dir());
  int deformable = 0;
  for (const vgr::ObjectInfo& o : pkg.manifest().objects) {
    if (o.kind != vgr::ObjectKind::Deformable) continue;
    ++deformable;
    vgr::DeformableSpec spec = vgr::parse_deformable(vgr::read_text_file(dir() / o.deformable), (dir() / o.deformable).string());
    vgr::DeformableModel model(spec);
    std::vector<float> rest, later;
    model.evaluate(0.0, rest);
    model.evaluate(1.3, later);
    EXPECT_EQ(o.triangles, model.indices().size() / 3) << o.name;
    // Draco reorders vertices: the chunks and the model are different
    // buffers of one surface. Every decoded vertex lies within the chunk's
    // quantisation bound of a refined vertex.
    size_t checked = 0;
    for (uint32_t ci : o.chunks) {
      vgr::ChunkMesh mesh = pkg.load_chunk(ci);
      const float bound = pkg.manifest().chunks[ci].max_error_m + 1e-5f;
      for (size_t v = 0; v < mesh.vertex_count(); ++v) {
        glm::vec3 p(mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]);
        float best = INFINITY;
        for (size_t r = 0; r < model.vertex_count(); ++r)
          best = std::min(best, glm::length(p - glm::vec3(rest[3 * r], rest[3 * r + 1], rest[3 * r + 2])));
        ASSERT_LE(best, bound) << o.name << " chunk " << ci << " vertex " << v;
        ++checked;
      }
    }
    EXPECT_EQ(checked, model.vertex_count());
    float moved = 0;
    for (size_t i = 0; i < rest.size(); ++i) moved = std::max(moved, std::abs(later[i] - rest[i]));
    EXPECT_GT(moved, 0.005f) << o.name << " does not deform";
  }
  EXPECT_GE(deformable, 1);
}

TEST_F(FactoryPackage, BrokenMotionAndDeformableFilesNameTheFile) {
  const vgr::Package pkg = vgr::Package::open(dir());
  const vgr::Manifest& m = pkg.manifest();
  for (const vgr::ObjectInfo& o : m.objects) {
    for (const std::string* rel : {&o.motion, &o.deformable}) {
      if (rel->empty()) continue;
      const std::string path = (dir() / *rel).string();
      std::string text = vgr::read_text_file(dir() / *rel);
      std::string cut = text.substr(0, text.size() / 3);
      try {
        if (rel == &o.motion) vgr::parse_motion(cut, path);
        else vgr::parse_deformable(cut, path);
        ADD_FAILURE() << "truncated " << path << " accepted";
      } catch (const vgr::PackageError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      }
    }
  }
}

TEST_F(FactoryPackage, CamerasLookAtACarBody) {
  const vgr::Package pkg = vgr::Package::open(dir());
  const vgr::Manifest& m = pkg.manifest();
  for (const char* name : {"cameras/default.json", "cameras/overview.json"}) {
    nlohmann::json cam = nlohmann::json::parse(vgr::read_text_file(dir() / name));
    for (const char* field : {"position", "target", "up", "fov_y_deg", "near", "far", "width", "height"})
      EXPECT_TRUE(cam.contains(field)) << name << " lacks " << field;
    EXPECT_EQ(cam["width"], 400);
    EXPECT_EQ(cam["height"], 400);
  }
  nlohmann::json cam = nlohmann::json::parse(vgr::read_text_file(dir() / "cameras/default.json"));
  glm::vec3 target(cam["target"][0], cam["target"][1], cam["target"][2]);
  glm::vec3 pos(cam["position"][0], cam["position"][1], cam["position"][2]);
  bool at_car = false;
  for (const vgr::ObjectInfo& o : m.objects)
    if (o.name.rfind("car_body_", 0) == 0 && o.bounds.contains(target, 0.2f)) {
      at_car = true;
      float d = glm::length(pos - target);
      EXPECT_GT(d, 1.0f);
      EXPECT_LT(d, 8.0f);
    }
  EXPECT_TRUE(at_car) << "the default camera does not look at a car body";
}

TEST(Factory, CommandLine) {
  TempDir d("cli");
  const std::string exe = std::string(SSDF_BIN_DIR) + "/ssdf-data";
  const std::string cmd = exe + " -q generate-factory --out " + d.path.string() + " --triangles 5000 --seed 5";
  EXPECT_EQ(std::system((cmd + " > /dev/null 2>&1").c_str()), 0);
  EXPECT_TRUE(fs::exists(d.path / "scene.json"));
  // The destination exists now: a failed job (exit 1), the package untouched.
  int rc = std::system((cmd + " > /dev/null 2>&1").c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 1) << rc;
  EXPECT_NO_THROW(data_tools::check_package(d.path));
}

// A bigger target is a bigger plant at the same per-object detail (not a
// finer tessellation of the same hall): the same car body, robot and
// conveyor have the same triangle counts at 200 k and at 1.2 M, the big one
// holds several times the stations, on more than one line (a wider hall).
TEST(Factory, ScalesTheLayoutNotTheDetail) {
  TempDir small("scale_small"), big("scale_big");
  generate(small.path, 200000, 9);
  generate(big.path, 1200000, 9);
  const vgr::Package ps = vgr::Package::open(small.path), pb = vgr::Package::open(big.path);
  std::map<std::string, uint64_t> tris_small;
  for (const vgr::ObjectInfo& o : ps.manifest().objects) tris_small[o.name] = o.triangles;
  size_t same = 0;
  for (const char* name : {"car_body_02", "robot_01/upper_arm", "robot_01/gripper", "hall_1/line/conveyor_01/rollers",
                           "robot_01/hose", "hall_1/pipe_01/elbow"}) {
    const vgr::ObjectInfo* b = nullptr;
    for (const vgr::ObjectInfo& o : pb.manifest().objects)
      if (o.name == name) b = &o;
    ASSERT_TRUE(b) << name << " missing in the big scene";
    ASSERT_TRUE(tris_small.count(name)) << name << " missing in the small scene";
    EXPECT_EQ(b->triangles, tris_small[name]) << name << ": detail changed with the target";
    ++same;
  }
  EXPECT_EQ(same, 6u);
  auto count = [](const vgr::Manifest& m, const std::string& prefix) {
    return std::count_if(m.objects.begin(), m.objects.end(),
                         [&](const vgr::ObjectInfo& o) { return o.name.rfind(prefix, 0) == 0; });
  };
  // ~6x the triangles: at least 4x the car bodies; a second line (its pipes
  // are numbered on from the first line's three) and a wider hall.
  EXPECT_GE(count(pb.manifest(), "car_body_"), 4 * count(ps.manifest(), "car_body_"));
  EXPECT_GT(count(pb.manifest(), "hall_1/pipe_04/"), 0);
  EXPECT_GT(pb.manifest().bounds.extent().z, ps.manifest().bounds.extent().z + 10.0f);
  EXPECT_GT(pb.manifest().bounds.extent().x, ps.manifest().bounds.extent().x + 50.0f);
  // No object is finer than the small scene's finest.
  uint64_t max_small = 0, max_big = 0;
  for (const vgr::ObjectInfo& o : ps.manifest().objects) max_small = std::max(max_small, o.triangles);
  for (const vgr::ObjectInfo& o : pb.manifest().objects)
    if (o.name.find("hood_") == std::string::npos) max_big = std::max(max_big, o.triangles);
  EXPECT_LE(max_big, max_small);
}
