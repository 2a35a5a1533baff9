// The model-wide clearance analysis (vgr/clearance.hpp) on packages written
// here: analytic boxes at known gaps (rotated, touching, interpenetrating),
// object sets, the out-of-core path under a small cache against an unlimited
// one, determinism over threads, cancellation, and a real model
// (assimp-testmodels' 2CylinderEngine) against a brute-force reference.
// GL-free.
#include <vgr/clearance.hpp>
#include <vgr/mesh_distance.hpp>

#include <data_tools/factory.hpp>
#include <data_tools/import.hpp>
#include <data_tools/package_writer.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  return fs::temp_directory_path() / ("ssdf_clearance_" + name + "_" + std::to_string(::getpid()));
}

struct TempDir {
  fs::path path;
  ~TempDir() { fs::remove_all(path); }
};

// Box [lo, hi] under m, each face split into n x n quads (so a box spans
// several chunks when the writer's chunk size is small).
void append_box(std::vector<float>& p, std::vector<uint32_t>& idx, glm::vec3 lo, glm::vec3 hi, int n,
                const glm::mat4& m = glm::mat4(1.0f)) {
  auto face = [&](glm::vec3 o, glm::vec3 du, glm::vec3 dv) {
    const uint32_t base = uint32_t(p.size() / 3);
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const glm::vec4 w = m * glm::vec4(o + du * (float(i) / n) + dv * (float(j) / n), 1.0f);
        p.insert(p.end(), {w.x, w.y, w.z});
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const uint32_t a = base + uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
        idx.insert(idx.end(), {a, b, d, a, d, c});
      }
  };
  const glm::vec3 e = hi - lo, X(e.x, 0, 0), Y(0, e.y, 0), Z(0, 0, e.z);
  face(lo, Y, X);
  face(lo + Z, X, Y);
  face(lo, Z, Y);
  face(lo + X, Y, Z);
  face(lo, X, Z);
  face(lo + Y, Z, X);
}

struct BoxSpec {
  std::string name;
  glm::vec3 lo, hi;
  glm::mat4 m{1.0f};
};

fs::path box_package(const std::string& name, const std::vector<BoxSpec>& boxes, int n = 2,
                     uint32_t chunk_triangles = 32768) {
  const fs::path dir = temp_dir(name);
  fs::remove_all(dir);
  data_tools::WriterOptions wo;
  wo.chunk_triangles = chunk_triangles;
  wo.max_error_m = 1e-5f;
  data_tools::PackageWriter w(dir, wo);
  for (const BoxSpec& b : boxes) {
    std::vector<float> p;
    std::vector<uint32_t> idx;
    append_box(p, idx, b.lo, b.hi, n, b.m);
    w.add_mesh(w.add_object(b.name), p, idx);
  }
  w.commit();
  return dir;
}

const vgr::ClearancePair* find_pair(const vgr::ClearanceReport& r, uint32_t a, uint32_t b) {
  for (const auto& p : r.pairs)
    if (p.a == a && p.b == b) return &p;
  return nullptr;
}

// Around the unit cube A (id 1): B 20 mm beyond +x, C 200 mm beyond +z (out
// of a 50 mm clearance), D resting on top, E sunk 0.1 m into -x, F a cube
// turned 45 degrees about y whose edge is 30 mm beyond -z.
std::vector<BoxSpec> analytic_boxes() {
  const float h = std::sqrt(2.0f) / 2.0f * 0.4f;  // half diagonal of F's 0.4 m square
  const glm::mat4 f = glm::translate(glm::mat4(1.0f), glm::vec3(0.5f, 0.5f, -0.03f - h)) *
                      glm::rotate(glm::mat4(1.0f), glm::radians(45.0f), glm::vec3(0, 1, 0));
  return {{"A", {0, 0, 0}, {1, 1, 1}},
          {"B", {1.02f, 0.2f, 0.2f}, {1.5f, 0.6f, 0.6f}},
          {"C", {0.2f, 0.2f, 1.2f}, {0.6f, 0.6f, 1.6f}},
          {"D", {0.3f, 1.0f, 0.3f}, {0.7f, 1.4f, 0.7f}},
          {"E", {-0.5f, 0.3f, 0.3f}, {0.1f, 0.7f, 0.7f}},
          {"F", {-0.2f, -0.2f, -0.2f}, {0.2f, 0.2f, 0.2f}, f}};
}

