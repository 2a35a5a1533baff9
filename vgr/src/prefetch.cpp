// Prefetch along the camera motion; see prefetch.hpp.
#include "prefetch.hpp"

#include "render_units.hpp"

#include <vgr/culling.hpp>

#include <algorithm>
#include <cmath>

namespace vgr {

void CameraMotion::observe(const ssdf::Camera& c) {
  if (!history_.empty()) {
    const ssdf::Camera& last = history_.back();
    if (last.width != c.width || last.height != c.height || last.fov_y_deg != c.fov_y_deg) history_.clear();
  }
  history_.push_back(c);
  if (history_.size() > kHistory) history_.erase(history_.begin());
}

glm::vec3 CameraMotion::eye_step() const {
  const size_t n = history_.size();
  return n >= 2 ? (history_.back().position - history_.front().position) / float(n - 1) : glm::vec3(0.0f);
}

glm::vec3 CameraMotion::target_step() const {
  const size_t n = history_.size();
  return n >= 2 ? (history_.back().target - history_.front().target) / float(n - 1) : glm::vec3(0.0f);
}

bool CameraMotion::moving() const { return glm::length(eye_step()) > 1e-6f || glm::length(target_step()) > 1e-6f; }

std::optional<ssdf::Camera> CameraMotion::predict(int ahead) const {
  if (history_.empty()) return std::nullopt;
  ssdf::Camera next = history_.back();
  next.position += float(ahead) * eye_step();
  next.target += float(ahead) * target_step();
  if (glm::length(next.target - next.position) < 1e-6f) return std::nullopt;
  return next;
}

std::vector<PrefetchChoice> plan_prefetch(const Manifest& m, const SceneState& state,
                                          const std::vector<ssdf::Camera>& predicted, int guard_px, float radius_m,
                                          const std::function<bool(uint32_t)>& resident, uint64_t room,
                                          uint32_t max_chunks) {
  std::vector<std::pair<float, uint32_t>> keyed;
  std::vector<uint8_t> taken(m.chunks.size(), 0);
  for (const ssdf::Camera& next : predicted) {
    const ssdf::ViewParams nv = ssdf::make_view(next, guard_px);
    for (uint32_t ch :
         cull_chunks(m, state.chunk_bounds(), Frustum(nv.projection * nv.view), next.position, radius_m)) {
      if (taken[ch] || resident(ch) || state.chunk_is_deformable(ch)) continue;
      taken[ch] = 1;
      keyed.push_back({std::sqrt(distance_squared(state.chunk_bounds().world[ch], next.position)), ch});
    }
  }
  std::stable_sort(keyed.begin(), keyed.end());
  std::vector<PrefetchChoice> wanted;
  for (const auto& [dist, ch] : keyed) {
    if (wanted.size() >= max_chunks) break;
    const uint64_t b = chunk_bytes(m.chunks[ch]);
    if (b > room) break;
    room -= b;
    wanted.push_back({ch, dist});
  }
  return wanted;
}

}  // namespace vgr
