// The visibility-guided renderer (docs/architecture.md §5, issue 5) on llvmpipe:
// conservativeness of culling + relevance (bit-identical to drawing every
// chunk), budgets over a fly-through, completeness with a slow loader,
// dynamic objects against a closed form and Embree, the CPU scene state.
#include "ssdf/gl_test_context.hpp"

#include <data_tools/factory.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/format/dynamics.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/camera.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("ssdf_vgr_" + name + "_" + std::to_string(::getpid()));
}

// Box [lo, hi] with each face split into n x n quads (2 n^2 triangles per
// face), outward winding.
void add_box(std::vector<float>& p, std::vector<uint32_t>& idx, glm::vec3 lo, glm::vec3 hi, int n) {
  auto face = [&](glm::vec3 o, glm::vec3 u, glm::vec3 v) {
    const uint32_t base = uint32_t(p.size() / 3);
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        glm::vec3 q = o + u * (float(i) / n) + v * (float(j) / n);
        p.insert(p.end(), {q.x, q.y, q.z});
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        uint32_t a = base + uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
        idx.insert(idx.end(), {a, b, d, a, d, c});
      }
  };
  const glm::vec3 e = hi - lo;
  const glm::vec3 X(e.x, 0, 0), Y(0, e.y, 0), Z(0, 0, e.z);
  face(lo, Y, X);                  // -z
  face(lo + Z, X, Y);              // +z
  face(lo, Z, Y);                  // -x
  face(lo + X, Y, Z);              // +x
  face(lo, X, Z);                  // -y
  face(lo + Y, Z, X);              // +y
}

// `rows` x `cols` pillars 0.6 x 2 x 0.6 m, 2 m apart on the floor plane, one
// object (and, at subdivision n, one chunk) each.
fs::path pillar_package(const std::string& name, int rows, int cols, int n) {
  fs::path dir = temp_path(name);
  fs::remove_all(dir);
  data_tools::PackageWriter w(dir, {});
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      std::vector<float> p;
      std::vector<uint32_t> idx;
      glm::vec3 o(2.0f * c, 0.0f, -2.0f * r);
      add_box(p, idx, o, o + glm::vec3(0.6f, 2.0f, 0.6f), n);
      w.add_mesh(w.add_object("pillar_" + std::to_string(r) + "_" + std::to_string(c)), p, idx);
    }
  w.commit();
  return dir;
}

struct Dir {
  fs::path path;
  ~Dir() { fs::remove_all(path); }
};

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

size_t count_finite(const std::vector<float>& d) {
  size_t n = 0;
  for (float v : d) n += std::isfinite(v);
  return n;
}

vgr::RenderRequest grid_request(const ssdf::Camera& cam, float radius) {
  vgr::RenderRequest r;
  r.camera = cam;
  r.params.kernel = ssdf::KernelType::Grid;
  r.params.radius_m = radius;
  r.abuffer = ssdf::ABufferMode::TwoPass;
  return r;
}

ssdf::Camera camera(glm::vec3 pos, glm::vec3 target, int w, int h, float far = 200.0f, float fov = 60.0f) {
  ssdf::Camera c;
  c.position = pos;
  c.target = target;
  c.width = w;
  c.height = h;
  c.far = far;
  c.fov_y_deg = fov;
  c.near = 0.05f;
  return c;
}

// One generated factory shared by the tests that only read it (~40k triangles).
class VgrFactory : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new Dir{temp_path("factory")};
    fs::remove_all(dir_->path);
    data_tools::FactoryOptions opt;
    opt.target_triangles = 40000;
    opt.seed = 7;
    data_tools::generate_factory(dir_->path, opt);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static Dir* dir_;
};
Dir* VgrFactory::dir_ = nullptr;

}  // namespace

// ---------------------------------------------------------------------------
// Conservativeness: culling + relevance == every chunk drawn, bit for bit.
// ---------------------------------------------------------------------------

