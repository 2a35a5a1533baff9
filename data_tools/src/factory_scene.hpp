// Private to the factory generator (docs/architecture.md §6, §9): the scene
// under construction (Ctx), where its objects go (Sink), the hall's
// dimensions, and the part builders (factory_conveyor.cpp, factory_robot.cpp,
// factory_hall.cpp) the layout (factory_layout.cpp) places.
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
#pragma once

#include "factory_mesh.hpp"

#include <vgr/format/package.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <cstdint>
#include <cstdio>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

namespace data_tools::factory {

using vgr::ObjectKind;
inline constexpr float kPi = std::numbers::pi_v<float>;

// Where generated objects go: the package writer, or a counter for the
// planning dry runs (both in factory.cpp).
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

// Tessellation knobs, one row per detail level (Planning picks the row).
struct Detail {
  int car_level;     // Catmark levels of a car body (~13 x 14 ring cage)
  int link_level;    // robot links (rounded-box cages)
  int hose_level;    // the deformable hose
  int elbow_level;   // pipe elbows
  int segments;      // around a cylinder
  float wire_pitch;  // fence mesh spacing (m)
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

inline float hall_length(int stations) { return kLineX0 + float(stations + 3) * kPitch + kStorageLength + 2.0f; }
inline float line_z(int line) { return kLineZ + kLineBay * float(line); }
inline float hall_width(int lines) { return kHallWidth + kLineBay * float(lines - 1); }
// North wall (hall-local z).
inline float hall_z1(int lines) { return 0.5f * kHallWidth + kLineBay * float(lines - 1); }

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

inline std::string num(int n, int width = 2) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%0*d", width, n);
  return buf;
}

inline uint32_t emit(Ctx& c, const std::string& name, const Mesh& m, const glm::mat4& transform,
                     ObjectKind kind = ObjectKind::Static) {
  uint32_t id = c.sink.object(name, kind, transform);
  c.sink.mesh(id, m);
  return id;
}

inline uint32_t emit_subdiv(Ctx& c, const std::string& name, const vgr::SubdivCage& cage, int level,
                            const glm::mat4& transform, ObjectKind kind = ObjectKind::Static) {
  uint32_t id = c.sink.object(name, kind, transform);
  if (c.sink.counting()) c.sink.count(vgr::refined_triangle_count(cage, level));
  else c.sink.mesh(id, vgr::refine_cage(cage, level));
  return id;
}

// --- parts (object names and counters in Ctx) ------------------------------

// factory_conveyor.cpp: the line's conveyor, car bodies on skids (the dynamic
// one with its motion files), safety fences, control cabinets.
void conveyor_segment(Ctx& c, float x);
std::pair<uint32_t, uint32_t> car_on_skid(Ctx& c, float x, ObjectKind kind);
void dynamic_car(Ctx& c);
void fence(Ctx& c, float x0, float x1, float z);
void cabinet(Ctx& c, const glm::vec3& pos, const std::string& name);

// factory_robot.cpp: a six-axis robot at hall-local `pos` whose x axis points
// along `facing` (radians about +Y from +X), reaching for a point `reach`
// metres away at height `height`; with `hose`, its deformable dress-pack hose.
void robot(Ctx& c, const glm::vec3& pos, float facing, float reach, float height, bool hose);

// factory_hall.cpp: pallet racks, the hall shell, pipes and cable trays
// above the current line.
void rack_row(Ctx& c, float x0, float x1, float z);
void hall_shell(Ctx& c, float length);
void pipes(Ctx& c, float length, const std::vector<float>& truss_x);
void cable_trays(Ctx& c, float length);

// --- layout (factory_layout.cpp) -------------------------------------------

// halls[h][l] = stations of line l in hall h, for `total` stations.
std::vector<std::vector<int>> plan_layout(int total);
// Every hall of plan_layout(total_stations), side by side along +z.
void build_scene(Ctx& c, int total_stations);
// Spare hoods in racks in the last hall's storage zone until the sink holds
// `target` triangles.
void top_up(Ctx& c, uint64_t target, float hall_len);

}  // namespace data_tools::factory
