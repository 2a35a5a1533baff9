// vgr/scene_state.hpp — where every object is at a given time (docs/architecture.md §5
// "Dynamic content"): rigid transforms (per-object override, else the
// object's motion file at time t, else the manifest's rest transform) and
// deformable objects evaluated at t with OpenSubdiv stencils
// (vgr::DeformableModel). Pure CPU, no GL: the renderer and the Embree ground
// truth read the same state, and tests check it without a context.
//
// Deformable objects are drawn from their evaluated mesh, never from their
// chunks: the chunks hold the t = 0 surface re-chunked and quantised by the
// package writer, so their vertices cannot be re-posed; chunk_bounds() gives
// those chunks an empty box so culling never selects them.
//
// Not thread-safe; the render thread owns it.
#pragma once

#include <vgr/culling.hpp>
#include <vgr/format/dynamics.hpp>
#include <vgr/format/package.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <vector>

namespace vgr {

class SceneState {
 public:
  struct Deformable {
    uint32_t object_id = 0;
    std::unique_ptr<DeformableModel> model;
    std::vector<float> positions;  // object space, xyz per refined vertex, at evaluated_time
    double evaluated_time = 0.0;
    Aabb world_bounds;             // of the evaluated positions under the current transform
    uint32_t order_key = 0;        // first chunk index of the object (draw order among chunks)
  };

  // Reads the motion and deformable files the manifest names. Throws
  // PackageError naming the file (unreadable, malformed, or a cage the model
  // rejects).
  explicit SceneState(const Package& package);

  // Poses the scene. Returns true if anything changed since the last call
  // (transforms or deformable positions). Throws std::invalid_argument for an
  // override naming no object or a non-finite matrix.
  bool update(double time, const std::map<uint32_t, glm::mat4>& overrides);

  const glm::mat4& transform(uint32_t object_id) const { return transforms_[object_id - 1]; }
  bool moved(uint32_t object_id) const { return moved_[object_id - 1] != 0; }
  uint32_t objects_moved() const;
  // World bounds per chunk: rest pose for static chunks, the current pose for
  // moved objects (flagged moved: culled one by one), empty for chunks of
  // deformable objects.
  const ChunkBounds& chunk_bounds() const { return bounds_; }
  bool chunk_is_deformable(uint32_t chunk) const { return chunk_deformable_[chunk] != 0; }

  std::vector<Deformable>& deformables() { return deformables_; }
  const std::vector<Deformable>& deformables() const { return deformables_; }
  uint64_t deformable_triangles() const;

  // A fingerprint of the pose (every moved transform, every deformable's
  // time): equal keys mean equal geometry (the ground truth reuses its BVH).
  const std::vector<double>& pose_key() const { return key_; }
  double last_update_ms() const { return update_ms_; }

 private:
  const Package& package_;
  std::map<uint32_t, Motion> motions_;
  std::vector<glm::mat4> transforms_;
  std::vector<uint8_t> moved_;
  std::vector<uint8_t> chunk_deformable_;
  ChunkBounds bounds_;
  std::vector<Deformable> deformables_;
  std::vector<double> key_;
  bool first_ = true;
  double update_ms_ = 0.0;
};

}  // namespace vgr