TEST_F(VgrFactory, CullingMatchesNoCullingBitForBit) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  vgr::Package pkg = vgr::Package::open(dir_->path);
  const vgr::Manifest& m = pkg.manifest();
  ASSERT_GT(m.chunks.size(), 20u);
  vgr::SceneRenderer culled(pkg, ctx);
  vgr::SceneRenderer all(pkg, ctx);
  std::vector<ssdf::Camera> cams;
  for (const char* name : {"default.json", "overview.json"}) {
    std::vector<uint8_t> b = vgr::read_file_bytes(dir_->path / "cameras" / name);
    ssdf::Camera c = ssdf::camera_from_json(std::string(b.begin(), b.end()));
    c.width = 96;
    c.height = 80;
    cams.push_back(c);
  }
  // A low camera along the hall and one looking into a corner from close by.
  const glm::vec3 mid = m.bounds.center(), ext = m.bounds.extent();
  cams.push_back(camera({m.bounds.min.x + 1.0f, 1.6f, mid.z}, {m.bounds.max.x, 1.2f, mid.z}, 96, 64));
  cams.push_back(camera({mid.x, 2.0f, m.bounds.min.z + 0.3f * ext.z}, {mid.x + 3.0f, 0.8f, mid.z}, 80, 80, 60.0f));
  bool culled_something = false;
  for (size_t i = 0; i < cams.size(); ++i)
    for (double t : {0.0, 1.7}) {
      SCOPED_TRACE("camera " + std::to_string(i) + " time " + std::to_string(t));
      // D = 1.5 m reaches behind many visible surfaces: hidden chunks count.
      vgr::RenderRequest req = grid_request(cams[i], i % 2 ? 1.5f : 0.5f);
      req.time = t;
      vgr::RenderResult a = culled.render(req);
      req.culling = false;
      vgr::RenderResult b = all.render(req);
      ASSERT_TRUE(a.complete);
      ASSERT_TRUE(b.complete);
      EXPECT_TRUE(a.vgr.relevance_test);
      EXPECT_GT(count_finite(b.distance), 0u);
      EXPECT_TRUE(same_bits(a.distance, b.distance));
      EXPECT_EQ(a.nearest_id, b.nearest_id);
      EXPECT_EQ(a.visible_id, b.visible_id);
      EXPECT_LE(a.vgr.chunks_relevant, a.vgr.chunks_in_frustum);
      if (a.vgr.triangles_drawn < b.vgr.triangles_drawn) culled_something = true;
    }
  // The test means something only if culling removed geometry somewhere.
  EXPECT_TRUE(culled_something);
}

// A wall hides two boxes: one 0.3 m behind it (within D = 0.5 of the wall's
// visible points: it changes d(x) and must be drawn although invisible), one
// 1.5 m behind (beyond D: the relevance test must drop it).
TEST(VgrRelevance, HiddenChunkWithinDIsDrawnBeyondDIsNot) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{temp_path("relevance")};
  fs::remove_all(dir.path);
  {
    data_tools::PackageWriter w(dir.path, {});
    auto add = [&](const char* name, glm::vec3 lo, glm::vec3 hi) {
      std::vector<float> p;
      std::vector<uint32_t> idx;
      add_box(p, idx, lo, hi, 3);
      w.add_mesh(w.add_object(name), p, idx);
    };
    add("wall", {-3.0f, -2.5f, -0.05f}, {3.0f, 2.5f, 0.0f});
    add("near_box", {-1.0f, -1.0f, -0.35f - 2.0f}, {1.0f, 1.0f, -0.35f});  // front face 0.3 m behind the wall
    add("far_box", {-1.0f, -1.0f, -1.55f - 2.0f}, {1.0f, 1.0f, -1.55f});   // 1.5 m behind
    w.commit();
  }
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRenderer culled(pkg, ctx), all(pkg, ctx);
  vgr::RenderRequest req = grid_request(camera({0.3f, 0.2f, 5.0f}, {0.0f, 0.0f, 0.0f}, 64, 64), 0.5f);
  vgr::RenderResult a = culled.render(req);
  req.culling = false;
  vgr::RenderResult b = all.render(req);
  ASSERT_TRUE(a.complete);
  EXPECT_EQ(a.vgr.chunks_in_frustum, 3u);
  EXPECT_EQ(a.vgr.chunks_visible, 1u);
  EXPECT_EQ(a.vgr.relevant_chunks, (std::vector<uint32_t>{0, 1}));
  EXPECT_TRUE(same_bits(a.distance, b.distance));
  EXPECT_EQ(a.nearest_id, b.nearest_id);
  size_t near_hits = 0;
  for (size_t i = 0; i < a.distance.size(); ++i)
    if (a.nearest_id[i] == 2) {
      ++near_hits;
      EXPECT_GE(a.distance[i], 0.3f - 1e-3f);
    }
  EXPECT_GT(near_hits, 100u);  // the hidden box does change d(x)
}

