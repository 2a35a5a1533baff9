// vgr/src/frame_planner.hpp — which chunks a frame draws (internal; steps
// (1)-(3) of scene_renderer.hpp, iterated with streaming): cull the units to
// the D-dilated frustum, find the visible depth with occlusion queries, test
// every candidate's D-dilated box against it (the relevance test), request
// and upload what is relevant and missing, and repeat until the relevant set
// is resident, the deadline passes or the budget cannot hold it. Why that set
// is conservative is argued at the top of frame_planner.cpp.
//
// The free functions are the planner's CPU decisions: no GL, testable
// without a context. FramePlanner::plan drives the GL visibility pass.
#pragma once

#include "render_units.hpp"
#include "stopwatch.hpp"

#include <vgr/culling.hpp>
#include <vgr/scene_renderer.hpp>
#include <vgr/streamer.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/kernels.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace vgr {

class GpuResidency;
class VisibilityBackend;

// Rounding margin added to every box before a query (dominates the rounding
// of rasterised reversed-Z depths; frame_planner.cpp).
float box_margin(const Aabb& box, const glm::vec3& eye);

// Whether a frame may drop candidates by the relevance test: not with culling
// off, nor for the kernels that read beyond D of the visible point (directed,
// xray-back get every frustum candidate).
bool relevance_test_applies(bool culling, ssdf::KernelType kernel);

// Boxes within this distance of the eye may be clipped by the near plane of
// `view` (the near rectangle of the guarded frustum lies within it): they
// count as visible / relevant without a query.
float near_clip_radius(const ssdf::ViewParams& view);

// Candidates front to back: chunks whose D-dilated box meets the frustum,
// plus deformables likewise (ties keep chunk order); with culling off, every
// non-deformable chunk in index order, then every deformable.
std::vector<uint32_t> frame_candidates(const RenderUnits& units, const ssdf::ViewParams& view, const glm::vec3& eye,
                                       float radius, bool culling);

// The first round of a cold view (no chunk of the view resident): every
// candidate whose box (with the margin) meets the undilated view frustum may
// be visible and is relevant, as are deformables (always resident); sets
// visible[u] for those and returns them in candidate order.
std::vector<uint32_t> cold_round(const RenderUnits& units, const ssdf::ViewParams& view, const glm::vec3& eye,
                                 const std::vector<uint32_t>& cand, std::vector<uint8_t>& visible);

// What a round waits for among the missing relevant chunks `still`: the
// potentially visible ones if any (they change the visible depth: re-test
// once they are in), else all of them. final: no missing chunk is visible,
// so the round's relevant set is final once the wait set is in.
struct WaitSet {
  std::vector<uint32_t> chunks;
  bool final = false;
};
WaitSet choose_wait_set(const std::vector<uint32_t>& still, const std::vector<uint8_t>& visible);

// Deterministic A-buffer order of units: RenderUnits::order, then unit
// index (the order --no-culling draws too).
std::vector<uint32_t> draw_order(const RenderUnits& units, std::vector<uint32_t> selected);

class FramePlanner {
 public:
  FramePlanner(const RenderUnits& units, GpuResidency& residency, ChunkStreamer& streamer);

  // The iterated frame: returns the relevant units (what to draw) and fills
  // the planning counters of fs. GL thread.
  std::vector<uint32_t> plan(const RenderRequest& req, const ssdf::ViewParams& view, VisibilityBackend& vis,
                             FrameStats& fs);

  // Residency epoch of this frame's first round: a prefetch issued after the
  // frame may only take CPU room nothing used since then holds.
  uint64_t frame_first_epoch() const { return frame_first_epoch_; }
  // Forgets the previous frame's visible set (the next frame seeds nothing).
  void forget_visible();

 private:
  bool any_chunk_resident(const std::vector<uint32_t>& cand) const;
  void absorb(FrameStats& fs);
  std::vector<uint32_t> visibility_and_relevance(const ssdf::ViewParams& view, const glm::vec3& eye, float radius,
                                                 const std::vector<uint32_t>& cand, const std::vector<uint8_t>& seed,
                                                 std::vector<uint8_t>& visible, VisibilityBackend& vis,
                                                 FrameStats& fs);
  bool wait_for(const std::vector<uint32_t>& set, double deadline_ms, Clock::time_point t_start, FrameStats& fs);

  RenderUnits units_;
  GpuResidency& residency_;
  ChunkStreamer& streamer_;
  std::vector<uint8_t> prev_visible_;  // by unit (CHC++ temporal coherence)
  std::vector<uint8_t> need_;          // by chunk: relevant and not resident (this round)
  std::vector<uint8_t> seen_;          // by chunk: hit/miss already counted this frame
  uint64_t frame_first_epoch_ = 1;
  uint64_t prev_frame_first_epoch_ = 1;  // ... of the previous frame (what prefetch arrivals may not evict since)
};

}  // namespace vgr
