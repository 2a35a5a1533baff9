// Package format v1: writer -> reader round trip, validation, atomic writes.
#include <data_tools/check.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/format/package.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

namespace fs = std::filesystem;

namespace {

struct TestDir {
  fs::path path;
  explicit TestDir(const std::string& name) {
    path = fs::temp_directory_path() / ("ssdf_test_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TestDir() { fs::remove_all(path); }
};

// UV sphere: (rings-1)*segments*2 triangles, radius r, centre c.
void make_sphere(std::vector<float>& pos, std::vector<uint32_t>& idx, glm::vec3 c, float r, int rings, int segments) {
  pos.clear();
  idx.clear();
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j <= segments; ++j) {
      float th = float(M_PI) * i / rings, ph = 2.0f * float(M_PI) * j / segments;
      glm::vec3 p = c + r * glm::vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      pos.insert(pos.end(), {p.x, p.y, p.z});
    }
  auto v = [&](int i, int j) { return uint32_t(i * (segments + 1) + j); };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      if (i != 0) idx.insert(idx.end(), {v(i, j), v(i + 1, j), v(i, j + 1)});
      if (i != rings - 1) idx.insert(idx.end(), {v(i, j + 1), v(i + 1, j), v(i + 1, j + 1)});
    }
}

glm::vec3 at(const std::vector<float>& p, uint32_t i) { return {p[3 * i], p[3 * i + 1], p[3 * i + 2]}; }

void write_text(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

}  // namespace

TEST(PositionBits, MeetsTheBound) {
  for (float extent : {0.01f, 1.0f, 37.5f, 1000.0f})
    for (float err : {1e-5f, 1e-4f, 1e-3f}) {
      int bits = vgr::position_bits_for(extent, err);
      EXPECT_LE(vgr::quantisation_error_bound(extent, bits), err) << extent << " " << err;
      if (bits > 1) {
        EXPECT_GT(vgr::quantisation_error_bound(extent, bits - 1), err) << "not minimal";
      }
    }
}

TEST(SplitSpatially, CoversEveryTriangleOnceWithinTheLimit) {
  std::vector<float> pos;
  std::vector<uint32_t> idx;
  make_sphere(pos, idx, glm::vec3(0), 1.0f, 64, 128);
  auto groups = data_tools::split_spatially(pos, idx, 1000);
  std::vector<int> seen(idx.size() / 3, 0);
  for (const auto& g : groups) {
    EXPECT_LE(g.size(), 1000u);
    EXPECT_GE(g.size(), 250u);  // median splits keep groups balanced
    for (uint32_t t : g) seen[t]++;
  }
  for (int s : seen) ASSERT_EQ(s, 1);
}

TEST(PackageRoundTrip, SameTrianglesWithinTheRecordedBound) {
  TestDir dir("roundtrip");
  std::vector<float> pos;
  std::vector<uint32_t> idx;
  make_sphere(pos, idx, glm::vec3(1, 2, 3), 0.5f, 40, 80);
  // Add degenerate triangles: a repeated index and a zero-area sliver.
  idx.insert(idx.end(), {5, 5, 6});
  idx.insert(idx.end(), {0, 1, 0});
  const size_t good = idx.size() / 3 - 2;

  data_tools::WriterOptions opt;
  opt.chunk_triangles = 1024;
  opt.max_error_m = 0.0002f;
  fs::path out = dir.path / "pkg";
  {
    data_tools::PackageWriter w(out, opt);
    uint32_t id = w.add_object("sphere");
    ASSERT_EQ(id, 1u);
    w.add_mesh(id, pos, idx);
    w.commit();
  }
  vgr::Package pkg = vgr::Package::open(out);
  const vgr::Manifest& m = pkg.manifest();
  ASSERT_EQ(m.objects.size(), 1u);
  EXPECT_GE(m.chunks.size(), good / 1024);
  EXPECT_EQ(m.triangles + m.dropped_degenerate_triangles, good + 2);
  EXPECT_GE(m.dropped_degenerate_triangles, 2u);
  EXPECT_LE(m.max_error_m, opt.max_error_m);

  // Every decoded triangle must match an original one within the chunk's
  // recorded bound (same winding, any rotation), and every original one must
  // be matched unless the manifest counts it as dropped.
  std::vector<int> matched(idx.size() / 3, 0);
  for (const vgr::ChunkInfo& c : m.chunks) {
    vgr::ChunkMesh mesh = pkg.load_chunk(c.index);
    EXPECT_EQ(c.object_id, 1u);
    for (size_t t = 0; t < mesh.triangle_count(); ++t) {
      glm::vec3 d[3] = {at(mesh.positions, mesh.indices[3 * t]), at(mesh.positions, mesh.indices[3 * t + 1]),
                        at(mesh.positions, mesh.indices[3 * t + 2])};
      bool found = false;
      for (size_t o = 0; o < good && !found; ++o) {
        glm::vec3 a[3] = {at(pos, idx[3 * o]), at(pos, idx[3 * o + 1]), at(pos, idx[3 * o + 2])};
        if (glm::distance(a[0], d[0]) > 0.05f && glm::distance(a[0], d[1]) > 0.05f &&
            glm::distance(a[0], d[2]) > 0.05f)
          continue;
        for (int rot = 0; rot < 3 && !found; ++rot) {
          bool all = true;
          for (int k = 0; k < 3; ++k) all = all && glm::distance(a[k], d[(k + rot) % 3]) <= c.max_error_m + 1e-6f;
          if (all && !matched[o]) {
            matched[o] = 1;
            found = true;
          }
        }
      }
      ASSERT_TRUE(found) << "decoded triangle " << t << " of chunk " << c.index << " matches no original";
    }
  }
  size_t unmatched = 0;
  for (size_t o = 0; o < good; ++o) unmatched += !matched[o];
  EXPECT_EQ(unmatched + 2, m.dropped_degenerate_triangles);
  EXPECT_NO_THROW(data_tools::check_package(out));
}

TEST(PackageWriter, NothingLeftWithoutCommit) {
  TestDir dir("atomic");
  fs::path out = dir.path / "pkg";
  std::vector<float> pos;
  std::vector<uint32_t> idx;
  make_sphere(pos, idx, glm::vec3(0), 1.0f, 8, 16);
  {
    data_tools::PackageWriter w(out, {});
    w.add_mesh(w.add_object("a"), pos, idx);
    EXPECT_TRUE(fs::exists(w.temp_dir()));
    // destroyed without commit (as on an import error)
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(dir.path)) << "temporary directory left behind";
}

TEST(PackageWriter, RejectsBadIndicesAndExistingDestination) {
  TestDir dir("badidx");
  fs::path out = dir.path / "pkg";
  std::vector<float> pos = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::vector<uint32_t> idx = {0, 1, 7};
  {
    data_tools::PackageWriter w(out, {});
    uint32_t id = w.add_object("a");
    EXPECT_THROW(w.add_mesh(id, pos, idx), std::invalid_argument);
    std::vector<float> nan_pos = {0, 0, 0, 1, NAN, 0, 0, 1, 0};
    std::vector<uint32_t> ok = {0, 1, 2};
    EXPECT_THROW(w.add_mesh(id, nan_pos, ok), std::invalid_argument);
    w.add_mesh(id, pos, ok);
    w.commit();
  }
  EXPECT_THROW(data_tools::PackageWriter(out, {}), std::runtime_error);
}

class BrokenPackage : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<TestDir>(::testing::UnitTest::GetInstance()->current_test_info()->name());
    out_ = dir_->path / "pkg";
    std::vector<float> pos;
    std::vector<uint32_t> idx;
    make_sphere(pos, idx, glm::vec3(0), 1.0f, 16, 32);
    data_tools::PackageWriter w(out_, {});
    w.add_mesh(w.add_object("ball"), pos, idx);
    w.commit();
  }
  std::string expect_error(const std::string& needle) {
    try {
      data_tools::check_package(out_);
    } catch (const vgr::PackageError& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find(needle), std::string::npos) << msg;
      return msg;
    }
    ADD_FAILURE() << "check accepted a broken package";
    return {};
  }
  std::unique_ptr<TestDir> dir_;
  fs::path out_;
};