TEST_F(VgrFactory, XRayAndStencilModeAlsoMatch) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer culled(pkg, ctx), all(pkg, ctx);
  std::vector<uint8_t> b = vgr::read_file_bytes(dir_->path / "cameras" / "default.json");
  ssdf::Camera cam = ssdf::camera_from_json(std::string(b.begin(), b.end()));
  cam.width = 64;
  cam.height = 64;
  const std::pair<ssdf::KernelType, ssdf::ABufferMode> combos[] = {
      {ssdf::KernelType::XRay, ssdf::ABufferMode::LinkedList},
      {ssdf::KernelType::ExactImage, ssdf::ABufferMode::TwoPass},
      {ssdf::KernelType::Grid, ssdf::ABufferMode::StencilRouted}};
  for (auto [k, mode] : combos) {
    vgr::RenderRequest req = grid_request(cam, 0.4f);
    req.params.kernel = k;
    req.abuffer = mode;
    req.guard_px = 4;
    vgr::RenderResult x = culled.render(req);
    req.culling = false;
    vgr::RenderResult y = all.render(req);
    // llvmpipe's stencil routing mis-routes partially covered pixels (docs/architecture.md
    // §8) and which ones depends on the fragments present: compare only
    // captures that verified exact.
    auto exact = [](const vgr::RenderResult& r) {
      return r.stats_json.find("\"exact_capture\": true") != std::string::npos;
    };
    if (!exact(x) || !exact(y)) {
      std::printf("note: %s capture not exact on this driver; comparison skipped\n", ssdf::to_string(*req.abuffer));
      continue;
    }
    EXPECT_TRUE(same_bits(x.distance, y.distance)) << ssdf::to_string(k);
    EXPECT_EQ(x.nearest_id, y.nearest_id) << ssdf::to_string(k);
  }
}

// ---------------------------------------------------------------------------
// Budgets: a fly-through over 4 x the budgets stays within them and completes.
// ---------------------------------------------------------------------------

TEST(VgrBudget, FlyThroughStaysWithinBudgetsAndCompletes) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("budget", 8, 8, 8)};  // 64 chunks of 768 triangles
  vgr::Package pkg = vgr::Package::open(dir.path);
  uint64_t total = 0;
  for (const vgr::ChunkInfo& c : pkg.manifest().chunks) total += (uint64_t(c.vertices) + c.triangles) * 12;
  vgr::SceneRendererOptions opt;
  opt.gpu_budget_bytes = total / 4;
  opt.cache_budget_bytes = total / 5;
  vgr::SceneRenderer small(pkg, ctx, opt);
  vgr::SceneRenderer reference(pkg, ctx);
  // Down the corridor between columns 3 and 4, eye height 1 m, 6 m of view.
  for (int f = 0; f < 8; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const float z = 1.0f - 1.8f * f;
    ssdf::Camera cam = camera({7.3f, 1.0f, z}, {7.3f + 0.4f * std::sin(0.7f * f), 0.9f, z - 4.0f}, 64, 48, 6.0f);
    vgr::RenderRequest req = grid_request(cam, 0.6f);
    vgr::RenderResult a = small.render(req);
    req.culling = false;
    vgr::RenderResult b = reference.render(req);
    ASSERT_TRUE(a.complete) << a.stats_json;
    EXPECT_FALSE(a.vgr.budget_exceeded);
    EXPECT_LE(a.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
    EXPECT_LE(a.vgr.cpu_peak_bytes, opt.cache_budget_bytes);
    EXPECT_LE(a.vgr.gpu_resident_bytes, opt.gpu_budget_bytes);
    EXPECT_LE(a.vgr.cpu_resident_bytes, opt.cache_budget_bytes);
    EXPECT_GT(a.vgr.chunks_drawn, 0u);
    EXPECT_TRUE(same_bits(a.distance, b.distance));
    EXPECT_EQ(a.nearest_id, b.nearest_id);
  }
  EXPECT_GE(total, 4 * opt.gpu_budget_bytes);
}