TEST(Clearance, AnalyticBoxesGiveTheirGapsKindsAndWitnesses) {
  TempDir dir{box_package("analytic", analytic_boxes())};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.touching_m = 0.001f;
  const vgr::ClearanceReport r = vgr::find_clearances(pkg, o);
  EXPECT_TRUE(r.complete);
  ASSERT_EQ(r.pairs.size(), 4u);
  const float tol = 4.0f * pkg.manifest().max_error_m + 1e-6f;

  const auto* ab = find_pair(r, 1, 2);
  ASSERT_TRUE(ab);
  EXPECT_NEAR(ab->distance_m, 0.02f, tol);
  EXPECT_EQ(ab->kind, vgr::ClearanceKind::Clearance);
  EXPECT_NEAR(ab->witness_a.x, 1.0f, tol);
  EXPECT_NEAR(ab->witness_b.x, 1.02f, tol);
  EXPECT_NEAR(glm::length(ab->witness_a - ab->witness_b), ab->distance_m, 1e-6f);

  EXPECT_FALSE(find_pair(r, 1, 3));  // 200 mm: beyond the clearance

  const auto* ad = find_pair(r, 1, 4);
  ASSERT_TRUE(ad);
  EXPECT_EQ(ad->kind, vgr::ClearanceKind::Touching);
  EXPECT_LE(ad->distance_m, o.touching_m);

  const auto* ae = find_pair(r, 1, 5);
  ASSERT_TRUE(ae);
  EXPECT_EQ(ae->kind, vgr::ClearanceKind::Hard);
  EXPECT_EQ(ae->distance_m, 0.0f);
  EXPECT_LE(ae->witness_a.x, 0.1f + tol);  // on the intersection: inside both boxes' ranges
  EXPECT_GE(ae->witness_a.x, -tol);

  const auto* af = find_pair(r, 1, 6);
  ASSERT_TRUE(af);
  EXPECT_NEAR(af->distance_m, 0.03f, tol);
  EXPECT_NEAR(af->witness_a.z, 0.0f, tol);
  EXPECT_NEAR(af->witness_b.z, -0.03f, tol);
  EXPECT_NEAR(af->witness_b.x, 0.5f, tol);  // F's edge is at x = 0.5

  // Sorted by distance: hard and touching (0) first.
  for (size_t i = 1; i < r.pairs.size(); ++i) EXPECT_LE(r.pairs[i - 1].distance_m, r.pairs[i].distance_m);

  // Touching pairs can be left out.
  o.include_touching = false;
  EXPECT_FALSE(find_pair(vgr::find_clearances(pkg, o), 1, 4));
}

TEST(Clearance, ObjectSetsSelectThePairs) {
  TempDir dir{box_package("sets", analytic_boxes())};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.set_a = {2};
  o.set_b = {1};
  auto r = vgr::find_clearances(pkg, o);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_EQ(r.pairs[0].a, 1u);  // a < b whatever the sets' order
  EXPECT_EQ(r.pairs[0].b, 2u);
  o.set_b.clear();  // 6 against everything
  o.set_a = {6};
  r = vgr::find_clearances(pkg, o);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_EQ(r.pairs[0].b, 6u);
  o.set_a = {99};
  EXPECT_THROW(vgr::find_clearances(pkg, o), std::invalid_argument);
  o.set_a.clear();
  o.threshold_m = -1.0f;
  EXPECT_THROW(vgr::find_clearances(pkg, o), std::invalid_argument);
  o.threshold_m = NAN;
  EXPECT_THROW(vgr::find_clearances(pkg, o), std::invalid_argument);
}

TEST(Clearance, PoseOverridesMoveObjects) {
  TempDir dir{box_package("pose", analytic_boxes())};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.overrides[3] = glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.19f));  // C to 10 mm from A
  const auto r = vgr::find_clearances(pkg, o);
  const auto* ac = find_pair(r, 1, 3);
  ASSERT_TRUE(ac);
  EXPECT_NEAR(ac->distance_m, 0.01f, 1e-4f);
  EXPECT_NEAR(ac->witness_b.z, 1.01f, 1e-4f);
}

// A grid of 6 x 6 boxes 1 m wide with gaps from 10 to 45 mm, each box split
// over several chunks: many chunk pairs, so a small cache must evict.
std::vector<BoxSpec> grid_boxes() {
  std::vector<BoxSpec> boxes;
  float x = 0.0f;
  for (int i = 0; i < 6; ++i) {
    float z = 0.0f;
    const float w = 1.0f;
    for (int k = 0; k < 6; ++k) {
      boxes.push_back({"g" + std::to_string(i) + "_" + std::to_string(k), {x, 0, z}, {x + w, 1, z + w}});
      z += w + 0.01f + 0.005f * float((i + k) % 8);
    }
    x += w + 0.012f + 0.004f * float(i);
  }
  return boxes;
}

bool same_report(const vgr::ClearanceReport& l, const vgr::ClearanceReport& r) {
  if (l.pairs.size() != r.pairs.size()) return false;
  for (size_t i = 0; i < l.pairs.size(); ++i) {
    const auto &a = l.pairs[i], &b = r.pairs[i];
    if (a.a != b.a || a.b != b.b || a.distance_m != b.distance_m || a.kind != b.kind ||
        a.witness_a != b.witness_a || a.witness_b != b.witness_b)
      return false;
  }
  return true;
}