TEST_F(BrokenPackage, UnknownFormatVersion) {
  std::string s = vgr::read_text_file(out_ / "scene.json");
  auto p = s.find("\"format_version\": 1");
  ASSERT_NE(p, std::string::npos);
  s.replace(p, 19, "\"format_version\": 7");
  write_text(out_ / "scene.json", s);
  std::string msg = expect_error("unsupported format version 7");
  EXPECT_NE(msg.find("scene.json"), std::string::npos);
}

TEST_F(BrokenPackage, CorruptedDracoChunk) {
  fs::path chunk = out_ / "chunks" / "000000.drc";
  std::string bytes = vgr::read_text_file(chunk);
  ASSERT_GT(bytes.size(), 64u);
  for (size_t i = 16; i < bytes.size(); i += 3) bytes[i] = char(bytes[i] ^ 0x5a);
  write_text(chunk, bytes);
  expect_error("000000.drc");
}

TEST_F(BrokenPackage, TruncatedChunk) {
  fs::path chunk = out_ / "chunks" / "000000.drc";
  fs::resize_file(chunk, fs::file_size(chunk) / 2);
  expect_error("000000.drc");
}

TEST_F(BrokenPackage, MissingChunk) {
  fs::remove(out_ / "chunks" / "000000.drc");
  expect_error("000000.drc: cannot open");
}

TEST_F(BrokenPackage, TruncatedManifest) {
  std::string s = vgr::read_text_file(out_ / "scene.json");
  write_text(out_ / "scene.json", s.substr(0, s.size() / 2));
  expect_error("not valid JSON");
}

TEST_F(BrokenPackage, WrongTriangleCount) {
  std::string s = vgr::read_text_file(out_ / "scene.json");
  auto p = s.find("\"triangles\":", s.find("\"chunks\": ["));
  ASSERT_NE(p, std::string::npos);
  s.insert(p + 13, "1");
  write_text(out_ / "scene.json", s);
  expect_error("triangles");
}

TEST(ManifestParser, RandomMutationsNeverCrash) {
  // Cheap in-test fuzzing: flip bytes of a valid manifest; the parser must
  // either accept or throw PackageError, never crash or throw anything else.
  TestDir dir("mut");
  fs::path out = dir.path / "pkg";
  std::vector<float> pos;
  std::vector<uint32_t> idx;
  make_sphere(pos, idx, glm::vec3(0), 1.0f, 8, 16);
  {
    data_tools::PackageWriter w(out, {});
    w.add_mesh(w.add_object("a"), pos, idx);
    w.commit();
  }
  const std::string text = vgr::read_text_file(out / "scene.json");
  std::mt19937 rng(7);
  int rejected = 0;
  for (int i = 0; i < 2000; ++i) {
    std::string s = text;
    int flips = 1 + int(rng() % 4);
    for (int k = 0; k < flips; ++k) s[rng() % s.size()] = char(rng() % 128);
    try {
      vgr::parse_manifest(s);
    } catch (const vgr::PackageError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 1000);
}