// Prefetch along the camera motion (docs/architecture.md §5): walking along a row of
// pillars, the renderer requests what the extrapolated camera will need; those
// chunks arrive in the CPU cache and later frames find them there (CPU hits,
// which a forward walk without prefetch never has); under budgets a few
// chunks wide every frame is still complete and within both budgets (a
// prefetch takes only room nothing in use holds and never the GPU); turning
// back makes the queued prefetches stale and they are cancelled.
TEST(VgrPrefetch, WalkIssuesPrefetchesThatBecomeHitsAndNeverCostAFrame) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("prefetch", 2, 40, 4)};  // 80 chunks of 192 triangles, 2 m apart along +x
  vgr::Package pkg = vgr::Package::open(dir.path);
  const uint64_t chunk = (uint64_t(pkg.manifest().chunks[0].vertices) + pkg.manifest().chunks[0].triangles) * 12;
  // One frame sees ~5 columns (10 chunks): room for ~2 frames on the GPU, ~3 in the CPU cache.
  constexpr int kFrames = 12, kTurn = 10;
  auto walk = [&](bool prefetch, std::vector<vgr::FrameStats>& frames) {
    vgr::SceneRendererOptions opt;
    opt.prefetch = prefetch;
    opt.gpu_budget_bytes = 24 * chunk;
    opt.cache_budget_bytes = 32 * chunk;
    opt.decode_workers = 1;
    opt.loader = [&](uint32_t c) {
      // Pillars from x = 18 m on lie at the end of the walk and beyond (what
      // the last forward frames prefetch): slow, so some are still queued
      // when the walk turns back.
      const bool far = pkg.manifest().chunks[c].bounds.min.x > 17.9f;
      std::this_thread::sleep_for(std::chrono::milliseconds(far ? 400 : 2));
      return pkg.load_chunk(c);
    };
    vgr::SceneRenderer r(pkg, ctx, opt);
    // 10 frames forward (1.5 m each, to x = 15.5 m), then 2 back.
    for (int f = 0; f < kFrames; ++f) {
      const float x = f < kTurn ? 2.0f + 1.5f * f : 2.0f + 1.5f * (2 * kTurn - 2 - f);
      ssdf::Camera cam = camera({x, 1.0f, 3.0f}, {x + 0.5f, 1.0f, -2.0f}, 48, 36, 8.0f, 50.0f);
      vgr::RenderResult res = r.render(grid_request(cam, 0.3f));
      SCOPED_TRACE("frame " + std::to_string(f) + (prefetch ? " prefetch" : ""));
      EXPECT_TRUE(res.complete) << res.stats_json;
      EXPECT_FALSE(res.vgr.budget_exceeded);
      EXPECT_LE(res.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
      EXPECT_LE(res.vgr.cpu_peak_bytes, opt.cache_budget_bytes);
      frames.push_back(res.vgr);
    }
  };
  std::vector<vgr::FrameStats> on, off;
  walk(true, on);
  walk(false, off);
  uint32_t issued = 0, arrived = 0, cpu_hits_on = 0, cpu_hits_off = 0, cancelled_after_turn = 0;
  for (size_t f = 0; f < on.size(); ++f) {
    issued += on[f].prefetch_requests;
    arrived += on[f].prefetch_arrived;
    if (f < size_t(kTurn)) cpu_hits_on += on[f].cpu_hits, cpu_hits_off += off[f].cpu_hits;
    if (f >= size_t(kTurn)) cancelled_after_turn += on[f].prefetch_cancelled;
    EXPECT_EQ(off[f].prefetch_requests, 0u);
  }
  EXPECT_EQ(on[0].prefetch_requests, 0u);  // one camera: no motion to extrapolate yet
  EXPECT_GT(issued, 0u);
  EXPECT_GT(arrived, 0u);
  EXPECT_GT(cpu_hits_on, 0u);     // prefetched chunks were there when needed
  EXPECT_EQ(cpu_hits_off, 0u);    // a forward walk revisits nothing
  EXPECT_GT(cancelled_after_turn, 0u);
  // The same images either way: prefetch changes only where chunks wait.
  EXPECT_EQ(on.back().relevant_chunks, off.back().relevant_chunks);
}

