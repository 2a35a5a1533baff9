// vgr/src/ray_visibility.hpp — the frame planner's visibility pass by ray
// casting (internal; docs/architecture.md §12), used with the ray capture so
// that no step of a frame rasterises triangles:
//   * draw: the first hit of every buffer pixel's centre ray over the drawn
//     units' BVHs (RayScene; one two-level scene per call), nearer hits
//     replacing the depth; WriteQuery flags the draws that are nearest
//     somewhere (a subset of GL's "passed when drawn": the planner re-tests
//     every resident candidate's relevance anyway);
//   * query_boxes: a box passes if, somewhere in the screen rectangle of its
//     projected corners, the depth is at or behind the box's nearest corner
//     depth — tested on a max-depth pyramid at the level where the
//     rectangle spans at most 2 x 2 texels. Background counts as +inf for
//     Occlusion and as -inf (never passes) for Relevance. A box with corners
//     on both sides of the near plane tests the whole buffer.
// Every test passes at least where the GL pass's would (a superset of
// pixels, a nearer or equal box depth), so the relevant set stays
// conservative (frame_planner.cpp).
#pragma once

#include "ray_scene.hpp"
#include "render_units.hpp"
#include "visibility_backend.hpp"

#include <functional>
#include <vector>

namespace vgr {

class RayVisibilityPass final : public VisibilityBackend {
 public:
  // ensure_bvhs(units): make the listed units' BVHs present in `scene`.
  using EnsureBvhs = std::function<void(const std::vector<uint32_t>&)>;
  RayVisibilityPass(RayScene& scene, EnsureBvhs ensure_bvhs);

  void begin(const ssdf::ViewParams& view) override;
  std::vector<uint8_t> draw(std::span<const MeshDraw> draws, DrawMode mode) override;
  std::vector<uint8_t> query_boxes(std::span<const Aabb> boxes, BoxTest test) override;
  void end() override {}
  uint32_t queries_issued() const override { return queries_; }
  void reset_counters() override { queries_ = 0; }

  // The depth after the draws (buffer pixels, GL row order; +inf = none).
  const std::vector<float>& depth() const { return depth_; }

 private:
  void build_pyramids();
  bool box_passes(const Aabb& box, const std::vector<std::vector<float>>& pyramid) const;

  RayScene& scene_;
  EnsureBvhs ensure_;
  ssdf::ViewParams view_;
  int width_ = 0, height_ = 0;
  std::vector<float> depth_;
  // Max-depth pyramids: level 0 is the buffer, each level halves (rounding up).
  std::vector<std::vector<float>> occlusion_, relevance_;
  std::vector<std::pair<int, int>> level_size_;
  bool pyramids_valid_ = false;
  uint32_t queries_ = 0;
};

}  // namespace vgr
