// vgr/scene_renderer.hpp — one distance-image render of a package: the path
// shared by `ssdf-render` (in-process) and, later, the server.
//
// This is the "load everything" path of issue 3: every chunk is decoded and
// uploaded at construction. The visibility-guided, streaming path (issue 5)
// replaces what gets drawn; the request/result types stay.
// Thread affinity: construct, render and destroy on the GL thread.
#pragma once

#include <vgr/package.hpp>

#include <ssdf/abuffer.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/kernels.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vgr {

struct RenderRequest {
  ssdf::Camera camera;
  ssdf::KernelParams params;        // kernel, samples, D, query/environment sets, threshold
  bool groundtruth = false;         // Embree geometric exact (same params.kernel semantics) instead of GL
  ssdf::ABufferMode abuffer = ssdf::ABufferMode::LinkedList;
  int frames = 1;                   // refinement frames (min-combined)
  int guard_px = 0;                 // guard band (DESIGN §4)
};

struct RenderResult {
  int width = 0, height = 0;
  std::vector<float> distance;      // row 0 = top; metres; +inf clear; NaN no surface
  std::vector<uint32_t> nearest_id; // row 0 = top; 0 = none
  std::vector<uint32_t> visible_id; // row 0 = top; A(x), 0 = no surface
  std::vector<uint8_t> color;       // RGBA8, row 0 = top, width x color_height (legend below the image)
  int color_height = 0;
  std::string stats_json;           // DESIGN §9 stats.json
};

class SceneRenderer {
 public:
  // Decodes and uploads every chunk. progress(done, total) per chunk.
  SceneRenderer(const Package& package, const ssdf::GlContext& context,
                const std::function<void(uint32_t, uint32_t)>& progress = {});
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  RenderResult render(const RenderRequest& request);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vgr
