// vgr/src/prefetch.hpp — prefetch along the camera motion (internal;
// docs/architecture.md §5, lowest priority). After a frame the camera is
// extrapolated from the last frames (constant velocity of the eye and of the
// target, averaged over up to CameraMotion::kHistory - 1 steps, so one
// jittery frame does not swing the prediction), one and two frames ahead;
// the chunks the predicted frusta need (boxes dilated by D, as the cull)
// that are neither on the GPU nor in the CPU cache are requested nearest
// first at ChunkPriority::Prefetch, as far as the CPU cache has room that no
// chunk used in this or the last frame holds. Queued prefetches the new
// prediction no longer needs are cancelled (stale). Arrivals go to the CPU
// cache only (GpuResidency::absorb): a prefetch never evicts a visible or
// relevant chunk and never occupies the GPU budget.
//
// CameraMotion and plan_prefetch are pure CPU (no GL), testable without a
// context.
#pragma once

#include <vgr/format/package.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/camera.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <utility>
#include <vector>

namespace vgr {

class CameraMotion {
 public:
  static constexpr size_t kHistory = 3;  // cameras kept, newest last

  // Appends the camera of a frame; a change of image size or field of view
  // starts a new history.
  void observe(const ssdf::Camera& camera);
  void clear() { history_.clear(); }
  size_t size() const { return history_.size(); }
  // Mean step of the eye and of the target over the history (0 with fewer
  // than two cameras).
  glm::vec3 eye_step() const;
  glm::vec3 target_step() const;
  bool moving() const;
  // The newest camera moved `ahead` mean steps on; none where the predicted
  // eye meets the predicted target (no view direction).
  std::optional<ssdf::Camera> predict(int ahead) const;

 private:
  std::vector<ssdf::Camera> history_;
};

struct PrefetchChoice {
  uint32_t chunk = 0;
  float distance = 0.0f;  // from the predicted eye to the chunk's box: the request's order key
};

// The chunks to prefetch for the predicted cameras (one and two frames
// ahead): culled with boxes dilated by radius_m as a frame would, minus
// deformable chunks and those `resident` says are on the GPU or in the CPU
// cache, nearest first (distance to the predicted eye that found it first),
// then cut at max_chunks or where the next chunk's bytes exceed what is left
// of room_bytes.
inline constexpr uint32_t kMaxPrefetch = 64;
std::vector<PrefetchChoice> plan_prefetch(const Manifest& manifest, const SceneState& state,
                                          const std::vector<ssdf::Camera>& predicted, int guard_px, float radius_m,
                                          const std::function<bool(uint32_t)>& resident, uint64_t room_bytes,
                                          uint32_t max_chunks = kMaxPrefetch);

}  // namespace vgr
