// `ssdf-data generate-factory` (docs/architecture.md §6, §9): a deterministic factory plant.
//
// [SECTION] Sinks     — where generated objects go: the package writer, or a
//                        counter for the planning dry runs
// [SECTION] Parts     — conveyors, car bodies + skids, robots (+ hose), fences,
//                        cabinets, racks, hall shell, pipes, cable trays
// [SECTION] Layout    — halls of lines of stations + storage
// [SECTION] Planning  — detail level (fixed) and station count from --triangles
// [SECTION] Entry     — generate_factory()
//
// Layout (world: metres, +Y up): halls stand side by side along +Z. A hall
// holds 1-4 production lines along +X, 14 m apart (line l at hall-local
// z = -4 + 14 l), plus a storage bay on the +Z side: 30 m wide with one
// line, 14 m more per extra line, ~9.8 m high at the ridge; its length grows
// with its longest line (6.5 m station pitch, at most 16 stations). A line:
// two infeed segments (the dynamic car body travels over them), one segment
// per station (car body on a skid, a robot on each side, safety fences behind
// the robots, a control cabinet) and an outfeed. Racks line the +Z wall,
// pipes and cable trays run under the roof trusses above every line.
// Scaling (Planning): the triangle target sets the number of stations at a
// fixed level of detail; stations fill lines, lines fill halls, in order.
//
// Memory: every object is generated, handed to PackageWriter::add_mesh (which
// chunks, encodes and writes it at once) and freed: at most one mesh (the
// largest, a refined car body) is alive at a time, whatever --triangles is.
#include <data_tools/factory.hpp>

#include "factory_mesh.hpp"

#include <vgr/format/dynamics.hpp>

#include <nlohmann/json.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace data_tools {

namespace {

using namespace factory;
using vgr::ObjectKind;
constexpr float kPi = std::numbers::pi_v<float>;

// ---------------------------------------------------------------------------
// [SECTION] Sinks
// ---------------------------------------------------------------------------

class Sink {
 public:
  virtual ~Sink() = default;
  // Counting sinks take triangle counts instead of meshes (the dry runs of
  // the planner skip OpenSubdiv refinement: refined_triangle_count is exact).
  virtual bool counting() const = 0;
  virtual uint32_t object(const std::string& name, ObjectKind kind, const glm::mat4& transform) = 0;
  virtual void mesh(uint32_t id, const Mesh& m) = 0;
  virtual void mesh(uint32_t id, const vgr::ChunkMesh& m) = 0;
  virtual void count(uint64_t triangles) = 0;
  virtual void file(const std::string& relative_path, const std::string& text) = 0;
  virtual void motion(uint32_t id, const std::string& relative_path) = 0;
  virtual void deformable(uint32_t id, const std::string& relative_path) = 0;
  virtual uint64_t triangles() const = 0;
  uint32_t objects = 0;
};

class CountingSink final : public Sink {
 public:
  bool counting() const override { return true; }
  uint32_t object(const std::string&, ObjectKind, const glm::mat4&) override { return ++objects; }
  void mesh(uint32_t, const Mesh& m) override { tris_ += m.triangle_count(); }
  void mesh(uint32_t, const vgr::ChunkMesh& m) override { tris_ += m.triangle_count(); }
  void count(uint64_t t) override { tris_ += t; }
  void file(const std::string&, const std::string&) override {}
  void motion(uint32_t, const std::string&) override {}
  void deformable(uint32_t, const std::string&) override {}
  uint64_t triangles() const override { return tris_; }

