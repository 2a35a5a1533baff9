// The Embree ground truth following the pose; see truth_poses.hpp.
#include "truth_poses.hpp"

#include "stopwatch.hpp"

namespace vgr {

void TruthPoses::ensure(const Package& package, const SceneState& state,
                        const std::unordered_map<uint32_t, ChunkMesh>& cpu_cache, FrameStats& fs) {
  if (scene_ && key_ == state.pose_key()) return;
  const Manifest& m = package.manifest();
  auto t0 = Clock::now();
  double decode_ms = 0.0;
  auto chunk_mesh = [&](uint32_t c) -> ChunkMesh {
    if (auto it = cpu_cache.find(c); it != cpu_cache.end()) return it->second;
    auto td = Clock::now();
    ChunkMesh mesh = package.load_chunk(c);
    decode_ms += ms_since(td);
    return mesh;
  };
  auto& defs = state.deformables();
  if (scene_) {
    // Deformables first: they compare against the transform the truth
    // holds, which the object loop below moves on.
    for (size_t i = 0; i < defs.size(); ++i) {
      const glm::mat4& x = state.transform(defs[i].object_id);
      if (deformable_time_[i] == defs[i].evaluated_time && x == transforms_[defs[i].object_id - 1]) continue;
      scene_->update_mesh(deformable_handle_[i], defs[i].positions, x);
      deformable_time_[i] = defs[i].evaluated_time;
    }
    for (const ObjectInfo& o : m.objects) {
      const glm::mat4& x = state.transform(o.id);
      if (x == transforms_[o.id - 1]) continue;
      for (TruthMesh& tm : meshes_[o.id - 1]) {
        if (tm.positions.empty()) {
          ChunkMesh mesh = chunk_mesh(tm.chunk);
          scene_->update_mesh(tm.handle, mesh.positions, x);
        } else {
          scene_->update_mesh(tm.handle, tm.positions, x);
        }
      }
      transforms_[o.id - 1] = x;
    }
    scene_->commit();
    key_ = state.pose_key();
    refit_ms_ = ms_since(t0);
    fs.truth_refit_ms = refit_ms_;
    fs.truth_decode_ms = decode_ms;
    return;
  }
  auto scene = std::make_unique<ssdf::GroundTruthScene>(0, /*dynamic=*/true);
  meshes_.assign(m.objects.size(), {});
  transforms_.assign(m.objects.size(), glm::mat4(1.0f));
  for (const ObjectInfo& o : m.objects) transforms_[o.id - 1] = state.transform(o.id);
  for (const ChunkInfo& c : m.chunks) {
    if (state.chunk_is_deformable(c.index)) continue;
    const ObjectInfo* o = m.find_object(c.object_id);
    const bool refittable = (o && (o->kind != ObjectKind::Static || !o->motion.empty())) || state.moved(c.object_id);
    ChunkMesh mesh = chunk_mesh(c.index);
    TruthMesh tm;
    tm.chunk = c.index;
    tm.handle = scene->add_mesh(c.object_id, mesh.positions, mesh.indices, state.transform(c.object_id), refittable);
    if (tm.handle == ssdf::GroundTruthScene::kNoMesh) continue;
    if (refittable) tm.positions = std::move(mesh.positions);
    meshes_[c.object_id - 1].push_back(std::move(tm));
  }
  deformable_handle_.clear();
  deformable_time_.clear();
  for (const SceneState::Deformable& d : defs) {
    deformable_handle_.push_back(
        scene->add_mesh(d.object_id, d.positions, d.model->indices(), state.transform(d.object_id), true));
    deformable_time_.push_back(d.evaluated_time);
  }
  scene->commit();
  scene_ = std::move(scene);
  key_ = state.pose_key();
  build_ms_ = ms_since(t0);
  decode_ms_ = decode_ms;
  fs.truth_build_ms = build_ms_;
  fs.truth_decode_ms = decode_ms;
}

}  // namespace vgr
