// vgr/src/gpu_residency.hpp — where the renderer's chunks live (internal):
// decoded chunks in a CPU cache and uploaded chunks on the GPU, each under a
// byte budget (LruBudget: resident bytes never exceed it), plus the
// deformable meshes, which are always resident and come off the GPU budget
// first. Takes the decode workers' output (absorb) by the priorities of
// docs/architecture.md §5: a needed chunk goes to the GPU, a prefetch only
// into CPU room nothing recently used holds.
//
// GL thread (uploads create buffers).
#pragma once

#include <vgr/residency.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/scene_state.hpp>
#include <vgr/streamer.hpp>

#include <ssdf/gpu_mesh.hpp>

#include <cstdint>
#include <functional>
#include <unordered_map>
#include <vector>

namespace vgr {

class GpuResidency {
 public:
  // LruBudget frame of entries nothing protects.
  static constexpr uint64_t kNotInUse = 0;

  GpuResidency(uint64_t cpu_budget_bytes, uint32_t chunk_count, std::function<void(uint32_t, uint32_t)> progress);

  // Uploads the deformables' meshes (at the state's current pose) and sizes
  // the chunks' GPU budget to what they leave of gpu_budget_bytes. Throws
  // std::invalid_argument if they alone exceed it.
  void init_deformables(const SceneState& state, uint64_t gpu_budget_bytes);
  // Re-uploads the deformables whose evaluated time changed.
  void update_deformables(const SceneState& state);

  // The frame whose counters uploads, decodes and peaks report into.
  void set_stats(FrameStats* fs) { fs_ = fs; }
  // LruBudget "frame" of the current planning round: what is touched in it is
  // in use and never evicted for something else in the same round.
  uint64_t epoch() const { return epoch_; }
  void next_epoch() { ++epoch_; }

  void note_peaks();
  // Uploads chunk c under the GPU budget; false if everything else resident
  // is in use this round (the budget is never exceeded).
  bool upload(uint32_t c, const ChunkMesh& mesh);
  // Keeps a decoded chunk in the CPU cache; protect = in use this round.
  bool cache(uint32_t c, ChunkMesh mesh, bool protect);
  // Takes what the decode workers finished: needed chunks (need[c]) go to
  // the GPU (a copy stays in the CPU cache while it fits), the rest into the
  // cache; a prefetch only evicts CPU entries last used before
  // prefetch_protect_from. Throws PackageError for a failed decode.
  void absorb(ChunkStreamer& streamer, const std::vector<uint8_t>& need, uint64_t prefetch_protect_from);
  // Drops every chunk (CPU and GPU; the deformables stay).
  void clear_chunks();

  bool on_gpu(uint32_t c) const { return gpu_meshes_.count(c) != 0; }
  bool in_cpu_cache(uint32_t c) const { return cpu_cache_.count(c) != 0; }
  // Unit u's mesh (render_units.hpp), nullptr for a chunk not on the GPU.
  const ssdf::GpuMesh* unit_mesh(uint32_t u) const;
  bool unit_resident(uint32_t u) const { return u >= chunk_count_ || on_gpu(u); }
  const std::unordered_map<uint32_t, ChunkMesh>& cpu_cache() const { return cpu_cache_; }
  const ChunkMesh* cached(uint32_t c) const;

  LruBudget& cpu() { return cpu_; }
  LruBudget& gpu() { return gpu_; }
  const LruBudget& cpu() const { return cpu_; }
  const LruBudget& gpu() const { return gpu_; }
  uint64_t deformable_gpu_bytes() const { return deformable_gpu_bytes_; }
  uint64_t decoded_triangles() const { return decoded_triangles_; }

 private:
  uint32_t chunk_count_;
  std::function<void(uint32_t, uint32_t)> progress_;
  FrameStats* fs_ = nullptr;
  LruBudget cpu_;                                     // decoded chunks (cpu_cache_)
  LruBudget gpu_;                                     // uploaded chunks (gpu_meshes_); budget minus deformables
  std::unordered_map<uint32_t, ChunkMesh> cpu_cache_;
  std::unordered_map<uint32_t, ssdf::GpuMesh> gpu_meshes_;
  std::vector<ssdf::GpuMesh> deformable_meshes_;      // parallel to SceneState::deformables()
  std::vector<double> deformable_uploaded_time_;
  uint64_t deformable_gpu_bytes_ = 0;
  uint64_t epoch_ = 0;
  uint64_t decoded_triangles_ = 0;
};

}  // namespace vgr
