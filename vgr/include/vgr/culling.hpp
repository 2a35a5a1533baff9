// vgr/culling.hpp — view-frustum culling over the package's chunk hierarchy
// (docs/architecture.md §5 step 1). Pure CPU, no GL: testable on its own (CONTRIBUTING.md).
#pragma once

#include <vgr/format/package.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace vgr {

// Six planes (a,b,c,d) with a·x + b·y + c·z + d >= 0 inside, normalised, from
// a clip-from-world matrix (Gribb & Hartmann's plane extraction).
class Frustum {
 public:
  enum class Side { Outside, Intersects, Inside };
  explicit Frustum(const glm::mat4& clip_from_world);
  // Conservative: Outside only if the box is entirely behind one plane.
  Side classify(const Aabb& box) const;
  const glm::vec4& plane(int i) const { return planes_[i]; }

 private:
  glm::vec4 planes_[6];
};

// Per-frame world bounds of each chunk. Static objects use the package's rest
// pose; objects whose transform or shape changes (dynamic, deformable) get
// their current bounds here, and are tested chunk by chunk instead of through
// the rest-pose hierarchy.
struct ChunkBounds {
  std::vector<Aabb> world;          // indexed by chunk
  std::vector<uint8_t> moved;       // 1 = not in its rest pose (skip the hierarchy)
};
ChunkBounds rest_chunk_bounds(const Manifest& manifest);

struct CullStats {
  uint32_t nodes_visited = 0;
  uint32_t chunks_tested = 0;
  uint32_t chunks_in_frustum = 0;
};

// Chunks whose world box grown by `dilate_m` (the domain radius D: geometry
// just outside the view can still be within D of a visible point) meets the
// frustum, sorted front to back by the distance from `eye` to the box, ties
// by chunk index — a deterministic order (the stencil mode needs it).
std::vector<uint32_t> cull_chunks(const Manifest& manifest, const ChunkBounds& bounds, const Frustum& frustum,
                                  const glm::vec3& eye, float dilate_m, CullStats* stats = nullptr);

// Squared distance from p to the box (0 inside).
float distance_squared(const Aabb& box, const glm::vec3& p);

}  // namespace vgr
