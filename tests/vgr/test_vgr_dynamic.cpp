// The visibility-guided renderer on llvmpipe (docs/architecture.md §5), its
// dynamic content: a moved box against a closed form and Embree, the CPU
// scene state following motion and deformation, and the renderer and the
// truth following them at a time.
#include "vgr_test_scenes.hpp"

#include <vgr/format/dynamics.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/scene_state.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>

namespace fs = std::filesystem;
using namespace vgr_test;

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
