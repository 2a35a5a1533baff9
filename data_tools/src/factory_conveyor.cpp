// Factory parts along a production line: conveyor segments, car bodies on
// skids (the dynamic one rides the infeed with its motion files), safety
// fences and control cabinets (docs/architecture.md §6).
#include "factory_scene.hpp"

#include <vgr/format/dynamics.hpp>

#include <algorithm>
#include <cmath>
#include <tuple>

namespace data_tools::factory {

// One conveyor segment [x, x + kPitch) at the line: frame (rails, legs, ties)
// and rollers, two objects.
void conveyor_segment(Ctx& c, float x) {
  const std::string name = c.hall_name() + "/line/conveyor_" + num(++c.conveyors);
  const glm::mat4 t = c.at({x, 0.0f, c.line_z});
  Mesh frame;
  for (float z : {-0.64f, 0.64f}) {
    add_box(frame, {0.0f, 0.40f, z - 0.03f}, {kPitch, 0.52f, z + 0.03f});           // side rail (channel)
    for (float lx : {0.35f, 0.5f * kPitch, kPitch - 0.35f}) {
      add_box(frame, {lx - 0.04f, 0.0f, z - 0.04f}, {lx + 0.04f, 0.40f, z + 0.04f});  // leg
      add_box(frame, {lx - 0.09f, 0.0f, z - 0.09f}, {lx + 0.09f, 0.012f, z + 0.09f});  // foot plate
    }
  }
  for (float lx : {0.35f, 0.5f * kPitch, kPitch - 0.35f})
    add_beam(frame, {lx, 0.14f, -0.6f}, {lx, 0.14f, 0.6f}, 0.05f, 0.05f);            // cross tie
  emit(c, name + "/frame", frame, t);
  frame = Mesh{};

  Mesh rollers;
  const float r = 0.045f;
  for (float rx = 0.125f; rx < kPitch; rx += 0.25f)
    add_cylinder(rollers, {rx, kRollerTop - r, -0.6f}, {rx, kRollerTop - r, 0.6f}, r, c.det.segments, true);
  emit(c, name + "/rollers", rollers, t);
}

// Skid (the carrier a body rides on) centred at the origin, on the rollers.
Mesh skid_mesh(float length) {
  Mesh m;
  const float y0 = kRollerTop;
  for (float z : {-0.45f, 0.45f}) add_box(m, {-0.5f * length, y0, z - 0.04f}, {0.5f * length, y0 + 0.1f, z + 0.04f});
  for (float x : {-0.4f * length, 0.0f, 0.4f * length})
    add_beam(m, {x, y0 + 0.05f, -0.49f}, {x, y0 + 0.05f, 0.49f}, 0.06f, 0.06f);
  for (float x : {-0.3f * length, 0.3f * length})
    for (float z : {-0.45f, 0.45f}) add_box(m, {x - 0.03f, y0 + 0.1f, z - 0.03f}, {x + 0.03f, y0 + kSkidHeight, z + 0.03f});
  return m;
}

// Car body (OpenSubdiv-refined cage) + its skid at line position x (hall-local).
// Returns the two object ids.
std::pair<uint32_t, uint32_t> car_on_skid(Ctx& c, float x, ObjectKind kind) {
  Rng rng = Rng::derive(c.seed, 100, uint64_t(c.cars + 1));
  CarShape shape = random_car_shape(rng);
  const std::string name = "car_body_" + num(++c.cars);
  const glm::mat4 body_t = c.at({x, kRollerTop + kSkidHeight, c.line_z});
  const glm::mat4 skid_t = c.at({x, 0.0f, c.line_z});
  uint32_t body = emit_subdiv(c, name, car_body_cage(shape), c.det.car_level, body_t, kind);
  uint32_t skid = emit(c, "skid_" + num(c.cars), skid_mesh(shape.length * 0.95f), skid_t, kind);
  return {body, skid};
}

// The dynamic car: rides the two infeed segments in one takt, then the cycle
// repeats (the next body takes its place). Motion files for body and skid.
void dynamic_car(Ctx& c) {
  const float x_start = kLineX0 + 0.5f * kPitch, x_end = kLineX0 + 1.5f * kPitch;
  const double takt_s = 30.0;
  auto [body, skid] = car_on_skid(c, x_start, ObjectKind::Dynamic);
  const int n = c.cars;
  for (auto [id, name, y] : {std::tuple{body, "car_body_" + num(n), kRollerTop + kSkidHeight},
                             std::tuple{skid, "skid_" + num(n), 0.0f}}) {
    vgr::Motion m;
    m.object = name;
    m.wrap = vgr::MotionWrap::Repeat;
    // Three keys: constant speed along +x (the middle key makes the path a
    // polyline a reader can sample; rotation stays identity on a straight line).
    for (int k = 0; k <= 2; ++k)
      m.keys.push_back({takt_s * k / 2.0, c.origin + glm::vec3(glm::mix(x_start, x_end, k / 2.0f), y, c.line_z),
                        glm::quat(1, 0, 0, 0)});
    const std::string rel = "motion/" + name + ".json";
    c.sink.file(rel, vgr::serialize_motion(m));
    c.sink.motion(id, rel);
  }
}

// Safety fence along x from x0 to x1 at hall-local z: posts every panel, wire
// mesh panels between them. Posts one object, every panel one object.
void fence(Ctx& c, float x0, float x1, float z) {
  const std::string name = "fence_" + num(++c.fences);
  const glm::mat4 t = c.at({0, 0, z});
  const int panels = std::max(1, int(std::round((x1 - x0) / 1.3f)));
  const float pw = (x1 - x0) / panels, height = 2.2f;
  Mesh posts;
  for (int i = 0; i <= panels; ++i) {
    const float x = x0 + pw * i;
    add_box(posts, {x - 0.03f, 0.0f, -0.03f}, {x + 0.03f, height, 0.03f});
    add_box(posts, {x - 0.08f, 0.0f, -0.08f}, {x + 0.08f, 0.01f, 0.08f});
  }
  emit(c, name + "/posts", posts, t);
  posts = Mesh{};
  const float pitch = c.det.wire_pitch, wire = 0.004f;
  for (int i = 0; i < panels; ++i) {
    Mesh p;
    const float a = x0 + pw * i + 0.04f, b = x0 + pw * (i + 1) - 0.04f, y0 = 0.15f, y1 = height - 0.05f;
    // Frame tubes.
    add_box(p, {a, y0, -0.015f}, {b, y0 + 0.03f, 0.015f});
    add_box(p, {a, y1 - 0.03f, -0.015f}, {b, y1, 0.015f});
    add_box(p, {a, y0, -0.015f}, {a + 0.03f, y1, 0.015f});
    add_box(p, {b - 0.03f, y0, -0.015f}, {b, y1, 0.015f});
    // Welded wire mesh.
    for (float x = a + 0.03f + pitch; x < b - 0.03f; x += pitch)
      add_box(p, {x - wire, y0 + 0.03f, -wire}, {x + wire, y1 - 0.03f, wire});
    for (float y = y0 + 0.03f + pitch; y < y1 - 0.03f; y += pitch)
      add_box(p, {a + 0.03f, y - wire, wire}, {b - 0.03f, y + wire, 3 * wire});
    emit(c, name + "/panel_" + num(i + 1), p, t);
  }
}

void cabinet(Ctx& c, const glm::vec3& pos, const std::string& name) {
  Mesh m;
  add_box(m, {-0.6f, 0.0f, -0.25f}, {0.6f, 2.0f, 0.25f});
  add_box(m, {-0.65f, 2.0f, -0.3f}, {0.65f, 2.05f, 0.3f});
  for (float x : {-0.05f, 0.05f}) add_box(m, {x - 0.015f, 1.0f, -0.29f}, {x + 0.015f, 1.2f, -0.25f});  // handles
  // Signal tower.
  for (int k = 0; k < 3; ++k)
    add_cylinder(m, {0.4f, 2.05f + 0.1f * k, 0}, {0.4f, 2.14f + 0.1f * k, 0}, 0.04f, c.det.segments);
  emit(c, name, m, c.at(pos));
}

}  // namespace data_tools::factory
