// vgr/src/gl/visibility_pass.hpp — the GL seam of the visibility-guided
// renderer (CONTRIBUTING.md: everything else in vgr is CPU logic): a depth+stencil
// target, chunk draws with per-draw occlusion queries, and box queries for
// the visibility and relevance tests (docs/architecture.md §5 steps 2-3).
//
// Depth: reversed Z with an infinite far plane (glClipControl ZERO_TO_ONE,
// window z = near / linear depth; Reed 2015 "Depth precision visualized",
// Lapidous & Jiao 1999): float depth then has ~1e-7 relative precision at any
// distance, so a box dilated by a millimetre is reliably in front of the
// surfaces it contains, with fixed-function (early) depth tests. The far
// plane is a clip distance a hair beyond the camera's far (pixels the A-buffer
// leaves empty there may show a surface here: only more conservative).
// Coverage: the vertex stage pulls vertices from the GpuMesh buffers and
// computes x, y, w exactly as ssdf/shaders/visible.vert does (same
// expressions, `precise`, `invariant gl_Position`), so the visibility target
// covers the very pixels the A-buffer's visible pass does.
// Stencil: 1 where any triangle was drawn. The relevance test only counts box
// fragments there: a pixel without a visible point needs no relevant chunk.
//
// Thread affinity: the GL thread; create after the context, destroy before.
#pragma once

#include "../visibility_backend.hpp"

#include <vgr/format/package.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gl.hpp>
#include <ssdf/gpu_mesh.hpp>

#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace vgr::glseam {

using vgr::MeshDraw;

class VisibilityPass final : public VisibilityBackend {
 public:
  VisibilityPass();  // compiles the two programs (throws with the info log)
  VisibilityPass(const VisibilityPass&) = delete;
  VisibilityPass& operator=(const VisibilityPass&) = delete;

  // Binds and clears the target for `view` (buffer size, guarded projection);
  // sets the GL state the passes need. Pair with end().
  void begin(const ssdf::ViewParams& view) override;
  // Write: depth GREATER, writes depth, marks stencil. WriteQuery: the same,
  // and out[i] = 1 if any sample of draw i passed when it was drawn.
  std::vector<uint8_t> draw(std::span<const MeshDraw> draws, DrawMode mode) override;
  // Front faces of each world box, depth GEQUAL, no writes, one
  // ANY_SAMPLES_PASSED query each; all queries issued before any result is
  // read (batching). out[i] = 1 if any sample passed.
  std::vector<uint8_t> query_boxes(std::span<const Aabb> boxes, BoxTest test) override;
  // Restores the state the A-buffer expects (clip control, masks, tests).
  void end() override;

  uint32_t queries_issued() const override { return queries_; }
  void reset_counters() override { queries_ = 0; }
  // Its programs, for tests/vgr/test_vgr_shader_interface.cpp (bindings
  // against ssdf/shader_interface.hpp).
  std::array<const ssdf::gl::Program*, 2> programs() const { return {&mesh_program_, &box_program_}; }

 private:
  void ensure_target(int w, int h);
  void ensure_queries(size_t n);

  ssdf::gl::Program mesh_program_, box_program_;
  GLint mesh_model_ = -1, mesh_view_ = -1, mesh_proj_ = -1, mesh_far_ = -1;
  GLint box_min_ = -1, box_max_ = -1, box_view_ = -1, box_proj_ = -1;
  ssdf::gl::VertexArray empty_vao_;
  ssdf::gl::Texture depth_stencil_;
  ssdf::gl::Framebuffer fbo_;
  std::vector<ssdf::gl::Query> queries_pool_;
  int width_ = 0, height_ = 0;
  uint32_t queries_ = 0;
  bool active_ = false;
};

}  // namespace vgr::glseam