TEST(VgrBudget, RelevantSetLargerThanBudgetIsFlaggedNotHidden) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("tiny_budget", 3, 3, 4)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRendererOptions opt;
  opt.gpu_budget_bytes = 4096;  // less than two chunks
  opt.cache_budget_bytes = 4096;
  vgr::SceneRenderer r(pkg, ctx, opt);
  vgr::RenderResult res = r.render(grid_request(camera({2.3f, 6.0f, 6.0f}, {2.3f, 0.5f, -2.0f}, 48, 48), 0.5f));
  EXPECT_FALSE(res.complete);
  EXPECT_TRUE(res.vgr.budget_exceeded);
  EXPECT_GT(res.vgr.missing_relevant, 0u);
  EXPECT_LE(res.vgr.gpu_peak_bytes, opt.gpu_budget_bytes);
  EXPECT_NE(res.stats_json.find("\"complete\": false"), std::string::npos);
}

// ---------------------------------------------------------------------------
// Completeness with a slow loader.
// ---------------------------------------------------------------------------

TEST(VgrCompleteness, SlowLoaderProgressiveIsFlaggedDefaultWaitIsComplete) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("slow", 4, 4, 4)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRendererOptions opt;
  opt.decode_workers = 1;
  opt.loader = [&pkg](uint32_t c) {
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
    return pkg.load_chunk(c);
  };
  vgr::SceneRenderer slow(pkg, ctx, opt);
  vgr::SceneRenderer reference(pkg, ctx);
  const ssdf::Camera cam = camera({3.3f, 5.0f, 5.0f}, {3.3f, 0.5f, -3.0f}, 48, 48);
  vgr::RenderRequest req = grid_request(cam, 0.8f);

  req.progressive = true;
  vgr::RenderResult p = slow.render(req);
  EXPECT_FALSE(p.complete);
  EXPECT_GT(p.vgr.missing_relevant, 0u);
  EXPECT_GT(p.vgr.pending_requests, 0u);
  EXPECT_NE(p.stats_json.find("\"complete\": false"), std::string::npos);

  // A deadline shorter than one decode: incomplete, flagged.
  req.progressive = false;
  req.deadline_ms = 5.0;
  vgr::SceneRenderer slow2(pkg, ctx, opt);
  vgr::RenderResult d = slow2.render(req);
  EXPECT_FALSE(d.complete);
  EXPECT_TRUE(d.vgr.deadline_hit);

  req.deadline_ms = 0.0;
  vgr::RenderResult w = slow.render(req);
  EXPECT_TRUE(w.complete);
  EXPECT_EQ(w.vgr.missing_relevant, 0u);
  EXPECT_NE(w.stats_json.find("\"complete\": true"), std::string::npos);
  req.culling = false;
  vgr::RenderResult ref = reference.render(req);
  EXPECT_TRUE(same_bits(w.distance, ref.distance));
  // The progressive frame drew less, so it may differ; it must never claim
  // more geometry than it had.
  EXPECT_LT(p.vgr.chunks_drawn, w.vgr.chunks_drawn);
}

