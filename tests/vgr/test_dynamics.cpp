// vgr/dynamics: motion and deformable file formats, rigid motion evaluation,
// OpenSubdiv refinement (PrimvarRefiner vs StencilTable paths).
#include "box_mesh.hpp"

#include <vgr/format/dynamics.hpp>

#include <ssdf/reference/groundtruth.hpp>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>

namespace {

vgr::Motion line_motion() {
  vgr::Motion m;
  m.object = "car";
  m.keys = {{0.0, {0, 0, 0}, glm::quat(1, 0, 0, 0)},
            {10.0, {5, 0, 0}, glm::quat(1, 0, 0, 0)},
            {20.0, {5, 0, 5}, glm::angleAxis(float(M_PI / 2), glm::vec3(0, 1, 0))}};
  return m;
}

glm::vec3 origin_of(const glm::mat4& m) { return glm::vec3(m[3]); }

// Distance from p to the polyline of the motion's key translations.
float distance_to_path(const vgr::Motion& m, const glm::vec3& p) {
  float best = INFINITY;
  for (size_t k = 0; k + 1 < m.keys.size(); ++k) {
    glm::vec3 a = m.keys[k].translation, b = m.keys[k + 1].translation;
    float u = std::clamp(glm::dot(p - a, b - a) / glm::dot(b - a, b - a), 0.0f, 1.0f);
    best = std::min(best, glm::length(p - (a + u * (b - a))));
  }
  return best;
}

// Unit cube cage: 8 vertices, 6 quads, outward orientation.
vgr::SubdivCage cube_cage() {
  vgr::SubdivCage c;
  for (int i = 0; i < 8; ++i) c.vertices.push_back({(i & 1) ? 0.5f : -0.5f, (i & 2) ? 0.5f : -0.5f, (i & 4) ? 0.5f : -0.5f});
  c.face_sizes.assign(6, 4);
  c.face_indices = {0, 4, 6, 2, 1, 3, 7, 5, 0, 1, 5, 4, 2, 6, 7, 3, 0, 2, 3, 1, 4, 5, 7, 6};
  return c;
}

vgr::DeformableSpec wavy_cube(int level) {
  vgr::DeformableSpec s;
  s.object = "cube";
  s.cage = cube_cage();
  s.level = level;
  s.weights = {0, 1, 1, 1, 1, 1, 1, 0};  // vertices 0 and 7 pinned
  s.waves.push_back({{0.0f, 0.1f, 0.0f}, 0.5, {2.0f, 0.0f, 0.0f}, 0.3});
  return s;
}

void expect_error(const std::function<void()>& f, const std::string& file, const std::string& field) {
  try {
    f();
    ADD_FAILURE() << "no error for " << field;
  } catch (const vgr::PackageError& e) {
    std::string msg = e.what();
    EXPECT_NE(msg.find(file), std::string::npos) << msg;
    EXPECT_NE(msg.find(field), std::string::npos) << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
}

}  // namespace

TEST(Motion, KeysInterpolateAndRepeat) {
  vgr::Motion m = line_motion();
  EXPECT_DOUBLE_EQ(m.period(), 20.0);
  EXPECT_EQ(origin_of(motion_transform(m, 0.0)), glm::vec3(0, 0, 0));
  glm::vec3 p5 = origin_of(motion_transform(m, 5.0));
  EXPECT_NEAR(p5.x, 2.5f, 1e-5f);
  EXPECT_NEAR(p5.z, 0.0f, 1e-5f);
  // Repeat: t and t + k*period give the same pose, negative times too.
  for (double t : {1.0, 7.5, 13.0, 19.9}) {
    glm::mat4 a = motion_transform(m, t), b = motion_transform(m, t + 40.0), c = motion_transform(m, t - 20.0);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        EXPECT_NEAR(a[i][j], b[i][j], 1e-4f);
        EXPECT_NEAR(a[i][j], c[i][j], 1e-4f);
      }
  }
  // Rotation slerps: halfway through the last segment = 45 degrees about +Y.
  glm::mat4 r = motion_transform(m, 15.0);
  glm::vec3 x_axis = glm::vec3(r * glm::vec4(1, 0, 0, 0));
  EXPECT_NEAR(x_axis.x, std::cos(M_PI / 4), 1e-4);
  EXPECT_NEAR(x_axis.z, -std::sin(M_PI / 4), 1e-4);
  // Clamp holds the last pose.
  m.wrap = vgr::MotionWrap::Clamp;
  EXPECT_NEAR(origin_of(motion_transform(m, 100.0)).z, 5.0f, 1e-5f);
  EXPECT_NEAR(origin_of(motion_transform(m, -3.0)).x, 0.0f, 1e-5f);
}

