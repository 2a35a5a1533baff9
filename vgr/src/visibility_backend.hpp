// vgr/src/visibility_backend.hpp — what the frame planner needs of a
// visibility pass (internal; docs/architecture.md §5 steps 2-3, §12): a depth
// of the drawn units, per-draw "passed" flags and box tests against that
// depth. Two implementations: the GL one (gl/visibility_pass.hpp: occlusion
// queries, used with the raster capture) and the ray-cast one
// (ray_visibility.hpp: first hits of the pixel-centre rays and a max-depth
// pyramid, used with the ray capture). Both are conservative the same way:
// a box test may pass where the box holds nothing visible, never the other
// way round (frame_planner.cpp argues why that keeps the image exact).
#pragma once

#include <vgr/format/package.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gpu_mesh.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace vgr {

struct MeshDraw {
  const ssdf::GpuMesh* mesh = nullptr;
  glm::mat4 model{1.0f};  // object -> world
  uint32_t unit = 0;      // render unit (render_units.hpp): the ray pass finds its BVH by it
};

class VisibilityBackend {
 public:
  virtual ~VisibilityBackend() = default;
  // Clears the depth for `view` (buffer size, guarded projection). Pair with end().
  virtual void begin(const ssdf::ViewParams& view) = 0;
  enum class DrawMode {
    Write,       // nearer surfaces replace the depth; returns nothing
    WriteQuery,  // the same, and out[i] = 1 if draw i is in front somewhere
                 // (CHC++: a previously visible chunk that fails is hidden by what came before)
  };
  virtual std::vector<uint8_t> draw(std::span<const MeshDraw> draws, DrawMode mode) = 0;
  enum class BoxTest {
    Occlusion,  // could the box hold a visible point? (background counts as infinitely far)
    Relevance,  // does the box reach in front of a visible point? (only pixels with a surface)
  };
  // out[i] = 1 if box i reaches in front of the depth somewhere (see BoxTest).
  virtual std::vector<uint8_t> query_boxes(std::span<const Aabb> boxes, BoxTest test) = 0;
  virtual void end() = 0;
  virtual uint32_t queries_issued() const = 0;
  virtual void reset_counters() = 0;
};

}  // namespace vgr
