// Factory parts of the building: pallet-rack rows, the hall shell (floor,
// walls, columns, trusses, roof), pipes and cable trays under the roof
// (docs/architecture.md §6).
#include "factory_scene.hpp"

#include <algorithm>
#include <cmath>

namespace data_tools::factory {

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

}  // namespace data_tools::factory