TEST(VgrCompleteness, BrokenChunkIsAnErrorNamingIt) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  Dir dir{pillar_package("broken", 2, 2, 2)};
  vgr::Package pkg = vgr::Package::open(dir.path);
  const vgr::ChunkInfo& c0 = pkg.manifest().chunks[0];
  {
    std::ofstream f(dir.path / c0.file, std::ios::binary | std::ios::trunc);
    f << "not draco";
  }
  vgr::SceneRenderer r(pkg, ctx);
  try {
    r.render(grid_request(camera({1.3f, 3.0f, 5.0f}, {1.3f, 0.5f, -1.0f}, 32, 32), 0.5f));
    FAIL() << "expected a PackageError";
  } catch (const vgr::PackageError& e) {
    EXPECT_NE(std::string(e.what()).find(c0.file), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------
// Dynamic: moving one box changes exactly the distances it should.
// ---------------------------------------------------------------------------

TEST(VgrDynamic, MovingABoxChangesDistancesByTheClosedForm) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  // A = [-0.5, 0.5]^3, B = A + (1.5, 0, 0) (gap 0.5 m), C = A + (0, 3.5, 0)
  // (2.5 m above A, beyond D of everything).
  Dir dir{temp_path("dynamic")};
  fs::remove_all(dir.path);
  {
    data_tools::PackageWriter w(dir.path, {});
    const glm::vec3 at[3] = {{0, 0, 0}, {1.5f, 0, 0}, {0, 3.5f, 0}};
    for (int i = 0; i < 3; ++i) {
      std::vector<float> p;
      std::vector<uint32_t> idx;
      add_box(p, idx, glm::vec3(-0.5f), glm::vec3(0.5f), 4);
      uint32_t id = w.add_object(std::string("box_") + char('A' + i), i == 1 ? vgr::ObjectKind::Dynamic
                                                                               : vgr::ObjectKind::Static,
                                 glm::translate(glm::mat4(1.0f), at[i]));
      w.add_mesh(id, p, idx);
    }
    w.commit();
  }
  vgr::Package pkg = vgr::Package::open(dir.path);
  vgr::SceneRenderer r(pkg, ctx);
  const float D = 1.0f, offset = 0.25f;
  const ssdf::Camera cam = camera({0.75f, 1.5f, 6.0f}, {0.75f, 1.5f, 0.0f}, 128, 128);
  const ssdf::ViewParams view = ssdf::make_view(cam);
  const glm::mat4 world_from_view = glm::inverse(view.view);
  const glm::vec3 eye = cam.position;

  auto render = [&](float o, bool truth) {
    vgr::RenderRequest req = grid_request(cam, D);
    if (o != 0.0f) req.object_transforms[2] = glm::translate(glm::mat4(1.0f), glm::vec3(1.5f + o, 0, 0));
    req.groundtruth = truth;
    if (truth) req.params.kernel = ssdf::KernelType::ExactImage;
    return r.render(req);
  };
  const vgr::RenderResult gl0 = render(0.0f, false), gl1 = render(offset, false);
  const vgr::RenderResult gt0 = render(0.0f, true), gt1 = render(offset, true);
  // Updated for the new pose (the moved box's meshes only), not rebuilt.
  EXPECT_GT(gt1.vgr.truth_refit_ms, 0.0);
  EXPECT_EQ(gt1.vgr.truth_build_ms, 0.0);
  int checked = 0, c_pixels = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const size_t i = size_t(y) * cam.width + x;
      // The ray of pixel (x, y) (row 0 = top) meets A's front face z = 0.5?
      const glm::vec3 pv = view.view_position(float(x), float(cam.height - 1 - y), 1.0f);
      const glm::vec3 dir = glm::normalize(glm::vec3(world_from_view * glm::vec4(pv, 0.0f)));
      const float t = (0.5f - eye.z) / dir.z;
      const glm::vec3 p = eye + t * dir;
      if (gl0.visible_id[i] == 3) {
        ++c_pixels;
        EXPECT_TRUE(std::isinf(gl0.distance[i]) && std::isinf(gl1.distance[i])) << x << "," << y;
        continue;
      }
      if (std::abs(p.x) > 0.45f || std::abs(p.y) > 0.45f) continue;
      ASSERT_EQ(gl0.visible_id[i], 1u);
      ASSERT_EQ(gl1.visible_id[i], 1u);
      for (int k = 0; k < 2; ++k) {
        const float o = k ? offset : 0.0f;
        const float closed = 1.0f + o - p.x;  // to B's face x = 1 + o
        const vgr::RenderResult& gl = k ? gl1 : gl0;
        const vgr::RenderResult& gt = k ? gt1 : gt0;
        if (std::abs(closed - D) < 0.1f) continue;
        if (closed >= D) {
          EXPECT_TRUE(std::isinf(gl.distance[i])) << x << "," << y;
          EXPECT_TRUE(std::isinf(gt.distance[i])) << x << "," << y;
          continue;
        }
        // Embree: exact up to float; the A-buffer: within a pixel footprint
        // (~5 cm here) above, never below the true distance by more than the
        // Draco quantisation bound.
        EXPECT_NEAR(gt.distance[i], closed, 2e-3f) << x << "," << y;
        EXPECT_NEAR(gl.distance[i], closed, 0.08f) << x << "," << y;
        EXPECT_GE(gl.distance[i], closed - 2e-3f) << x << "," << y;
        EXPECT_EQ(gl.nearest_id[i], 2u);
        ++checked;
      }
    }
  EXPECT_GT(checked, 100);
  EXPECT_GT(c_pixels, 50);

  // World point queries follow the same pose: (0.6, 0, 0), excluding A, is
  // 0.4 m from B's face x = 1 at rest and 0.4 + offset moved; C is 2.5 m up.
  const glm::vec3 q[2] = {{0.6f, 0.0f, 0.0f}, {0.0f, 2.5f, 0.0f}};
  for (float o : {0.0f, offset, 0.0f}) {
    std::map<uint32_t, glm::mat4> pose;
    if (o != 0.0f) pose[2] = glm::translate(glm::mat4(1.0f), glm::vec3(1.5f + o, 0, 0));
    const auto pq = r.point_query(q, INFINITY, 1, {}, 0.0, pose);
    ASSERT_EQ(pq.size(), 2u);
    EXPECT_NEAR(pq[0].distance, 0.4f + o, 1e-3f) << o;
    EXPECT_EQ(pq[0].object_id, 2u);
    EXPECT_NEAR(pq[0].closest.x, 1.0f + o, 1e-3f);
    EXPECT_NEAR(pq[1].distance, 0.5f, 1e-3f);  // C's bottom face y = 3
    EXPECT_EQ(pq[1].object_id, 3u);
  }
  // Bounded and filtered: nothing but C within 0.45 m of (0, 2.5, 0); B alone is 0.4 + far.
  const uint32_t only_b[] = {2};
  const auto bounded = r.point_query(std::span(q + 1, 1), 0.45f, 0, only_b, 0.0, {});
  EXPECT_TRUE(std::isinf(bounded[0].distance));
  EXPECT_EQ(bounded[0].object_id, 0u);
  std::map<uint32_t, glm::mat4> bad;
  bad[9] = glm::mat4(1.0f);
  EXPECT_THROW(r.point_query(q, INFINITY, 0, {}, 0.0, bad), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Motion and deformation at a time: the renderer and the truth follow them.
// ---------------------------------------------------------------------------

TEST_F(VgrFactory, SceneStateFollowsMotionAndDeformation) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  const vgr::Manifest& m = pkg.manifest();
  vgr::SceneState st(pkg);
  ASSERT_FALSE(st.deformables().empty());
  const vgr::ObjectInfo* dyn = nullptr;
  for (const vgr::ObjectInfo& o : m.objects)
    if (!o.motion.empty()) dyn = &o;
  ASSERT_NE(dyn, nullptr);
  std::vector<uint8_t> b = vgr::read_file_bytes(pkg.dir() / dyn->motion);
  vgr::Motion motion = vgr::parse_motion(std::string(b.begin(), b.end()), dyn->motion);
  EXPECT_TRUE(st.update(2.5, {}));
  EXPECT_EQ(st.transform(dyn->id), vgr::motion_transform(motion, 2.5));
  EXPECT_TRUE(st.moved(dyn->id));
  for (uint32_t c : dyn->chunks) {
    vgr::Aabb want = m.chunks[c].bounds.transformed(vgr::motion_transform(motion, 2.5));
    EXPECT_EQ(st.chunk_bounds().world[c].min, want.min);
    EXPECT_EQ(st.chunk_bounds().world[c].max, want.max);
    EXPECT_TRUE(st.chunk_bounds().moved[c]);
  }
  const vgr::SceneState::Deformable& d = st.deformables()[0];
  std::vector<float> want;
  d.model->evaluate(2.5, want);
  EXPECT_EQ(d.positions, want);
  for (uint32_t c : m.objects[d.object_id - 1].chunks) EXPECT_TRUE(st.chunk_bounds().world[c].empty());
  const std::vector<double> key = st.pose_key();
  EXPECT_FALSE(st.update(2.5, {}));  // same pose: nothing changed
  EXPECT_EQ(st.pose_key(), key);
  // An override beats the motion.
  glm::mat4 x = glm::translate(glm::mat4(1.0f), glm::vec3(1, 2, 3));
  EXPECT_TRUE(st.update(2.5, {{dyn->id, x}}));
  EXPECT_EQ(st.transform(dyn->id), x);
  EXPECT_THROW(st.update(0.0, {{uint32_t(m.objects.size() + 1), x}}), std::invalid_argument);
}

TEST_F(VgrFactory, TimeMovesTheCarAndBendsTheHoseInRendererAndTruth) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer r(pkg, ctx);
  std::vector<uint8_t> b = vgr::read_file_bytes(dir_->path / "cameras" / "default.json");
  ssdf::Camera cam = ssdf::camera_from_json(std::string(b.begin(), b.end()));
  cam.width = 64;
  cam.height = 64;
  vgr::RenderRequest req = grid_request(cam, 0.5f);
  vgr::RenderResult a0 = r.render(req);
  req.time = 3.0;
  vgr::RenderResult a3 = r.render(req);
  EXPECT_GT(a3.vgr.objects_moved, 0u);
  EXPECT_FALSE(same_bits(a0.distance, a3.distance));
  // Same pose by override instead of motion: the same image.
  const vgr::Manifest& m = pkg.manifest();
  vgr::SceneState st(pkg);
  st.update(3.0, {});
  vgr::RenderRequest ov = req;
  for (const vgr::ObjectInfo& o : m.objects)
    if (!o.motion.empty()) ov.object_transforms[o.id] = st.transform(o.id);
  vgr::RenderResult o3 = r.render(ov);
  EXPECT_TRUE(same_bits(a3.distance, o3.distance));
  // Embree follows: rebuilt at t = 3 and its visible ids match the GL ones on
  // most pixels (edges may differ by a pixel).
  vgr::RenderRequest t3 = req;
  t3.groundtruth = true;
  t3.params.kernel = ssdf::KernelType::ExactImage;
  vgr::RenderResult g3 = r.render(t3);
  EXPECT_GT(g3.vgr.truth_build_ms, 0.0);
  size_t agree = 0, surface = 0;
  for (size_t i = 0; i < g3.visible_id.size(); ++i)
    if (a3.visible_id[i]) {
      ++surface;
      agree += g3.visible_id[i] == a3.visible_id[i];
    }
  EXPECT_GT(surface, 0u);
  EXPECT_GT(double(agree), 0.95 * double(surface));
  vgr::RenderResult g3b = r.render(t3);
  EXPECT_EQ(g3b.vgr.truth_build_ms, 0.0);  // same pose: reused
}