 private:
  uint64_t tris_ = 0;
};

class WriterSink final : public Sink {
 public:
  explicit WriterSink(PackageWriter& w) : w_(w) {}
  bool counting() const override { return false; }
  uint32_t object(const std::string& name, ObjectKind kind, const glm::mat4& t) override {
    ++objects;
    return w_.add_object(name, kind, t);
  }
  void mesh(uint32_t id, const Mesh& m) override { w_.add_mesh(id, m.positions, m.indices); }
  void mesh(uint32_t id, const vgr::ChunkMesh& m) override { w_.add_mesh(id, m.positions, m.indices); }
  void count(uint64_t) override { throw std::logic_error("factory: count() on a writing sink"); }
  void file(const std::string& rel, const std::string& text) override {
    w_.add_file(rel, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
  }
  void motion(uint32_t id, const std::string& rel) override { w_.set_motion(id, rel); }
  void deformable(uint32_t id, const std::string& rel) override { w_.set_deformable(id, rel); }
  uint64_t triangles() const override { return w_.manifest().triangles; }

 private:
  PackageWriter& w_;
};

// Tessellation knobs, one row per detail level (Planning picks the row).
struct Detail {
  int car_level;     // Catmark levels of a car body (~13 x 14 ring cage)
  int link_level;    // robot links (rounded-box cages)
  int hose_level;    // the deformable hose
  int elbow_level;   // pipe elbows
  int segments;      // around a cylinder
  float wire_pitch;  // fence mesh spacing (m)
};
constexpr Detail kDetail[] = {
    {2, 1, 2, 1, 8, 0.10f},
    {3, 2, 3, 2, 12, 0.05f},
    {3, 2, 3, 2, 16, 0.05f},
    {4, 2, 4, 3, 20, 0.04f},
    {5, 3, 4, 3, 28, 0.03f},
};

// Hall geometry constants (hall-local coordinates).
constexpr float kPitch = 6.5f;        // station pitch along the line
constexpr float kHallWidth = 30.0f;   // z in [-15, 15]
constexpr float kHallGap = 4.0f;      // between neighbouring halls (outside walls)
constexpr float kLineZ = -4.0f;
constexpr float kLineX0 = 3.0f;
constexpr float kRollerTop = 0.545f;  // top of the conveyor rollers
constexpr float kSkidHeight = 0.22f;  // skid runner + posts: car sill above the rollers
constexpr float kFenceOffset = 3.5f;  // fence lines at kLineZ +- this
constexpr float kStorageLength = 12.0f;
constexpr float kEaves = 8.35f, kRidge = 9.85f, kBottomChord = 8.0f;

// Bigger factories are more of the same (docs/architecture.md §6: scale by the triangle
// target): longer lines (up to kMaxStationsPerLine stations), more lines side
// by side in a wider hall (one kLineBay per line), then more halls — at the
// same per-object detail, as a real plant grows.
constexpr float kLineBay = 14.0f;          // z pitch of neighbouring lines in one hall
constexpr int kMaxStationsPerLine = 16;    // hall length <= hall_length(16) = 140.5 m
constexpr int kMaxLinesPerHall = 4;        // hall width <= hall_width(4) = 72 m

float hall_length(int stations) { return kLineX0 + float(stations + 3) * kPitch + kStorageLength + 2.0f; }
float line_z(int line) { return kLineZ + kLineBay * float(line); }
float hall_width(int lines) { return kHallWidth + kLineBay * float(lines - 1); }
float hall_z1(int lines) { return 0.5f * kHallWidth + kLineBay * float(lines - 1); }  // north wall (hall-local z)

struct Ctx {
  Ctx(Sink& s, const Detail& d, uint64_t sd) : sink(s), det(d), seed(sd) {}
  Sink& sink;
  Detail det;
  uint64_t seed;
  int hall = 0, halls = 1;
  int line = 0, lines = 1;  // production line within the hall, lines in this hall
  float line_z = kLineZ;    // hall-local z of the current line's conveyor axis
  glm::vec3 origin{0.0f};  // hall origin in the world
  // Global counters, so names stay unique across halls.
  int cars = 0, robots = 0, fences = 0, racks = 0, conveyors = 0, stations = 0, hood_racks = 0;
  std::function<void(const std::string&)> progress;
  // Camera anchors (hall 0).
  glm::vec3 focus_car{0.0f};
  bool have_focus = false;

