// The renderer's CPU decisions without a GL context: the frame planner's
// candidates, cold round, wait set and draw order, and the prefetch
// prediction along the camera motion (vgr/src/frame_planner.hpp,
// vgr/src/prefetch.hpp).
#include "../../vgr/src/frame_planner.hpp"
#include "../../vgr/src/prefetch.hpp"
#include "../../vgr/src/render_units.hpp"
#include "box_mesh.hpp"

#include <data_tools/package_writer.hpp>
#include <vgr/culling.hpp>
#include <vgr/format/package.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/camera.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

// Unit boxes named front_0..front_3 in a row 3 m apart along -z from the
// origin, `side` 8 m off to +x, `back` behind a camera at z = 6 looking
// down -z; one object and one chunk each.
fs::path row_package(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("ssdf_planner_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  data_tools::PackageWriter w(dir, {});
  auto box = [&](const std::string& object, glm::vec3 o) {
    const vgr_test::BoxMesh m = vgr_test::unit_box_mesh(o);
    w.add_mesh(w.add_object(object), m.positions, m.indices);
  };
  box("side", {8.0f, 0.0f, 0.0f});
  for (int k = 3; k >= 0; --k) box("front_" + std::to_string(k), {0.0f, 0.0f, -3.0f * k});
  box("back", {0.0f, 0.0f, 20.0f});
  w.commit();
  return dir;
}

struct RowScene {
  fs::path dir;
  vgr::Package package;
  vgr::SceneState state;
  explicit RowScene(const std::string& name)
      : dir(row_package(name)), package(vgr::Package::open(dir)), state(package) {
    state.update(0.0, {});
  }
  ~RowScene() { fs::remove_all(dir); }
  vgr::RenderUnits units() const { return {package, state}; }
  uint32_t chunk(const std::string& object) const {
    const vgr::Manifest& m = package.manifest();
    for (const vgr::ObjectInfo& o : m.objects)
      if (o.name == object) return o.chunks.at(0);
    ADD_FAILURE() << "no object " << object;
    return 0;
  }
};

ssdf::Camera row_camera(float z = 6.0f) {
  ssdf::Camera c;
  c.position = {0.5f, 0.5f, z};
  c.target = {0.5f, 0.5f, z - 6.0f};
  c.width = c.height = 64;
  c.fov_y_deg = 60.0f;
  c.near = 0.05f;
  c.far = 100.0f;
  return c;
}

}  // namespace

TEST(VgrFramePlanner, RelevanceTestOnlyForKernelsThatStayWithinD) {
  using K = ssdf::KernelType;
  for (K k : {K::Random, K::Halton, K::ExactImage, K::Grid, K::XRay}) {
    EXPECT_TRUE(vgr::relevance_test_applies(true, k)) << ssdf::to_string(k);
    EXPECT_FALSE(vgr::relevance_test_applies(false, k)) << ssdf::to_string(k);
  }
  EXPECT_FALSE(vgr::relevance_test_applies(true, K::Directed));
  EXPECT_FALSE(vgr::relevance_test_applies(true, K::XRayBack));
}

TEST(VgrFramePlanner, CandidatesAreTheDilatedFrustumFrontToBack) {
  RowScene s("candidates");
  const vgr::RenderUnits units = s.units();
  const ssdf::Camera cam = row_camera();
  const ssdf::ViewParams view = ssdf::make_view(cam);
  const std::vector<uint32_t> front = {s.chunk("front_0"), s.chunk("front_1"), s.chunk("front_2"),
                                       s.chunk("front_3")};
  EXPECT_EQ(vgr::frame_candidates(units, view, cam.position, 0.5f, true), front);
  // The same as the cull, which the relevance argument starts from.
  EXPECT_EQ(vgr::frame_candidates(units, view, cam.position, 0.5f, true),
            vgr::cull_chunks(s.package.manifest(), s.state.chunk_bounds(), vgr::Frustum(view.projection * view.view),
                             cam.position, 0.5f));
  // D = 6 m reaches the side box: geometry outside the view within D counts.
  std::vector<uint32_t> wide = vgr::frame_candidates(units, view, cam.position, 6.0f, true);
  EXPECT_NE(std::find(wide.begin(), wide.end(), s.chunk("side")), wide.end());
  EXPECT_EQ(std::find(wide.begin(), wide.end(), s.chunk("back")), wide.end());
  // Culling off: every chunk, in index order (the order of the A-buffer).
  std::vector<uint32_t> all(units.chunk_count());
  for (uint32_t c = 0; c < all.size(); ++c) all[c] = c;
  EXPECT_EQ(vgr::frame_candidates(units, view, cam.position, 0.5f, false), all);
}

