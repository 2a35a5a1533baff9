// server/backend.hpp — the seam between the server's session/queue logic and
// the renderer (after bgfx's RendererContextI: one interface, swappable
// implementations). The production backend is make_scene_backend()
// (vgr::SceneRenderer on an EGL context, scene_backend.hpp); tests drive the
// server with a fake one to exercise queueing, supersede, cancel and limits
// deterministically.
//
// Thread affinity: start(), render(), point_query() and stop() are called on
// the server's single render thread, in that order of life (start first, stop
// last); clearance() is called on the server's analysis thread, between
// start() and stop(), concurrently with render() (it needs no GL: it must
// only share what is thread-safe, the package); scene_info(),
// supports_point_query() and supports_clearance() may be called from any
// thread once the backend is constructed and must be thread-safe.
#pragma once

#include <protocol/messages.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace server {

// The scene state a session has set (SetAnimationTime, SetObjectTransform):
// per session, so that one reviewer moving a car body never changes what
// another sees, and so that refinement can key on it. A render or point query
// is answered in the state its session had when the request arrived.
struct SessionScene {
  double time_s = 0.0;                                    // animation time
  std::map<uint32_t, std::array<float, 16>> transforms;   // object id -> object->world, column-major
  bool operator==(const SessionScene&) const = default;
};

// One rendered frame (possibly several refinement frames inside the backend).
struct BackendImage {
  int width = 0, height = 0;        // camera pixels
  std::vector<float> distance;      // row 0 = top; metres; +inf clear; NaN no surface
  std::vector<uint32_t> nearest_id; // row 0 = top; 0 = none
  std::vector<uint32_t> visible_id; // row 0 = top; A(x) (empty if the backend has none)
  std::vector<float> depth;         // row 0 = top; linear view depth of p(x) (empty if none)
  std::vector<float> witness;       // 3 per pixel, world; only when the request asked for kOutWitness
  std::vector<float> error_bound;   // row 0 = top; NaN where not stated (empty if none)
  float error_bound_m = -1.0f;      // -1 = not stated
  std::vector<uint8_t> color_rgba;  // RGBA8 row 0 = top, width x color_height (legend rows below)
  int color_height = 0;
  std::string stats_json;           // docs/architecture.md §9 stats.json
  bool complete = true;             // every relevant chunk was drawn
  uint64_t cpu_resident_bytes = 0;  // renderer caches after the frame (0 if unknown)
  uint64_t gpu_resident_bytes = 0;
};

// Thrown by a backend for a request it cannot serve: the server answers with
// this code and message (e.g. Unsupported, InvalidValue).
struct BackendError {
  protocol::ErrorCode code = protocol::ErrorCode::Internal;
  std::string message;
};

// The backend's memory budgets and what each holds now (Stats,
// docs/architecture.md §13 "Memory budgets").
struct MemoryReport {
  uint64_t limit_bytes = 0;  // the memory the budgets were derived from; 0 unknown
  std::string limit_source;
  std::vector<protocol::MemoryBudget> budgets;
};

class RenderBackend {
 public:
  virtual ~RenderBackend() = default;

  // Render thread, once: create the GL context, load the scene. Throws
  // std::exception with a message naming what failed.
  virtual void start() = 0;
  // Render thread: one render of `request` in the session's scene state.
  // `frame_seed` offsets the kernels' RNG / Halton index (KernelParams::frame)
  // so that refinement across requests draws new samples. `wait_ms` > 0
  // bounds how long the renderer may wait for missing chunks (what is left of
  // the request's deadline; at the bound it draws what is resident and flags
  // the image incomplete); 0 = wait until complete (or, for a progressive
  // request, not at all). Throws BackendError or std::exception.
  virtual BackendImage render(const protocol::RenderRequest& request, const SessionScene& scene,
                              uint32_t frame_seed, double wait_ms) = 0;
  // Render thread: world-space closest points in the session's scene state.
  // Only called if supports_point_query(). Throws BackendError or
  // std::exception.
  virtual protocol::PointQueryResult point_query(const protocol::PointQuery& query, const SessionScene& scene) = 0;
  // Analysis thread: the model-wide clearance analysis in the session's scene
  // state (docs/architecture.md §10). progress is called between batches;
  // when it returns false the analysis stops and returns what it found
  // (cancelled = true). Only called if supports_clearance(). Throws
  // BackendError or std::exception.
  using ClearanceProgressFn = std::function<bool(const protocol::ClearanceProgress&)>;
  virtual protocol::ClearanceResult clearance(const protocol::ClearanceRequest& request, const SessionScene& scene,
                                              const ClearanceProgressFn& progress) {
    (void)request, (void)scene, (void)progress;
    throw BackendError{protocol::ErrorCode::Unsupported, "clearance: not supported by this backend"};
  }
  // Render thread, once, after start() and before any job: the health
  // check's proof that the renderer works (server.hpp, health). The default
  // renders one 8 x 8 view of the scene's smallest object through render()
  // (a real cull, stream, decode, draw and kernel) and checks the image's
  // size; throws with what failed.
  virtual void probe();
  // Render thread, whenever the job queue has just run empty: give back
  // memory the finished jobs left behind but no cache holds (default:
  // nothing).
  virtual void idle() {}
  // Render thread, once, last: release GL objects and the context.
  virtual void stop() = 0;

  // Any thread.
  virtual const protocol::SceneInfo& scene_info() const = 0;
  virtual bool supports_point_query() const = 0;
  virtual bool supports_clearance() const { return false; }
  // Budgets and their use as of the last job (a backend without budgets
  // reports none); must be thread-safe.
  virtual MemoryReport memory() const { return {}; }
  virtual std::string describe() const = 0;  // for logs: renderer, platform
};

}  // namespace server