TEST(Motion, StaysOnThePathAndInsideSweptBounds) {
  vgr::Motion m = line_motion();
  vgr::Aabb body{{-1, 0, -0.5f}, {1, 1, 0.5f}};
  vgr::Aabb swept = motion_swept_bounds(m, body);
  for (int i = 0; i <= 400; ++i) {
    double t = 0.1 * i - 5.0;
    glm::mat4 x = motion_transform(m, t);
    EXPECT_LT(distance_to_path(m, origin_of(x)), 1e-4f) << t;
    EXPECT_TRUE(swept.contains(body.transformed(x), 1e-4f)) << t;
  }
}

TEST(Motion, SerializeRoundTrip) {
  vgr::Motion m = line_motion();
  vgr::Motion back = vgr::parse_motion(vgr::serialize_motion(m), "motion/car.json");
  ASSERT_EQ(back.keys.size(), m.keys.size());
  for (size_t k = 0; k < m.keys.size(); ++k) {
    EXPECT_EQ(back.keys[k].t, m.keys[k].t);
    EXPECT_EQ(back.keys[k].translation, m.keys[k].translation);
    EXPECT_NEAR(glm::dot(back.keys[k].rotation, m.keys[k].rotation), 1.0f, 1e-6f);
  }
  EXPECT_EQ(back.object, "car");
}

TEST(Motion, BadFilesNameFileAndField) {
  const std::string f = "motion/bad.json";
  expect_error([&] { vgr::parse_motion("{not json", f); }, f, "not valid JSON");
  expect_error([&] { vgr::parse_motion("[1,2]", f); }, f, "(root)");
  expect_error([&] { vgr::parse_motion(R"({"format":"ssdf-scene","version":1})", f); }, f, "format");
  expect_error([&] { vgr::parse_motion(R"({"format":"ssdf-motion","version":7,"keys":[]})", f); }, f, "version");
  expect_error([&] { vgr::parse_motion(R"({"format":"ssdf-motion","version":1})", f); }, f, "keys");
  expect_error([&] { vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"keys":[{"t":0,"translation":[0,0,0]}]})", f); },
               f, "at least 2");
  expect_error([&] {
    vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"keys":[{"t":1,"translation":[0,0,0]},{"t":1,"translation":[1,0,0]}]})", f);
  }, f, "keys[1].t");
  expect_error([&] {
    vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"keys":[{"t":0,"translation":[0,0]},{"t":1,"translation":[1,0,0]}]})", f);
  }, f, "keys[0].translation");
  expect_error([&] {
    vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"keys":[{"t":0,"translation":[0,0,0],"rotation":[0,0,0,2]},{"t":1,"translation":[1,0,0]}]})", f);
  }, f, "keys[0].rotation");
  expect_error([&] {
    vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"wrap":"bounce","keys":[{"t":0,"translation":[0,0,0]},{"t":1,"translation":[1,0,0]}]})", f);
  }, f, "wrap");
  expect_error([&] {
    vgr::parse_motion(R"({"format":"ssdf-motion","version":1,"keys":[{"t":"zero","translation":[0,0,0]},{"t":1,"translation":[1,0,0]}]})", f);
  }, f, "keys[0].t");
}