TEST(VgrFramePlanner, ColdRoundTakesWhatMeetsTheUndilatedFrustum) {
  RowScene s("cold");
  const vgr::RenderUnits units = s.units();
  const ssdf::Camera cam = row_camera();
  const ssdf::ViewParams view = ssdf::make_view(cam);
  const std::vector<uint32_t> cand = vgr::frame_candidates(units, view, cam.position, 6.0f, true);
  std::vector<uint8_t> visible(units.count(), 0);
  const std::vector<uint32_t> relevant = vgr::cold_round(units, view, cam.position, cand, visible);
  const std::vector<uint32_t> front = {s.chunk("front_0"), s.chunk("front_1"), s.chunk("front_2"),
                                       s.chunk("front_3")};
  EXPECT_EQ(relevant, front);
  for (uint32_t c = 0; c < units.chunk_count(); ++c)
    EXPECT_EQ(visible[c] != 0, std::find(front.begin(), front.end(), c) != front.end()) << "chunk " << c;
}

TEST(VgrFramePlanner, WaitSetPrefersPotentiallyVisibleChunks) {
  std::vector<uint8_t> visible = {0, 1, 0, 1, 0};
  vgr::WaitSet w = vgr::choose_wait_set({0, 1, 2, 3}, visible);
  EXPECT_EQ(w.chunks, (std::vector<uint32_t>{1, 3}));
  EXPECT_FALSE(w.final);  // the depth changes once they are in: another round
  w = vgr::choose_wait_set({0, 2, 4}, visible);
  EXPECT_EQ(w.chunks, (std::vector<uint32_t>{0, 2, 4}));
  EXPECT_TRUE(w.final);
  w = vgr::choose_wait_set({1, 3}, visible);
  EXPECT_EQ(w.chunks, (std::vector<uint32_t>{1, 3}));
  EXPECT_FALSE(w.final);
}

TEST(VgrFramePlanner, DrawOrderIsChunkOrderAndMarginsAreConservative) {
  RowScene s("order");
  EXPECT_EQ(vgr::draw_order(s.units(), {4, 1, 3, 0}), (std::vector<uint32_t>{0, 1, 3, 4}));
  // 1 mm at the eye, growing with the distance and the box size.
  const vgr::Aabb point{glm::vec3(0.0f), glm::vec3(0.0f)};
  EXPECT_FLOAT_EQ(vgr::box_margin(point, glm::vec3(0.0f)), 1e-3f);
  EXPECT_GT(vgr::box_margin(point, glm::vec3(1000.0f, 0.0f, 0.0f)), vgr::box_margin(point, glm::vec3(0.0f)));
  const vgr::Aabb big{glm::vec3(0.0f), glm::vec3(100.0f)};
  EXPECT_GT(vgr::box_margin(big, glm::vec3(0.0f)), 1e-3f);
  // The near rectangle of a 60° square view lies within 1.3 near of the eye.
  const ssdf::ViewParams view = ssdf::make_view(row_camera());
  const float r = vgr::near_clip_radius(view);
  const float t = std::tan(glm::radians(30.0f));
  EXPECT_GE(r, view.near * std::sqrt(1.0f + 2.0f * t * t));
  EXPECT_LT(r, 1.1f * view.near * std::sqrt(1.0f + 2.0f * t * t));
}

