// vgr/src/render_units.hpp — chunks and deformable objects behind one index
// (internal to the renderer): unit u < chunks is chunk u, u >= chunks is
// deformable u - chunks. The frame planner, the draw order and the GPU
// residency speak units; pure CPU, no GL.
#pragma once

#include <vgr/format/package.hpp>
#include <vgr/scene_state.hpp>

#include <cstdint>

namespace vgr {

// Byte sizes the budgets count: the exact size of a decoded mesh, and the
// same figure from the manifest before decoding (float positions, uint32
// indices).
inline uint64_t mesh_bytes(const ChunkMesh& m) { return (m.positions.size() + m.indices.size()) * sizeof(float); }
inline uint64_t chunk_bytes(const ChunkInfo& c) { return (uint64_t(c.vertices) * 3 + uint64_t(c.triangles) * 3) * 4; }

struct RenderUnits {
  const Package& package;
  const SceneState& state;

  uint32_t chunk_count() const { return uint32_t(package.manifest().chunks.size()); }
  uint32_t count() const { return chunk_count() + uint32_t(state.deformables().size()); }
  bool is_chunk(uint32_t u) const { return u < chunk_count(); }
  const SceneState::Deformable& deformable(uint32_t u) const { return state.deformables()[u - chunk_count()]; }
  Aabb box(uint32_t u) const { return is_chunk(u) ? state.chunk_bounds().world[u] : deformable(u).world_bounds; }
  uint32_t object(uint32_t u) const {
    return is_chunk(u) ? package.manifest().chunks[u].object_id : deformable(u).object_id;
  }
  // A-buffer order: chunk index, a deformable at its first chunk's place.
  uint32_t order(uint32_t u) const { return is_chunk(u) ? u : deformable(u).order_key; }
};

}  // namespace vgr
