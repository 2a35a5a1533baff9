// vgr/src/truth_poses.hpp — the Embree ground truth following the scene's
// pose (internal): the truth a groundtruth render and point_query read.
// Built once over the true triangles (every chunk, decoded where the CPU
// cache lacks it) as a dynamic two-level scene (ssdf::GroundTruthScene
// dynamic = true): dynamic objects' chunks and the deformables are added
// refittable with their object-space positions kept. When the pose changes,
// only the meshes of objects whose transform changed and the deformables
// whose time changed are updated (same topology: Embree refits their BVHs,
// RTC_BUILD_QUALITY_REFIT; a static object moved by an override has its
// chunks re-decoded and only its BVH rebuilt) and the scene re-committed (top
// level) — no full rebuild. No GL.
#pragma once

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/scene_state.hpp>

#include <ssdf/reference/groundtruth.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

namespace vgr {

class TruthPoses {
 public:
  // Brings the truth to the state's pose (build, or update + commit; nothing
  // if the pose key is unchanged). Chunks come from cpu_cache where present,
  // else from package.load_chunk. Reports truth_build_ms / truth_refit_ms /
  // truth_decode_ms into fs for the work done now.
  void ensure(const Package& package, const SceneState& state,
              const std::unordered_map<uint32_t, ChunkMesh>& cpu_cache, FrameStats& fs);
  void reset() { scene_.reset(); }

  ssdf::GroundTruthScene& scene() { return *scene_; }
  // Of the last full build (reported by every groundtruth frame).
  double build_ms() const { return build_ms_; }
  double decode_ms() const { return decode_ms_; }

 private:
  struct TruthMesh {
    uint32_t handle = ssdf::GroundTruthScene::kNoMesh;
    uint32_t chunk = 0;             // source chunk (static objects: re-decoded if ever moved)
    std::vector<float> positions;   // object space, kept for refittable meshes
  };
  std::unique_ptr<ssdf::GroundTruthScene> scene_;
  std::vector<double> key_;
  double build_ms_ = 0.0, decode_ms_ = 0.0, refit_ms_ = 0.0;
  std::vector<std::vector<TruthMesh>> meshes_;   // by object id - 1
  std::vector<glm::mat4> transforms_;            // by object id - 1, the pose the truth holds
  std::vector<uint32_t> deformable_handle_;      // by deformable
  std::vector<double> deformable_time_;
};

}  // namespace vgr