  glm::mat4 at(const glm::vec3& local) const { return glm::translate(glm::mat4(1.0f), origin + local); }
  std::string hall_name() const { return "hall_" + std::to_string(hall + 1); }
};

std::string num(int n, int width = 2) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%0*d", width, n);
  return buf;
}

uint32_t emit(Ctx& c, const std::string& name, const Mesh& m, const glm::mat4& transform,
              ObjectKind kind = ObjectKind::Static) {
  uint32_t id = c.sink.object(name, kind, transform);
  c.sink.mesh(id, m);
  return id;
}

uint32_t emit_subdiv(Ctx& c, const std::string& name, const vgr::SubdivCage& cage, int level,
                     const glm::mat4& transform, ObjectKind kind = ObjectKind::Static) {
  uint32_t id = c.sink.object(name, kind, transform);
  if (c.sink.counting()) c.sink.count(vgr::refined_triangle_count(cage, level));
  else c.sink.mesh(id, vgr::refine_cage(cage, level));
  return id;
}

// ---------------------------------------------------------------------------
// [SECTION] Parts
// ---------------------------------------------------------------------------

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

// One pallet-rack row along x at hall-local z (depth along +z), bays of 2.7 m,
// three load levels; frame one object, every loaded pallet one object.
void rack_row(Ctx& c, float x0, float x1, float z) {
  Rng rng = Rng::derive(c.seed, 300, uint64_t(c.racks + 1));
  const std::string name = "rack_" + num(++c.racks);
  const glm::mat4 t = c.at({0, 0, z});
  const int bays = std::max(1, int((x1 - x0) / 2.7f));
  const float depth = 1.1f, levels[3] = {0.0f, 1.6f, 3.05f}, top = 4.4f;
  Mesh frame;
  for (int i = 0; i <= bays; ++i) {
    const float x = x0 + 2.7f * i;
    for (float zz : {0.0f, depth}) add_box(frame, {x - 0.05f, 0, zz - 0.04f}, {x + 0.05f, top, zz + 0.04f});
    for (int k = 0; k < 6; ++k)  // frame bracing (zig-zag)
      add_beam(frame, {x, 0.2f + 0.7f * k, 0.04f}, {x, 0.9f + 0.7f * k, depth - 0.04f}, 0.03f, 0.03f,
               glm::vec3(1, 0, 0));
  }
  // Beams under the upper load levels (the lowest pallets stand on the floor).
  for (int i = 0; i < bays; ++i)
    for (int l = 1; l < 3; ++l)
      for (float zz : {0.0f, depth})
        add_box(frame, {x0 + 2.7f * i + 0.05f, levels[l] - 0.12f, zz - 0.05f},
                {x0 + 2.7f * (i + 1) - 0.05f, levels[l], zz + 0.05f});
  emit(c, name + "/frame", frame, t);
  frame = Mesh{};
  int n = 0;
  for (int i = 0; i < bays; ++i)
    for (int l = 0; l < 3; ++l)
      for (int p = 0; p < 2; ++p) {
        if (rng.chance(0.2)) continue;  // empty slot
        Mesh m;
        const float cx = x0 + 2.7f * i + 0.7f + 1.3f * p, y = l == 0 ? 0.0f : levels[l];
        // Euro pallet 1.2 x 0.8: deck boards + blocks.
        for (int b = 0; b < 5; ++b) {
          const float bz = 0.15f + 0.8f * b / 4.0f;
          add_box(m, {cx - 0.4f, y + 0.122f, bz - 0.05f}, {cx + 0.4f, y + 0.144f, bz + 0.05f});
        }
        for (float bx : {-0.35f, 0.0f, 0.35f})
          for (float bz : {0.15f, 0.55f, 0.95f}) add_box(m, {cx + bx - 0.05f, y, bz - 0.05f}, {cx + bx + 0.05f, y + 0.122f, bz + 0.05f});
        // Load: a stack of cartons.
        const int cartons = 1 + int(rng.below(4));
        float cy = y + 0.144f;
        for (int k = 0; k < cartons; ++k) {
          const float h = rng.rangef(0.2f, 0.35f), sx = rng.rangef(0.3f, 0.4f), sz = rng.rangef(0.35f, 0.5f);
          add_box(m, {cx - sx, cy, 0.55f - sz}, {cx + sx, cy + h, 0.55f + sz});
          cy += h;
        }
        emit(c, name + "/pallet_" + num(++n, 3), m, t);
      }
}

// Hall shell: floor, walls, columns, roof trusses + purlins, roof sheets.
// The hall spans hall-local z in [-15, hall_z1(lines)]: one 14 m bay per
// production line plus the storage bay on the +z side (one line: 30 m).
void hall_shell(Ctx& c, float length) {
  const std::string hn = c.hall_name();
  const glm::mat4 t = c.at({0, 0, 0});
  const float width = hall_width(c.lines);
  const float z0 = -0.5f * kHallWidth, z1 = hall_z1(c.lines);
  const float hw = 0.5f * width, zc = z0 + hw;  // half width, ridge line
  Mesh m;
  add_grid(m, {0, 0, z0}, {length, 0, 0}, {0, 0, width}, std::max(1, int(length / 2.0f)), int(width / 2.0f));
  emit(c, hn + "/floor", m, t);
  m = Mesh{};
  // Walkway markings: 10 cm painted strips, 3 mm proud of the floor, on both
  // sides of every line and along the storage bay.
  std::vector<float> strips;
  for (int l = 0; l < c.lines; ++l)
    for (float z : {line_z(l) - kFenceOffset - 1.3f, line_z(l) + kFenceOffset + 1.6f}) strips.push_back(z);
  strips.push_back(6.3f + kLineBay * float(c.lines - 1));
  for (float z : strips) add_box(m, {1.0f, 0.0f, z - 0.05f}, {length - 1.0f, 0.003f, z + 0.05f});
  emit(c, hn + "/floor_markings", m, t);
  m = Mesh{};

  // Walls in 5 m panels (with a plinth), long walls to the eaves, gables to the ridge.
  auto wall = [&](const std::string& part, glm::vec3 a, glm::vec3 b, float height) {
    Mesh w;
    const glm::vec3 d = b - a;
    const int n = std::max(1, int(std::round(glm::length(d) / 5.0f)));
    for (int i = 0; i < n; ++i) {
      glm::vec3 p = a + d * (float(i) / n), q = a + d * (float(i + 1) / n);
      glm::vec3 lo = glm::min(p, q) - glm::vec3(0.12f, 0, 0.12f), hi = glm::max(p, q) + glm::vec3(0.12f, height, 0.12f);
      add_box(w, lo, hi);
      // Concrete plinth, 5 cm proud on both faces.
      const glm::vec3 across = d.x == 0.0f ? glm::vec3(0.05f, 0, 0) : glm::vec3(0, 0, 0.05f);
      add_box(w, lo - across, glm::vec3(hi.x, 1.0f, hi.z) + across);
    }
    emit(c, hn + "/" + part, w, t);
  };
  wall("wall_south", {0, 0, z0}, {length, 0, z0}, kEaves);
  wall("wall_north", {0, 0, z1}, {length, 0, z1}, kEaves);
  wall("wall_west", {0, 0, z0}, {0, 0, z1}, kRidge);
  wall("wall_east", {length, 0, z0}, {length, 0, z1}, kRidge);

  // Column grid: spans of <= 10 m along x; rows at both walls and one
  // between every line bay and the next (or the storage bay).
  std::vector<float> rows{z0 + 0.4f};
  for (int l = 0; l < c.lines; ++l) rows.push_back(5.5f + kLineBay * float(l));
  rows.push_back(z1 - 0.4f);
  const int spans = std::max(1, int(std::ceil(length / 10.0f)));
  const float span = length / spans;
  for (int i = 0; i <= spans; ++i)
    for (size_t r = 0; r < rows.size(); ++r) {
      Mesh cm;
      add_i_profile(cm, {std::clamp(span * i, 0.4f, length - 0.4f), 0, rows[r]}, kBottomChord, 0.3f);
      emit(c, hn + "/column_" + std::string(1, char('A' + r)) + num(i + 1), cm, t);
    }

  // Trusses over every column line: chords, verticals, diagonals (one truss
  // spans the whole width: 12 panels per 30 m).
  auto roof_y = [&](float z) { return kRidge - (kRidge - kEaves - 0.15f) * std::abs(z - zc) / hw - 0.15f; };
  const int panels = std::max(12, int(std::round(12.0f * width / kHallWidth)));
  for (int i = 0; i <= spans; ++i) {
    Mesh tm;
    const float x = std::clamp(span * i, 0.4f, length - 0.4f);
    add_beam(tm, {x, kBottomChord, z0 + 0.4f}, {x, kBottomChord, z1 - 0.4f}, 0.16f, 0.12f);
    for (int k = 0; k < panels; ++k) {
      const float za = z0 + 0.4f + (width - 0.8f) * k / panels, zb = z0 + 0.4f + (width - 0.8f) * (k + 1) / panels;
      add_beam(tm, {x, roof_y(za), za}, {x, roof_y(zb), zb}, 0.16f, 0.14f);
      add_beam(tm, {x, kBottomChord, za}, {x, roof_y(za), za}, 0.08f, 0.08f, glm::vec3(1, 0, 0));
      if (k % 2 == 0) add_beam(tm, {x, kBottomChord, za}, {x, roof_y(zb), zb}, 0.08f, 0.08f, glm::vec3(1, 0, 0));
      else add_beam(tm, {x, roof_y(za), za}, {x, kBottomChord, zb}, 0.08f, 0.08f, glm::vec3(1, 0, 0));
    }
    emit(c, hn + "/truss_" + num(i + 1), tm, t);
  }
  // Purlins (~2.4 m apart) + roof sheets (two slopes in 5 m tiles).
  Mesh pm;
  const int half = std::max(6, int(std::round(6.0f * width / kHallWidth)));
  for (int k = -half; k <= half; ++k) {
    const float z = zc + (hw - 0.6f) * k / float(half);
    add_beam(pm, {0.2f, roof_y(z) + 0.15f, z}, {length - 0.2f, roof_y(z) + 0.15f, z}, 0.1f, 0.16f);
  }
  emit(c, hn + "/purlins", pm, t);
  pm = Mesh{};
  const int nx = std::max(1, int(length / 5.0f)), nz = std::max(3, int(std::round(3.0f * width / kHallWidth)));
  add_grid(pm, {0, kEaves + 0.1f, z0 - 0.3f}, {length, 0, 0}, {0, kRidge - kEaves, hw + 0.3f}, nx, nz);
  add_grid(pm, {0, kRidge + 0.1f, zc}, {length, 0, 0}, {0, kEaves - kRidge, hw + 0.3f}, nx, nz);
  emit(c, hn + "/roof", pm, t);
}

// Pipes under the roof along x above the current line: straight runs with
// flanges, an OpenSubdiv elbow turning down at the east end, a drop to a
// pump skid; hangers.
void pipes(Ctx& c, float length, const std::vector<float>& truss_x) {
  const std::string hn = c.hall_name();
  const glm::mat4 t = c.at({0, 0, 0});
  struct Run { float z, y, r; };
  const float lz = c.line_z;
  const Run runs[] = {{lz - 0.5f, 7.1f, 0.15f}, {lz + 0.1f, 7.25f, 0.1f}, {lz + 0.6f, 7.1f, 0.08f}};
  const int seg = c.det.segments;
  Mesh hangers;
  for (int p = 0; p < 3; ++p) {
    const Run& r = runs[p];
    const std::string name = hn + "/pipe_" + num(3 * c.line + p + 1);
    const float bend = 3.0f * r.r;            // elbow centreline radius
    const float x_end = length - 3.0f - p * 0.8f;
    Mesh m;
    add_cylinder(m, {0.13f, r.y, r.z}, {x_end, r.y, r.z}, r.r, seg, false);
    for (float x = 3.0f; x < x_end - 0.5f; x += 6.0f)
      add_cylinder(m, {x - 0.03f, r.y, r.z}, {x + 0.03f, r.y, r.z}, r.r * 1.45f, seg);
    emit(c, name + "/straight", m, t);
    m = Mesh{};
    // Elbow: a quarter circle from +x to -y, centre (x_end, y - bend).
    std::vector<glm::vec3> arc;
    constexpr int kArc = 7;
    for (int k = 0; k < kArc; ++k) {
      const float a = 0.5f * kPi * float(k) / (kArc - 1);
      arc.push_back({x_end + bend * std::sin(a), r.y - bend + bend * std::cos(a), r.z});
    }
    emit_subdiv(c, name + "/elbow", tube_cage(arc, r.r, 8), c.det.elbow_level, t);
    const float xd = x_end + bend;
    add_cylinder(m, {xd, r.y - bend, r.z}, {xd, 1.2f, r.z}, r.r, seg, false);
    add_cylinder(m, {xd, 1.2f, r.z}, {xd, 1.1f, r.z}, r.r * 1.45f, seg);
    add_box(m, {xd - 0.35f, 0.0f, r.z - 0.3f}, {xd + 0.35f, 1.1f, r.z + 0.3f});  // pump / consumer
    emit(c, name + "/drop", m, t);
    for (float x : truss_x)
      if (x > 0.5f && x < x_end - 0.3f) {
        add_beam(hangers, {x, kBottomChord, r.z}, {x, r.y + r.r, r.z}, 0.02f, 0.02f, glm::vec3(1, 0, 0));
        add_beam(hangers, {x - 0.1f, r.y - r.r - 0.02f, r.z}, {x + 0.1f, r.y - r.r - 0.02f, r.z}, 0.04f, 0.02f);
      }
  }
  emit(c, hn + "/pipe_hangers" + (c.line ? "_" + num(c.line + 1) : std::string()), hangers, t);
}

// Cable trays (ladder type) above the current line's fences.
void cable_trays(Ctx& c, float length) {
  const glm::mat4 t = c.at({0, 0, 0});
  int n = 2 * c.line;
  for (float z : {c.line_z - kFenceOffset, c.line_z + kFenceOffset}) {
    Mesh m;
    const float y = 5.6f, w = 0.2f;
    for (float s : {-w, w}) add_box(m, {1.0f, y, z + s - 0.01f}, {length - 1.0f, y + 0.1f, z + s + 0.01f});
    for (float x = 1.15f; x < length - 1.0f; x += 0.3f) add_box(m, {x - 0.015f, y, z - w}, {x + 0.015f, y + 0.02f, z + w});
    for (float x = 2.0f; x < length - 1.0f; x += 3.0f)
      for (float s : {-w - 0.02f, w + 0.02f}) add_beam(m, {x, y, z + s}, {x, kBottomChord, z + s}, 0.012f, 0.012f, glm::vec3(1, 0, 0));
    emit(c, c.hall_name() + "/cable_tray_" + num(++n), m, t);
  }
}

// ---------------------------------------------------------------------------
// [SECTION] Layout
// ---------------------------------------------------------------------------

// One production line along +x at c.line_z: 2 infeed segments (the dynamic
// car rides them), the stations, 1 outfeed; fences on both sides.
void build_line(Ctx& c, int stations) {
  for (int s = 0; s < stations + 3; ++s) conveyor_segment(c, kLineX0 + kPitch * s);
  dynamic_car(c);
  const float fx0 = kLineX0 + 2.0f * kPitch, fx1 = kLineX0 + float(stations + 2) * kPitch;
  fence(c, fx0, fx1, c.line_z - kFenceOffset);
  fence(c, fx0, fx1, c.line_z + kFenceOffset);
  for (int s = 0; s < stations; ++s) {
    Rng rng = Rng::derive(c.seed, 400, uint64_t(c.stations + 1));
    const float x = kLineX0 + (float(s) + 2.5f) * kPitch;
    const glm::vec3 car_world = c.origin + glm::vec3(x, 0.0f, c.line_z);
    car_on_skid(c, x, ObjectKind::Static);
    if (c.hall == 0 && c.line == 0 && s == 0) c.focus_car = car_world, c.have_focus = true;
    // Robots face the line from both sides; they reach for points beside the
    // body at 0.05-0.5 m clearance (a safeguarding check's subject).
    const float side = 2.4f, car_w = 0.92f;
    robot(c, {x - 0.9f, 0.0f, c.line_z - side}, -0.5f * kPi, side - car_w - rng.rangef(0.05f, 0.5f),
          rng.rangef(1.1f, 1.8f), s == 0);
    robot(c, {x + 0.9f, 0.0f, c.line_z + side}, 0.5f * kPi, side - car_w - rng.rangef(0.05f, 0.5f),
          rng.rangef(1.1f, 1.8f), false);
    cabinet(c, {x + 2.0f, 0.0f, c.line_z + kFenceOffset + 0.8f}, "station_" + num(++c.stations) + "/cabinet");
    if (c.progress && !c.sink.counting()) {
      char text[160];
      std::snprintf(text, sizeof text, "hall %d/%d, line %d/%d, station %d/%d, %.2f M triangles", c.hall + 1, c.halls,
                    c.line + 1, c.lines, s + 1, stations, double(c.sink.triangles()) / 1e6);
      c.progress(text);
    }
  }
}

// One hall: shell, per line its pipes and cable trays, the storage racks,
// then the lines. `line_stations` holds the station count of every line.
void build_hall(Ctx& c, const std::vector<int>& line_stations, float z_origin) {
  c.origin = {0.0f, 0.0f, z_origin};
  c.lines = int(line_stations.size());
  const float length = hall_length(*std::max_element(line_stations.begin(), line_stations.end()));
  hall_shell(c, length);
  const int spans = std::max(1, int(std::ceil(length / 10.0f)));
  std::vector<float> truss_x;
  for (int i = 0; i <= spans; ++i) truss_x.push_back(std::clamp(length / spans * i, 0.4f, length - 0.4f));
  for (int l = 0; l < c.lines; ++l) {
    c.line = l;
    c.line_z = line_z(l);
    pipes(c, length, truss_x);
    cable_trays(c, length);
  }
  const float storage = kLineBay * float(c.lines - 1);  // the storage bay moves north with the lines
  rack_row(c, 3.0f, length - kStorageLength - 2.0f, 11.8f + storage);
  rack_row(c, 3.0f, length - kStorageLength - 2.0f, 7.6f + storage);
  for (int l = 0; l < c.lines; ++l) {
    c.line = l;
    c.line_z = line_z(l);
    build_line(c, line_stations[l]);
  }
}

// The layout for `total` stations: lines fill up to kMaxStationsPerLine
// stations one after the other, halls up to kMaxLinesPerHall lines. Filling
// in order (instead of spreading evenly) keeps the triangle count monotonic
// in the station count (the planner below relies on it): one more station
// adds a station, or a line, or a hall — never shortens a hall.
// halls[h][l] = stations of line l in hall h.
std::vector<std::vector<int>> plan_layout(int total) {
  std::vector<std::vector<int>> halls;
  for (int left = std::max(1, total); left > 0;) {
    if (halls.empty() || int(halls.back().size()) == kMaxLinesPerHall) halls.emplace_back();
    const int n = std::min(left, kMaxStationsPerLine);
    halls.back().push_back(n);
    left -= n;
  }
  return halls;
}

void build_scene(Ctx& c, int total_stations) {
  const std::vector<std::vector<int>> layout = plan_layout(total_stations);
  c.halls = int(layout.size());
  float z = 0.0f;  // halls side by side along +z, kHallGap apart
  for (int h = 0; h < c.halls; ++h) {
    c.hall = h;
    build_hall(c, layout[h], z);
    z += hall_width(int(layout[h].size())) + kHallGap;
  }
}

// Spare hoods in racks in the last hall's storage zone until the sink holds
// `target` triangles (the planner leaves less than one station to fill).
void top_up(Ctx& c, uint64_t target, float hall_len) {
  int in_rack = 0;
  std::string rack;
  glm::vec3 rack_pos{0.0f};
  int hood = 0;
  while (c.sink.triangles() < target) {
    if (in_rack == 0) {
      const int r = c.hood_racks++;
      rack = "hood_rack_" + num(r + 1);
      rack_pos = {hall_len - kStorageLength + 1.5f + 2.2f * float(r % 4), 0.0f, 1.0f + 3.0f * float(r / 4)};
      Mesh m;
      for (float x : {-0.8f, 0.8f})
        for (float z : {-0.9f, 0.9f}) add_box(m, {x - 0.04f, 0, z - 0.04f}, {x + 0.04f, 2.0f, z + 0.04f});
      for (int k = 0; k < 5; ++k)
        for (float z : {-0.9f, 0.9f}) add_box(m, {-0.84f, 0.2f + 0.4f * k, z - 0.03f}, {0.84f, 0.24f + 0.4f * k, z + 0.03f});
      emit(c, rack, m, c.at(rack_pos));
      if (c.sink.triangles() >= target) break;  // the rack itself was enough
    }
    const vgr::SubdivCage cage = panel_cage(1.5f, 1.6f, 0.08f);
    const uint64_t missing = target - c.sink.triangles();
    // The finest level that does not overshoot (the coarsest at least): the
    // package ends within one level-2 hood (384 triangles) of the target.
    int level = 2;
    while (level < 6 && vgr::refined_triangle_count(cage, level + 1) <= missing) ++level;
    const glm::mat4 t = c.at(rack_pos + glm::vec3(0, 0.26f + 0.4f * float(in_rack), 0));
    emit_subdiv(c, rack + "/hood_" + num(++hood), cage, level, t);
    in_rack = (in_rack + 1) % 5;
  }
}

// ---------------------------------------------------------------------------
// [SECTION] Planning
// ---------------------------------------------------------------------------

// Detail is held at the default scene's level (200 k triangles: car bodies at
// Catmark level 3, 12-segment cylinders) for every target from 60 k up: a
// bigger target means a bigger plant, not finer tessellation of the same one
// (what the renderer has to draw per view stays that of a real factory).
// Below, a coarser row keeps tiny test scenes tiny.
int detail_for(uint64_t n) { return n < 60000 ? 0 : 1; }

uint64_t dry_run(const Detail& det, uint64_t seed, int stations) {
  CountingSink counter;
  Ctx c(counter, det, seed);
  build_scene(c, stations);
  return counter.triangles();
}

std::string camera_json(const glm::vec3& pos, const glm::vec3& target, float fov, float near, float far) {
  nlohmann::json j = {{"position", {pos.x, pos.y, pos.z}},
                      {"target", {target.x, target.y, target.z}},
                      {"up", {0.0, 1.0, 0.0}},
                      {"fov_y_deg", fov},
                      {"near", near},
                      {"far", far},
                      {"width", 400},
                      {"height", 400}};
  return j.dump(1) + "\n";
}

}  // namespace

