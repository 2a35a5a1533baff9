// Factory layout: halls of production lines of stations, plus storage, and
// the spare-part top-up to the triangle target (docs/architecture.md §6).
#include "factory_scene.hpp"

#include <algorithm>
#include <cmath>

namespace data_tools::factory {

// One production line along +x at c.line_z: 2 infeed segments (the dynamic
// car rides them), the stations, 1 outfeed; fences on both sides.
namespace {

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

}  // namespace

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

}  // namespace data_tools::factory
