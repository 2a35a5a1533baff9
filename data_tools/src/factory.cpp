// `ssdf-data generate-factory` (docs/architecture.md §6, §9): a deterministic factory plant.
//
// [SECTION] Sinks     — where generated objects go: the package writer, or a
//                        counter for the planning dry runs
// [SECTION] Planning  — detail level (fixed) and station count from --triangles
// [SECTION] Entry     — generate_factory()
//
// The scene itself: factory_scene.hpp (layout, dimensions, Ctx), the parts in
// factory_conveyor.cpp, factory_robot.cpp, factory_hall.cpp, their placement
// in factory_layout.cpp, the geometry primitives in factory_mesh.cpp.
#include <data_tools/factory.hpp>

#include "factory_scene.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <stdexcept>

namespace data_tools {

namespace {

using namespace factory;

// ---------------------------------------------------------------------------
// [SECTION] Sinks
// ---------------------------------------------------------------------------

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

// One row per detail level (detail_for picks the row).
constexpr Detail kDetail[] = {
    {2, 1, 2, 1, 8, 0.10f},
    {3, 2, 3, 2, 12, 0.05f},
    {3, 2, 3, 2, 16, 0.05f},
    {4, 2, 4, 3, 20, 0.04f},
    {5, 3, 4, 3, 28, 0.03f},
};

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