// ---------------------------------------------------------------------------
// [SECTION] Entry
// ---------------------------------------------------------------------------

FactoryReport generate_factory(const std::filesystem::path& out, const FactoryOptions& options,
                               const std::function<void(const std::string&)>& progress) {
  const uint64_t target = std::max<uint64_t>(options.target_triangles, 1);
  const Detail det = kDetail[detail_for(target)];

  // Largest station count whose scene stays within the target (T(K) grows
  // monotonically with K); the rest is topped up with spare parts below.
  // Start from a linear estimate, then walk with exact dry runs.
  const uint64_t t1 = dry_run(det, options.seed, 1), t2 = dry_run(det, options.seed, 2);
  const uint64_t per_station = std::max<uint64_t>(1, t2 > t1 ? t2 - t1 : 1);
  int stations = 1;
  if (target > t1) stations = int(std::min<uint64_t>(2000, 1 + (target - t1) / per_station));
  while (stations > 1 && dry_run(det, options.seed, stations) > target) --stations;
  while (stations < 2000 && dry_run(det, options.seed, stations + 1) <= target) ++stations;
  const std::vector<std::vector<int>> layout = plan_layout(stations);
  if (progress) {
    size_t lines = 0;
    for (const auto& h : layout) lines += h.size();
    progress("plan: " + std::to_string(stations) + " stations on " + std::to_string(lines) + " line(s) in " +
             std::to_string(layout.size()) + " hall(s), car bodies at OpenSubdiv level " + std::to_string(det.car_level));
  }

  PackageWriter writer(out, options.writer);
  WriterSink sink(writer);
  Ctx c(sink, det, options.seed);
  c.progress = progress;
  build_scene(c, stations);
  // c.origin is the last hall's: spare parts go to its storage zone (the
  // east end, clear of the lines' outfeed).
  top_up(c, target, hall_length(layout.back().front()));

  // Cameras (docs/architecture.md §2 JSON, 400 x 400). default: inside the first station's
  // cell on the +z side, looking at the car body with the +z robot in the
  // foreground and the far fence behind; overview: a high corner of hall 1.
  const glm::vec3 car = c.focus_car;
  sink.file("cameras/default.json",
            camera_json(car + glm::vec3(3.1f, 2.1f, 2.9f), car + glm::vec3(0.2f, 1.1f, -0.3f), 55.0f, 0.05f, 200.0f));
  const float len0 = hall_length(layout.front().front());
  const float mid0 = 0.5f * kLineBay * float(layout.front().size() - 1);  // hall 1's ridge line (z)
  sink.file("cameras/overview.json",
            camera_json({1.5f, 7.2f, -0.5f * kHallWidth + 1.5f}, {0.55f * len0, 0.5f, mid0}, 65.0f, 0.1f, 500.0f));

  const vgr::Manifest& m = writer.commit();
  if (progress) progress("done: " + std::to_string(m.objects.size()) + " objects, " + std::to_string(m.triangles) + " triangles");
  FactoryReport r;
  r.objects = uint32_t(m.objects.size());
  r.triangles = m.triangles;
  r.chunks = uint32_t(m.chunks.size());
  return r;
}

}  // namespace data_tools