TEST(Subdiv, RefinedCountsAndHull) {
  vgr::SubdivCage cube = cube_cage();
  ASSERT_EQ(vgr::validate_cage(cube), "");
  for (int level = 0; level <= 4; ++level) {
    vgr::ChunkMesh m = vgr::refine_cage(cube, level);
    EXPECT_EQ(m.triangle_count(), vgr::refined_triangle_count(cube, level));
    EXPECT_EQ(m.triangle_count(), level == 0 ? 12u : 12u << (2 * level));
    // Catmull-Clark points are convex combinations of the cage: inside its box.
    for (size_t v = 0; v < m.vertex_count(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_LE(std::abs(m.positions[3 * v + k]), 0.5f + 1e-6f);
    for (uint32_t i : m.indices) EXPECT_LT(i, m.vertex_count());
  }
  // Smooth refinement pulls the cube towards a sphere-like blob: the refined
  // corner lies well inside the cage corner, unless the edges are creased.
  vgr::ChunkMesh smooth = vgr::refine_cage(cube, 3);
  float smooth_max = 0;
  for (float p : smooth.positions) smooth_max = std::max(smooth_max, std::abs(p));
  vgr::SubdivCage sharp = cube;
  for (uint32_t f = 0; f < 6; ++f)
    for (uint32_t k = 0; k < 4; ++k) sharp.creases.push_back({sharp.face_indices[4 * f + k], sharp.face_indices[4 * f + (k + 1) % 4], 10.0f});
  ASSERT_EQ(vgr::validate_cage(sharp), "");
  vgr::ChunkMesh crisp = vgr::refine_cage(sharp, 3);
  float crisp_max = 0;
  for (float p : crisp.positions) crisp_max = std::max(crisp_max, std::abs(p));
  EXPECT_LT(smooth_max, 0.45f);
  EXPECT_NEAR(crisp_max, 0.5f, 1e-5f);
}

TEST(Subdiv, ValidateNamesTheDefect) {
  vgr::SubdivCage c = cube_cage();
  c.face_indices[5] = 99;
  EXPECT_NE(vgr::validate_cage(c).find("face_indices[5]"), std::string::npos);
  c = cube_cage();
  c.face_sizes[0] = 2;
  EXPECT_NE(vgr::validate_cage(c).find("face_sizes[0]"), std::string::npos);
  c = cube_cage();
  c.creases.push_back({0, 7, 1.0f});  // a diagonal, not an edge
  EXPECT_NE(vgr::validate_cage(c).find("creases[0]"), std::string::npos);
  EXPECT_THROW(vgr::refine_cage(c, 2), std::invalid_argument);
  EXPECT_THROW(vgr::refine_cage(cube_cage(), 9), std::invalid_argument);
}

TEST(Deformable, StencilsMatchPrimvarRefinerAtRest) {
  for (int level : {0, 1, 3}) {
    vgr::DeformableSpec s = wavy_cube(level);
    vgr::DeformableModel model(s);
    vgr::ChunkMesh ref = vgr::refine_cage(s.cage, level);
    vgr::ChunkMesh at0 = model.mesh_at(0.0);
    ASSERT_EQ(at0.positions.size(), ref.positions.size());
    EXPECT_EQ(at0.indices, ref.indices);
    for (size_t i = 0; i < ref.positions.size(); ++i) EXPECT_NEAR(at0.positions[i], ref.positions[i], 1e-5f);
  }
}

TEST(Deformable, AnimationMovesAndIsPeriodic) {
  vgr::DeformableSpec s = wavy_cube(2);
  vgr::DeformableModel model(s);
  std::vector<float> p0, p1, p2;
  model.evaluate(0.0, p0);
  model.evaluate(0.5, p1);
  model.evaluate(2.5, p2);  // frequency 0.5 Hz: one period later
  float moved = 0;
  for (size_t i = 0; i < p0.size(); ++i) moved = std::max(moved, std::abs(p1[i] - p0[i]));
  EXPECT_GT(moved, 0.01f);
  for (size_t i = 0; i < p1.size(); ++i) EXPECT_NEAR(p1[i], p2[i], 1e-5f);
  // Pinned cage vertices stay put.
  std::vector<glm::vec3> cage = animate_cage(s, 0.7);
  EXPECT_EQ(cage[0], s.cage.vertices[0]);
  EXPECT_EQ(cage[7], s.cage.vertices[7]);
  EXPECT_NE(cage[3], s.cage.vertices[3]);
}

TEST(Deformable, SerializeRoundTrip) {
  vgr::DeformableSpec s = wavy_cube(3);
  s.cage.creases.push_back({0, 4, 1.5f});
  vgr::DeformableSpec back = vgr::parse_deformable(vgr::serialize_deformable(s), "deformable/cube.json");
  EXPECT_EQ(back.level, 3);
  EXPECT_EQ(back.cage.vertices, s.cage.vertices);
  EXPECT_EQ(back.cage.face_indices, s.cage.face_indices);
  ASSERT_EQ(back.cage.creases.size(), 1u);
  EXPECT_EQ(back.cage.creases[0].sharpness, 1.5f);
  EXPECT_EQ(back.weights, s.weights);
  ASSERT_EQ(back.waves.size(), 1u);
  EXPECT_EQ(back.waves[0].frequency_hz, 0.5);
  std::vector<float> a, b;
  vgr::DeformableModel(s).evaluate(1.3, a);
  vgr::DeformableModel(back).evaluate(1.3, b);
  EXPECT_EQ(a, b);
}

TEST(Deformable, BadFilesNameFileAndField) {
  const std::string f = "deformable/bad.json";
  const std::string good = vgr::serialize_deformable(wavy_cube(2));
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
  };
  EXPECT_NO_THROW(vgr::parse_deformable(good, f));
  expect_error([&] { vgr::parse_deformable(good.substr(0, good.size() / 2), f); }, f, "not valid JSON");
  expect_error([&] { vgr::parse_deformable(edit("\"level\": 2", "\"level\": 12"), f); }, f, "level");
  expect_error([&] { vgr::parse_deformable(edit("\"level\": 2", "\"level\": \"two\""), f); }, f, "level");
  expect_error([&] { vgr::parse_deformable(edit("\"scheme\": \"catmark\"", "\"scheme\": \"loop\""), f); }, f, "scheme");
  expect_error([&] { vgr::parse_deformable(edit("\"weights\": [", "\"weights\": [1,"), f); }, f, "weights");
  expect_error([&] { vgr::parse_deformable(edit("\"face_indices\": [\n   0,", "\"face_indices\": [\n   42,"), f); }, f,
               "face_indices[0]");
  expect_error([&] { vgr::parse_deformable(edit("\"type\": \"waves\"", "\"type\": \"keyframes\""), f); }, f,
               "animation.type");
  expect_error([&] { vgr::parse_deformable(edit("\"frequency_hz\": 0.5", "\"frequency_hz\": -1"), f); }, f,
               "animation.waves[0].frequency_hz");
  expect_error([&] { vgr::parse_deformable(edit("\"cage\": {", "\"cagey\": {"), f); }, f, "cage");
}

// The Embree truth follows dynamics by updates (ssdf::GroundTruthScene dynamic
// scenes, RTC_BUILD_QUALITY_REFIT): moving one mesh and re-committing answers
// exactly as a scene built from scratch in the new pose; misuse is an error.
TEST(GroundTruthRefit, UpdatedMeshAnswersLikeAFreshBuild) {
  const vgr_test::BoxMesh unit = vgr_test::box_mesh({0, 0, 0}, {1, 1, 1});
  const vgr_test::BoxMesh half = vgr_test::box_mesh({0, 0, 0}, {0.5f, 0.5f, 0.5f});
  const std::vector<float>& pa = unit.positions;
  const std::vector<float>& pb = half.positions;
  const std::vector<uint32_t>& ta = unit.indices;
  const std::vector<uint32_t>& tb = half.indices;
  const glm::mat4 rest = glm::translate(glm::mat4(1.0f), glm::vec3(3, 0, 0));
  const glm::mat4 moved = glm::translate(glm::mat4(1.0f), glm::vec3(1.6f, 0.2f, 0.1f)) *
                          glm::rotate(glm::mat4(1.0f), 0.4f, glm::vec3(0, 1, 0));
  ssdf::GroundTruthScene dyn(0, /*dynamic=*/true);
  dyn.add_mesh(1, pa, ta);
  const uint32_t h = dyn.add_mesh(2, pb, tb, rest, /*refittable=*/true);
  dyn.commit();
  std::vector<glm::vec3> pts;
  for (int i = 0; i < 64; ++i) pts.push_back({-0.5f + 0.07f * i, 0.3f + 0.01f * i, 0.4f - 0.005f * i});
  const std::vector<ssdf::PointQueryResult> before = dyn.query_points(pts, INFINITY, 1);
  dyn.update_mesh(h, pb, moved);
  EXPECT_THROW(dyn.query_points(pts, INFINITY, 1), ssdf::GroundTruthError);  // not committed yet
  dyn.commit();
  ssdf::GroundTruthScene fresh;
  fresh.add_mesh(1, pa, ta);
  fresh.add_mesh(2, pb, tb, moved);
  fresh.commit();
  const std::vector<ssdf::PointQueryResult> a = dyn.query_points(pts, INFINITY, 1), b = fresh.query_points(pts, INFINITY, 1);
  ASSERT_EQ(a.size(), b.size());
  int changed = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].distance, b[i].distance) << i;
    EXPECT_EQ(a[i].object_id, b[i].object_id) << i;
    changed += a[i].distance != before[i].distance;
  }
  EXPECT_GT(changed, 32);  // the move mattered
  // Same topology only; static scenes have no updates.
  std::vector<float> fewer(pb.begin(), pb.end() - 3);
  EXPECT_THROW(dyn.update_mesh(h, fewer, moved), std::invalid_argument);
  EXPECT_THROW(dyn.update_mesh(99, pb, moved), std::invalid_argument);
  EXPECT_THROW(fresh.update_mesh(1, pb, moved), ssdf::GroundTruthError);
  EXPECT_THROW(dyn.add_mesh(3, pb, tb), ssdf::GroundTruthError);  // no new meshes after the first commit
}
