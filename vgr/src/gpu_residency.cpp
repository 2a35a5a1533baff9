// CPU cache + GPU set of the renderer under byte budgets; see gpu_residency.hpp.
#include "gpu_residency.hpp"

#include "render_units.hpp"
#include "stopwatch.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace vgr {

GpuResidency::GpuResidency(uint64_t cpu_budget_bytes, uint32_t chunk_count,
                           std::function<void(uint32_t, uint32_t)> progress)
    : chunk_count_(chunk_count), progress_(std::move(progress)), cpu_(cpu_budget_bytes), gpu_(0) {}

void GpuResidency::init_deformables(const SceneState& state, uint64_t gpu_budget_bytes) {
  for (const SceneState::Deformable& d : state.deformables()) {
    deformable_meshes_.emplace_back(d.positions, d.model->indices());
    deformable_uploaded_time_.push_back(d.evaluated_time);
    deformable_gpu_bytes_ += deformable_meshes_.back().gpu_bytes();
  }
  if (deformable_gpu_bytes_ > gpu_budget_bytes)
    throw std::invalid_argument("GPU budget of " + std::to_string(gpu_budget_bytes) +
                                " bytes is smaller than the deformable meshes (" +
                                std::to_string(deformable_gpu_bytes_) + " bytes)");
  gpu_ = LruBudget(gpu_budget_bytes - deformable_gpu_bytes_);
}

void GpuResidency::update_deformables(const SceneState& state) {
  auto& defs = state.deformables();
  for (size_t i = 0; i < defs.size(); ++i)
    if (!(deformable_uploaded_time_[i] == defs[i].evaluated_time)) {
      deformable_meshes_[i].update_positions(defs[i].positions);
      deformable_uploaded_time_[i] = defs[i].evaluated_time;
    }
}

const ssdf::GpuMesh* GpuResidency::unit_mesh(uint32_t u) const {
  if (u >= chunk_count_) return &deformable_meshes_[u - chunk_count_];
  auto it = gpu_meshes_.find(u);
  return it == gpu_meshes_.end() ? nullptr : &it->second;
}

const ChunkMesh* GpuResidency::cached(uint32_t c) const {
  auto it = cpu_cache_.find(c);
  return it == cpu_cache_.end() ? nullptr : &it->second;
}

void GpuResidency::note_peaks() {
  fs_->cpu_peak_bytes = std::max(fs_->cpu_peak_bytes, cpu_.used());
  fs_->gpu_peak_bytes = std::max(fs_->gpu_peak_bytes, gpu_.used() + deformable_gpu_bytes_);
}

bool GpuResidency::upload(uint32_t c, const ChunkMesh& mesh) {
  auto t0 = Clock::now();
  bool ok = false;
  for (uint32_t e : gpu_.insert(c, mesh_bytes(mesh), epoch_, &ok)) gpu_meshes_.erase(e);
  if (!ok) return false;
  gpu_meshes_.emplace(c, ssdf::GpuMesh(mesh.positions, mesh.indices));
  fs_->upload_ms += ms_since(t0);
  note_peaks();
  if (progress_) progress_(uint32_t(gpu_meshes_.size()), chunk_count_);
  return true;
}

bool GpuResidency::cache(uint32_t c, ChunkMesh mesh, bool protect) {
  bool ok = false;
  for (uint32_t e : cpu_.insert(c, mesh_bytes(mesh), epoch_, &ok)) cpu_cache_.erase(e);
  if (!ok) return false;
  if (!protect) cpu_.touch(c, kNotInUse);
  cpu_cache_[c] = std::move(mesh);
  note_peaks();
  return true;
}

void GpuResidency::absorb(ChunkStreamer& streamer, const std::vector<uint8_t>& need, uint64_t prefetch_protect_from) {
  // A chunk that failed to load (its file deleted or corrupted while the
  // server runs) fails the frame that needs it, naming the file, after the
  // rest of the batch is kept (those chunks are not requested again); one
  // this frame does not need (a prefetch) is skipped: a later frame that
  // needs it requests it again and fails then.
  std::string failed;
  for (LoadedChunk& l : streamer.take_completed()) {
    if (!l.error.empty()) {
      if (failed.empty() && l.index < need.size() && need[l.index]) failed = l.error;
      continue;
    }
    ++fs_->chunks_decoded;
    fs_->decode_ms += l.decode_ms;
    decoded_triangles_ += l.mesh.triangle_count();
    const uint32_t c = l.index;
    if (gpu_meshes_.count(c)) continue;
    if (!need[c] && l.priority == ChunkPriority::Prefetch) {
      // A prefetch only takes CPU room nothing used in this or the last
      // frame holds (docs/architecture.md §5: visible > relevant > prefetch); never the GPU.
      if (cpu_cache_.count(c)) continue;
      bool ok = false;
      for (uint32_t e : cpu_.insert_unprotected(c, mesh_bytes(l.mesh), epoch_, prefetch_protect_from, &ok))
        cpu_cache_.erase(e);
      if (ok) {
        cpu_cache_[c] = std::move(l.mesh);
        ++fs_->prefetch_arrived;
        note_peaks();
      } else {
        ++fs_->prefetch_dropped;
      }
    } else if (!need[c]) {
      cache(c, std::move(l.mesh), false);  // no longer relevant
    } else if (upload(c, l.mesh)) {
      cache(c, std::move(l.mesh), false);  // a copy for re-upload after GPU eviction, while it fits
    } else {
      // The GPU holds only chunks in use this round: the relevant set does
      // not fit, the frame cannot complete (flagged, never hidden).
      fs_->budget_exceeded = true;
      cache(c, std::move(l.mesh), true);
    }
  }
  if (!failed.empty()) throw PackageError(failed);
}

void GpuResidency::clear_chunks() {
  cpu_cache_.clear();
  gpu_meshes_.clear();
  cpu_ = LruBudget(cpu_.budget());
  gpu_ = LruBudget(gpu_.budget());
}

}  // namespace vgr
