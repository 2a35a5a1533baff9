// The visibility-guided renderer on llvmpipe (docs/architecture.md §5), its
// conservativeness: culling + relevance draw an image bit-identical to
// drawing every chunk (grid, xray, the stencil A-buffer), and a hidden chunk
// within D of a visible point is drawn while one beyond D is not.
#include "vgr_test_scenes.hpp"

#include <vgr/scene_renderer.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

namespace fs = std::filesystem;
using namespace vgr_test;

// ---------------------------------------------------------------------------
// Conservativeness: culling + relevance == every chunk drawn, bit for bit.
// ---------------------------------------------------------------------------

// The relevant set is conservative with either capture (and its visibility
// pass: GL occlusion queries for raster, first hits and a depth pyramid for
// rays, docs/architecture.md §12).
void culling_matches_no_culling(const fs::path& dir, vgr::CaptureBackend capture) {
  ssdf::GlContext& ctx = ssdf_test::gl_context();
  vgr::Package pkg = vgr::Package::open(dir);
  const vgr::Manifest& m = pkg.manifest();
  ASSERT_GT(m.chunks.size(), 20u);
  vgr::SceneRenderer culled(pkg, ctx);
  vgr::SceneRenderer all(pkg, ctx);
  std::vector<ssdf::Camera> cams;
  for (const char* name : {"default.json", "overview.json"}) {
    std::vector<uint8_t> b = vgr::read_file_bytes(dir / "cameras" / name);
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
      req.capture = capture;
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

TEST_F(VgrFactory, CullingMatchesNoCullingBitForBit) { culling_matches_no_culling(dir_->path, vgr::CaptureBackend::Raster); }

TEST_F(VgrFactory, RayCullingMatchesNoCullingBitForBit) {
  culling_matches_no_culling(dir_->path, vgr::CaptureBackend::Rays);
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