TEST(VgrPrefetchPrediction, StillCameraIsNotMovingAndStepsAreAveraged) {
  vgr::CameraMotion motion;
  EXPECT_FALSE(motion.moving());
  EXPECT_FALSE(motion.predict(1).has_value());
  ssdf::Camera c = row_camera(6.0f);
  motion.observe(c);
  motion.observe(c);
  EXPECT_FALSE(motion.moving());
  // Eye at z 6, 5, 3: mean step -1.5 (one jittery frame does not swing it).
  motion.clear();
  for (float z : {6.0f, 5.0f, 3.0f}) motion.observe(row_camera(z));
  EXPECT_TRUE(motion.moving());
  EXPECT_FLOAT_EQ(motion.eye_step().z, -1.5f);
  EXPECT_FLOAT_EQ(motion.target_step().z, -1.5f);
  std::optional<ssdf::Camera> next = motion.predict(2);
  ASSERT_TRUE(next.has_value());
  EXPECT_FLOAT_EQ(next->position.z, 0.0f);
  EXPECT_FLOAT_EQ(next->target.z, -6.0f);
  // At most kHistory cameras: the oldest falls out.
  motion.observe(row_camera(2.0f));
  EXPECT_EQ(motion.size(), vgr::CameraMotion::kHistory);
  EXPECT_FLOAT_EQ(motion.eye_step().z, -1.5f);  // 5 -> 2 over two steps
}

TEST(VgrPrefetchPrediction, NewImageSizeOrFieldOfViewRestartsTheHistory) {
  vgr::CameraMotion motion;
  motion.observe(row_camera(6.0f));
  ssdf::Camera c = row_camera(5.0f);
  c.width = 128;
  motion.observe(c);
  EXPECT_EQ(motion.size(), 1u);
  EXPECT_FALSE(motion.moving());
  c = row_camera(4.0f);
  c.width = 128;
  c.fov_y_deg = 40.0f;
  motion.observe(c);
  EXPECT_EQ(motion.size(), 1u);
  // An eye predicted onto its target has no view: no prediction.
  motion.clear();
  ssdf::Camera a = row_camera(6.0f), b = row_camera(6.0f);
  b.position.z = 3.0f;  // eye halfway to the target at z 0, which stays
  a.target = b.target = glm::vec3(0.5f, 0.5f, 0.0f);
  motion.observe(a);
  motion.observe(b);
  EXPECT_TRUE(motion.predict(1) == std::nullopt);
  EXPECT_TRUE(motion.predict(2).has_value());
}

TEST(VgrPrefetchPrediction, PlansTheNearestMissingChunksWithinRoom) {
  RowScene s("prefetch");
  const vgr::Manifest& m = s.package.manifest();
  vgr::CameraMotion motion;
  for (float z : {7.0f, 6.0f}) motion.observe(row_camera(z));
  std::vector<ssdf::Camera> predicted;
  for (int ahead = 1; ahead <= 2; ++ahead) predicted.push_back(*motion.predict(ahead));
  const uint32_t f0 = s.chunk("front_0"), f1 = s.chunk("front_1"), f2 = s.chunk("front_2"), f3 = s.chunk("front_3");
  auto resident = [&](uint32_t c) { return c == f0; };
  auto chunks = [](const std::vector<vgr::PrefetchChoice>& v) {
    std::vector<uint32_t> out;
    for (const auto& p : v) out.push_back(p.chunk);
    return out;
  };
  const uint64_t lots = uint64_t(1) << 40;
  std::vector<vgr::PrefetchChoice> all = vgr::plan_prefetch(m, s.state, predicted, 0, 0.5f, resident, lots);
  EXPECT_EQ(chunks(all), (std::vector<uint32_t>{f1, f2, f3}));
  // Distances from the first predicted eye (z = 5) to the boxes.
  ASSERT_EQ(all.size(), 3u);
  EXPECT_NEAR(all[0].distance, 7.0f, 1e-4f);
  EXPECT_NEAR(all[1].distance, 10.0f, 1e-4f);
  // Cut where the next chunk no longer fits the room, and at the count.
  const uint64_t room = vgr::chunk_bytes(m.chunks[f1]) + vgr::chunk_bytes(m.chunks[f2]);
  EXPECT_EQ(chunks(vgr::plan_prefetch(m, s.state, predicted, 0, 0.5f, resident, room)),
            (std::vector<uint32_t>{f1, f2}));
  EXPECT_EQ(chunks(vgr::plan_prefetch(m, s.state, predicted, 0, 0.5f, resident, room - 1)),
            (std::vector<uint32_t>{f1}));
  EXPECT_EQ(chunks(vgr::plan_prefetch(m, s.state, predicted, 0, 0.5f, resident, lots, 2)),
            (std::vector<uint32_t>{f1, f2}));
  EXPECT_TRUE(vgr::plan_prefetch(m, s.state, {}, 0, 0.5f, resident, lots).empty());
}