TEST(Clearance, SmallCacheGivesTheSameReportAsAnUnlimitedOne) {
  TempDir dir{box_package("ooc", grid_boxes(), 16, 512)};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  ASSERT_GT(pkg.manifest().chunks.size(), 36u * 4u);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.cache_budget_bytes = 1ull << 40;
  const auto unlimited = vgr::find_clearances(pkg, o);
  o.cache_budget_bytes = 64 << 10;  // a few chunks' BVHs
  const auto small = vgr::find_clearances(pkg, o);
  // The boxes are axis-aligned: each pair's distance is that of their boxes.
  const auto boxes = grid_boxes();
  size_t expected = 0;
  for (size_t i = 0; i < boxes.size(); ++i)
    for (size_t j = i + 1; j < boxes.size(); ++j) {
      const double d = std::sqrt(vgr::box_distance_squared(boxes[i].lo, boxes[i].hi, boxes[j].lo, boxes[j].hi));
      ASSERT_GT(std::abs(d - 0.05), 1e-4) << "a pair too close to the threshold to decide";
      if (d > 0.05) continue;
      ++expected;
      const auto* p = find_pair(unlimited, uint32_t(i + 1), uint32_t(j + 1));
      ASSERT_TRUE(p) << i << "," << j;
      EXPECT_NEAR(p->distance_m, d, 1e-4);
    }
  EXPECT_EQ(unlimited.pairs.size(), expected);
  EXPECT_GT(expected, 60u);  // neighbours and diagonals
  EXPECT_TRUE(same_report(unlimited, small));
  // The budget holds, but for the one batch whose two chunks alone exceed it.
  uint64_t largest_chunk = 0;
  for (const auto& c : pkg.manifest().chunks) largest_chunk = std::max<uint64_t>(largest_chunk, c.triangles);
  EXPECT_LE(small.stats.cache_peak_bytes, (64u << 10) + 2 * largest_chunk * 64);
  EXPECT_GT(small.stats.chunks_decoded, unlimited.stats.chunks_decoded);  // it had to decode again
  EXPECT_LE(unlimited.stats.chunks_decoded, unlimited.stats.chunks);      // each at most once
}

// The out-of-core case: the 4 M factory under a 64 MB cache gives
// the report of an unlimited cache (it decodes chunks again instead).
TEST(Clearance, FactoryUnderA64MBCacheEqualsUnlimited) {
  TempDir dir{temp_dir("factory4m")};
  fs::remove_all(dir.path);
  data_tools::FactoryOptions fo;
  fo.target_triangles = 4000000;
  fo.seed = 1;
  data_tools::generate_factory(dir.path, fo);
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.cache_budget_bytes = 1ull << 40;
  const auto unlimited = vgr::find_clearances(pkg, o);
  o.cache_budget_bytes = 64ull << 20;
  const auto small = vgr::find_clearances(pkg, o);
  EXPECT_GT(unlimited.pairs.size(), 1000u);
  EXPECT_TRUE(same_report(unlimited, small));
  EXPECT_GT(unlimited.stats.cache_peak_bytes, 64ull << 20);  // the small cache really was too small
  EXPECT_LE(small.stats.cache_peak_bytes, (64ull << 20) + (8ull << 20));
  EXPECT_GT(small.stats.chunks_decoded, unlimited.stats.chunks_decoded);
}

TEST(Clearance, ThreadsDoNotChangeTheReport) {
  TempDir dir{box_package("threads", grid_boxes(), 8, 256)};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  o.threads = 1;
  const auto one = vgr::find_clearances(pkg, o);
  o.threads = 0;
  const auto all = vgr::find_clearances(pkg, o);
  EXPECT_TRUE(same_report(one, all));
}

TEST(Clearance, ProgressReportsAndCancels) {
  TempDir dir{box_package("cancel", grid_boxes(), 16, 512)};
  const vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::ClearanceOptions o;
  o.threshold_m = 0.05f;
  uint64_t last_done = 0, total = 0;
  int calls = 0;
  const auto full = vgr::find_clearances(pkg, o, [&](const vgr::ClearanceProgress& p) {
    EXPECT_GE(p.chunk_pairs_done, last_done);
    last_done = p.chunk_pairs_done;
    total = p.chunk_pairs_total;
    ++calls;
    return true;
  });
  EXPECT_GE(calls, 1);
  EXPECT_EQ(last_done, total);
  EXPECT_TRUE(full.complete);
  const auto cancelled = vgr::find_clearances(pkg, o, [](const vgr::ClearanceProgress&) { return false; });
  EXPECT_TRUE(cancelled.cancelled);
  EXPECT_FALSE(cancelled.complete);
  // max_pairs keeps the closest.
  o.max_pairs = 5;
  const auto top = vgr::find_clearances(pkg, o);
  ASSERT_EQ(top.pairs.size(), 5u);
  EXPECT_FALSE(top.complete);
  for (size_t i = 0; i < 5; ++i) EXPECT_EQ(top.pairs[i].distance_m, full.pairs[i].distance_m);
}

