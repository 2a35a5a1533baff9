// Scene state at a time: rigid transforms and deformable evaluation (see
// vgr/scene_state.hpp).
#include <vgr/scene_state.hpp>
#include "stopwatch.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace vgr {

namespace {

std::string read_text(const Package& package, const std::string& rel) {
  std::vector<uint8_t> bytes = read_file_bytes(package.dir() / rel);
  return std::string(bytes.begin(), bytes.end());
}

bool finite(const glm::mat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

}  // namespace

SceneState::SceneState(const Package& package) : package_(package) {
  const Manifest& m = package.manifest();
  transforms_.reserve(m.objects.size());
  for (const ObjectInfo& o : m.objects) transforms_.push_back(o.transform);
  moved_.assign(m.objects.size(), 0);
  chunk_deformable_.assign(m.chunks.size(), 0);
  bounds_ = rest_chunk_bounds(m);
  for (const ObjectInfo& o : m.objects) {
    if (!o.motion.empty()) motions_.emplace(o.id, parse_motion(read_text(package, o.motion), o.motion));
    if (!o.deformable.empty()) {
      DeformableSpec spec = parse_deformable(read_text(package, o.deformable), o.deformable);
      Deformable d;
      d.object_id = o.id;
      try {
        d.model = std::make_unique<DeformableModel>(std::move(spec));
      } catch (const std::invalid_argument& e) {
        throw PackageError(o.deformable + ": " + e.what());
      }
      d.order_key = o.chunks.empty() ? uint32_t(m.chunks.size()) + o.id : o.chunks.front();
      d.evaluated_time = std::numeric_limits<double>::quiet_NaN();  // evaluated on the first update()
      for (uint32_t c : o.chunks) {
        chunk_deformable_[c] = 1;
        bounds_.world[c] = Aabb{};  // never a culling candidate: the evaluated mesh replaces it
        bounds_.moved[c] = 1;
      }
      deformables_.push_back(std::move(d));
    }
  }
}

bool SceneState::update(double time, const std::map<uint32_t, glm::mat4>& overrides) {
  auto t0 = Clock::now();
  const Manifest& m = package_.manifest();
  for (const auto& [id, x] : overrides) {
    if (id == 0 || id > m.objects.size())
      throw std::invalid_argument("object transform override: no object with id " + std::to_string(id));
    if (!finite(x))
      throw std::invalid_argument("object transform override for object " + std::to_string(id) +
                                  ": non-finite matrix");
  }
  bool changed = first_;
  first_ = false;
  for (const ObjectInfo& o : m.objects) {
    glm::mat4 x = o.transform;
    if (auto it = overrides.find(o.id); it != overrides.end()) {
      x = it->second;
    } else if (auto mo = motions_.find(o.id); mo != motions_.end()) {
      x = motion_transform(mo->second, time);
    }
    const bool is_moved = x != o.transform;
    if (x != transforms_[o.id - 1] || uint8_t(is_moved) != moved_[o.id - 1]) {
      changed = true;
      transforms_[o.id - 1] = x;
      moved_[o.id - 1] = is_moved;
      if (o.deformable.empty())
        for (uint32_t c : o.chunks) {
          bounds_.world[c] = m.chunks[c].bounds.transformed(x);
          bounds_.moved[c] = is_moved;
        }
    }
  }
  for (Deformable& d : deformables_) {
    const bool new_time = !(d.evaluated_time == time);
    if (new_time) {
      d.model->evaluate(time, d.positions);
      d.evaluated_time = time;
      changed = true;
    }
    Aabb object_box;
    for (size_t i = 0; i + 2 < d.positions.size(); i += 3)
      object_box.add(glm::vec3(d.positions[i], d.positions[i + 1], d.positions[i + 2]));
    d.world_bounds = object_box.transformed(transforms_[d.object_id - 1]);
  }
  // Pose key: every transform that differs from the rest pose, and the
  // deformables' times.
  key_.clear();
  for (const ObjectInfo& o : m.objects)
    if (moved_[o.id - 1]) {
      key_.push_back(double(o.id));
      const float* p = &transforms_[o.id - 1][0][0];
      key_.insert(key_.end(), p, p + 16);
    }
  for (const Deformable& d : deformables_) {
    key_.push_back(-double(d.object_id));
    key_.push_back(d.evaluated_time);
  }
  update_ms_ = ms_since(t0);
  return changed;
}

uint32_t SceneState::objects_moved() const {
  uint32_t n = 0;
  for (uint8_t v : moved_) n += v;
  return n;
}

uint64_t SceneState::deformable_triangles() const {
  uint64_t n = 0;
  for (const Deformable& d : deformables_) n += d.model->indices().size() / 3;
  return n;
}

}  // namespace vgr
