// Factory part: a six-axis robot posed by planar IK, links as separate
// objects, with an optional deformable dress-pack hose (docs/architecture.md §6).
#include "factory_scene.hpp"

#include <vgr/format/dynamics.hpp>

#include <algorithm>
#include <cmath>

namespace data_tools::factory {

namespace {

// Planar 2-link IK in the robot's vertical plane (x toward the work, y up):
// shoulder s, link lengths l1, l2, wrist target w. Elbow-up solution.
void two_link_ik(glm::vec2 s, float l1, float l2, glm::vec2 w, glm::vec2& elbow, float& upper_angle, float& fore_angle) {
  glm::vec2 d = w - s;
  float r = glm::length(d);
  r = std::clamp(r, std::abs(l1 - l2) + 0.05f, l1 + l2 - 0.02f);
  d = glm::normalize(d) * r;
  const float base = std::atan2(d.y, d.x);
  const float cosine = std::clamp((l1 * l1 + r * r - l2 * l2) / (2.0f * l1 * r), -1.0f, 1.0f);
  upper_angle = base + std::acos(cosine);
  elbow = s + l1 * glm::vec2(std::cos(upper_angle), std::sin(upper_angle));
  glm::vec2 f = (s + d) - elbow;
  fore_angle = std::atan2(f.y, f.x);
}

glm::mat4 rot_y(float a) { return glm::rotate(glm::mat4(1.0f), a, glm::vec3(0, 1, 0)); }
glm::mat4 rot_z(float a) { return glm::rotate(glm::mat4(1.0f), a, glm::vec3(0, 0, 1)); }
glm::mat4 trans(const glm::vec3& v) { return glm::translate(glm::mat4(1.0f), v); }

}  // namespace

// A six-axis robot at hall-local `pos` whose x axis points along `facing`
// (radians about +Y from +X), reaching for a point `reach` metres away at
// height `height`. Links are separate objects; transforms are the forward
// kinematics at this pose. With `hose`, a deformable dress-pack hose runs
// from the turret to the forearm.
void robot(Ctx& c, const glm::vec3& pos, float facing, float reach, float height, bool hose) {
  Rng rng = Rng::derive(c.seed, 200, uint64_t(c.robots + 1));
  const std::string name = "robot_" + num(++c.robots);
  const float yaw = facing + rng.rangef(-0.35f, 0.35f);
  const glm::mat4 base = c.at(pos) * rot_y(yaw);
  const int seg = c.det.segments, lv = c.det.link_level;

  Mesh m;
  add_box(m, {-0.45f, 0.0f, -0.45f}, {0.45f, 0.22f, 0.45f});
  add_cylinder(m, {0, 0.22f, 0}, {0, 0.45f, 0}, 0.33f, 2 * seg);
  emit(c, name + "/base", m, base);
  m = Mesh{};

  // Turret: a rounded housing plus the axis-2 motor.
  const glm::mat4 turret = base * trans({0, 0.45f, 0});
  add_cylinder(m, {-0.15f, 0.32f, 0.3f}, {-0.15f, 0.32f, 0.5f}, 0.11f, seg);
  add_cylinder(m, {0.2f, 0.5f, -0.26f}, {0.2f, 0.5f, 0.26f}, 0.17f, seg);  // shoulder hub
  if (!c.sink.counting()) m.append(vgr::refine_cage(rounded_box_cage({0.32f, 0.25f, 0.28f}, 0.08f), lv), trans({0.02f, 0.25f, 0}));
  else c.sink.count(vgr::refined_triangle_count(rounded_box_cage({0.32f, 0.25f, 0.28f}, 0.08f), lv));
  emit(c, name + "/turret", m, turret);
  m = Mesh{};

  // Pose: the wrist points at the target from above; IK for the two arms.
  const float l1 = 1.05f, l2 = 1.0f, tool = 0.48f;
  const float wrist_angle = -rng.rangef(0.35f, 0.9f);
  const glm::vec2 shoulder{0.2f, 0.95f};
  const glm::vec2 tip{reach, height};
  const glm::vec2 wrist = tip - tool * glm::vec2(std::cos(wrist_angle), std::sin(wrist_angle));
  glm::vec2 elbow;
  float a_upper, a_fore;
  two_link_ik(shoulder, l1, l2, wrist, elbow, a_upper, a_fore);

  auto link = [&](const std::string& part, const glm::vec3& half, const glm::vec3& centre, const glm::mat4& frame,
                  const std::function<void(Mesh&)>& extra) {
    Mesh lm;
    extra(lm);
    const vgr::SubdivCage cage = rounded_box_cage(half, 0.06f);
    if (!c.sink.counting()) lm.append(vgr::refine_cage(cage, lv), trans(centre));
    else c.sink.count(vgr::refined_triangle_count(cage, lv));
    emit(c, name + "/" + part, lm, frame);
  };
  // Upper arm frame: +Y along the link.
  const glm::mat4 upper_local = trans({shoulder.x, shoulder.y, 0}) * rot_z(a_upper - 0.5f * kPi);
  link("upper_arm", {0.12f, 0.6f, 0.14f}, {0, 0.5f, 0}, base * upper_local, [&](Mesh& lm) {
    add_cylinder(lm, {0, l1, -0.2f}, {0, l1, 0.2f}, 0.14f, seg);  // elbow hub
  });
  // Forearm frame: +X along the link.
  const glm::mat4 fore_local = trans({elbow.x, elbow.y, 0}) * rot_z(a_fore);
  link("forearm", {0.6f, 0.1f, 0.11f}, {0.38f, 0, 0}, base * fore_local, [&](Mesh& lm) {
    add_cylinder(lm, {-0.42f, 0, 0}, {-0.2f, 0, 0}, 0.12f, seg);   // axis-4 motor
  });
  // Wrist + gripper (spot-welding style fingers).
  const glm::mat4 wrist_t = base * trans({wrist.x, wrist.y, 0}) * rot_z(wrist_angle);
  Mesh w;
  add_cylinder(w, {0, 0, 0}, {0.18f, 0, 0}, 0.07f, seg);
  add_cylinder(w, {0, 0, -0.09f}, {0, 0, 0.09f}, 0.08f, seg);
  emit(c, name + "/wrist", w, wrist_t);
  Mesh g;
  add_cylinder(g, {0, 0, 0}, {0.03f, 0, 0}, 0.095f, seg);
  add_box(g, {0.03f, -0.08f, -0.1f}, {0.13f, 0.08f, 0.1f});
  const float open = rng.rangef(0.03f, 0.07f);
  for (float y : {-open, open}) add_box(g, {0.13f, y - 0.015f, -0.03f}, {tool - 0.18f, y + 0.015f, 0.03f});
  emit(c, name + "/gripper", g, wrist_t * trans({0.18f, 0, 0}));

  if (!hose) return;
  // Dress-pack hose in the base frame: from the back of the turret, over the
  // shoulder on the +z side, to the rear of the forearm; pinned at both ends.
  const glm::vec3 a{-0.3f, 0.45f + 0.42f, 0.22f};
  const glm::vec3 b = glm::vec3(fore_local * glm::vec4(-0.3f, 0.12f, 0.16f, 1.0f));
  const glm::vec3 ca = a + glm::vec3(-0.25f, 0.55f, 0.1f), cb = b + glm::vec3(-0.35f, 0.35f, 0.08f);
  std::vector<glm::vec3> path;
  constexpr int kRings = 12;
  for (int k = 0; k < kRings; ++k) {
    const float u = float(k) / (kRings - 1), v = 1.0f - u;
    path.push_back(v * v * v * a + 3 * v * v * u * ca + 3 * v * u * u * cb + u * u * u * b);  // cubic Bezier
  }
  constexpr int kRing = 6;
  vgr::DeformableSpec spec;
  spec.object = name + "/hose";
  spec.cage = tube_cage(path, 0.035f, kRing);
  spec.level = c.det.hose_level;
  for (int k = 0; k < kRings; ++k)
    for (int j = 0; j < kRing; ++j) spec.weights.push_back(std::sin(kPi * float(k) / (kRings - 1)));
  const glm::vec3 along = glm::normalize(b - a);
  spec.waves.push_back({{0.0f, 0.0f, 0.06f}, 0.4, 3.0f * along, 0.0});
  spec.waves.push_back({{0.0f, 0.04f, 0.0f}, 0.7, 5.0f * along, 1.0});
  const std::string rel = "deformable/" + name + "_hose.json";
  uint32_t id = c.sink.object(spec.object, ObjectKind::Deformable, base);
  if (c.sink.counting()) {
    c.sink.count(vgr::refined_triangle_count(spec.cage, spec.level));
  } else {
    // The chunks hold exactly what DeformableModel evaluates at t = 0.
    vgr::DeformableModel model(spec);
    c.sink.mesh(id, model.mesh_at(0.0));
  }
  c.sink.file(rel, vgr::serialize_deformable(spec));
  c.sink.deformable(id, rel);
}

}  // namespace data_tools::factory