// The real model: every object pair's minimum over all triangle pairs (with
// a box test to skip far triangle pairs; no BVH), against the analysis.
TEST(Clearance, RealModelMatchesBruteForce) {
  const fs::path engine = fs::path(SSDF_TESTMODELS_DIR) / "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";
  ASSERT_TRUE(fs::exists(engine)) << engine << " missing (Debian package assimp-testmodels)";
  TempDir dir{temp_dir("engine")};
  fs::remove_all(dir.path);
  data_tools::import_files({engine}, dir.path, {});
  const vgr::Package pkg = vgr::Package::open(dir.path);
  const vgr::Manifest& m = pkg.manifest();
  const float diag = glm::length(m.bounds.extent());
  vgr::ClearanceOptions o;
  o.threshold_m = 0.01f * diag;
  const auto r = vgr::find_clearances(pkg, o);

  // World triangles per object.
  struct Tri {
    glm::dvec3 v[3];
    vgr::Aabb box;
  };
  std::map<uint32_t, std::vector<Tri>> tris;
  for (const vgr::ChunkInfo& c : m.chunks) {
    const vgr::ChunkMesh mesh = pkg.load_chunk(c.index);
    const glm::mat4& t = m.find_object(c.object_id)->transform;
    for (size_t k = 0; k < mesh.triangle_count(); ++k) {
      Tri tri;
      for (int j = 0; j < 3; ++j) {
        const uint32_t vi = mesh.indices[k * 3 + size_t(j)];
        const glm::vec4 w = t * glm::vec4(mesh.positions[vi * 3], mesh.positions[vi * 3 + 1], mesh.positions[vi * 3 + 2], 1.0f);
        tri.v[j] = glm::dvec3(w);
        tri.box.add(glm::vec3(w));
      }
      tris[c.object_id].push_back(tri);
    }
  }
  std::map<std::pair<uint32_t, uint32_t>, double> brute;
  for (auto ia = tris.begin(); ia != tris.end(); ++ia) {
    vgr::Aabb boxa;
    for (const Tri& t : ia->second) boxa.add(t.box);
    for (auto ib = std::next(ia); ib != tris.end(); ++ib) {
      vgr::Aabb boxb;
      for (const Tri& t : ib->second) boxb.add(t.box);
      const double thr = o.threshold_m;
      if (vgr::box_distance_squared(boxa.min, boxa.max, boxb.min, boxb.max) > thr * thr) continue;
      double best = 1e300;
      for (const Tri& ta : ia->second) {
        if (vgr::box_distance_squared(ta.box.min, ta.box.max, boxb.min, boxb.max) > std::min(best, thr) * std::min(best, thr)) continue;
        for (const Tri& tb : ib->second) {
          const double lim = std::min(best, thr);
          if (vgr::box_distance_squared(ta.box.min, ta.box.max, tb.box.min, tb.box.max) > lim * lim) continue;
          best = std::min(best, vgr::triangle_distance(ta.v, tb.v).distance);
        }
      }
      if (best <= thr) brute[{ia->first, ib->first}] = best;
    }
  }
  ASSERT_GT(brute.size(), 20u);
  size_t matched = 0;
  for (const auto& p : r.pairs) {
    auto it = brute.find({p.a, p.b});
    ASSERT_NE(it, brute.end()) << "pair " << p.a << "," << p.b << " not in the brute-force set";
    if (p.kind != vgr::ClearanceKind::Hard) {
      EXPECT_NEAR(p.distance_m, it->second, 1e-6 * diag) << p.a << "," << p.b;
    }
    EXPECT_NEAR(glm::length(p.witness_a - p.witness_b), p.distance_m, 1e-6 * diag);
    // Each witness lies on its own object.
    for (const auto& [id, w] : {std::pair{p.a, p.witness_a}, std::pair{p.b, p.witness_b}}) {
      const glm::dvec3 q[3] = {glm::dvec3(w), glm::dvec3(w), glm::dvec3(w)};
      double on = 1e300;
      for (const Tri& t : tris[id]) on = std::min(on, vgr::triangle_distance(q, t.v).distance);
      EXPECT_LE(on, 1e-6 * diag) << "witness of object " << id;
    }
    ++matched;
  }
  EXPECT_EQ(matched, brute.size());
}

}  // namespace
