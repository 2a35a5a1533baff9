// vgr/scene_renderer.hpp — one distance-image render of a package: the path
// shared by `ssdf-render` (in-process), the server and the benchmarks.
//
// The visibility-guided renderer (docs/architecture.md §5: culling, relevance, streaming and
// dynamic content). Nothing is loaded at construction; every frame
//   (1) frustum-culls the chunk hierarchy with boxes dilated by D (rest-pose
//       bounds for static objects, current bounds for moved/deforming ones),
//   (2) draws the resident candidates front to back into a depth target with
//       hardware occlusion queries (previous frame's visible set first, the
//       rest queried by their boxes: CHC++-style temporal coherence, Mattausch
//       et al. 2008) to get the visible depth,
//   (3) tests every candidate's box dilated by D against that depth (the
//       relevance test: an occlusion query, no writes), and
//   (4) draws only the relevant chunks into the A-buffer, in chunk order
//       (deterministic; the stencil mode replays it pass after pass).
// Chunks that are not resident are requested from a worker pool (Draco
// decode) with priority visible > relevant > prefetch, kept decoded in a CPU
// cache and uploaded to the GPU under byte budgets (LRU; resident bytes never
// exceed either budget). By default a frame waits — bounded by the request's
// deadline — until every relevant chunk is resident (complete); a progressive
// request returns what is resident now, flagged incomplete.
//
// Dynamic content: per-object rigid transforms (request overrides, else the
// object's motion file at `time`, else the rest pose) and deformable objects
// (OpenSubdiv cage animated at `time`, vgr::DeformableModel, re-uploaded
// whenever the time changes). The Embree ground truth follows the same
// transforms and deformation (built once, then refitted where they change).
//
// Thread affinity: construct, render and destroy on the GL thread. The
// decode workers are internal.
#pragma once

#include <vgr/format/package.hpp>
#include <vgr/streamer.hpp>

#include <ssdf/abuffer.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/kernels.hpp>

#include <glm/glm.hpp>

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace vgr {

// How a frame's fragments are captured (docs/architecture.md §11): the
// rasterised A-buffer (ssdf::ABuffer), Embree rays through the pixel centres
// over the same chunks (cost follows the pixels, not the triangles), or Auto:
// the first Auto frame captures both ways, times them, and keeps the faster
// one for the renderer's life (stats.json "capture" says which and why).
enum class CaptureBackend { Raster, Rays, Auto };
const char* to_string(CaptureBackend backend);
// "raster" | "rays" | "auto"; throws std::invalid_argument naming the value.
CaptureBackend capture_backend_from_string(const std::string& name);

struct RenderRequest {
  ssdf::Camera camera;
  ssdf::KernelParams params;        // kernel, samples, D, query/environment sets, threshold
  bool groundtruth = false;         // Embree geometric exact (same params.kernel semantics) instead of GL
  bool witness = false;             // also read back the witness points (RenderResult::witness; not for groundtruth)
  std::optional<ssdf::ABufferMode> abuffer;  // none: ssdf::preferred_abuffer_mode(context)
  CaptureBackend capture = CaptureBackend::Raster;
  int frames = 1;                   // refinement frames (min-combined)
  int guard_px = 0;                 // guard band (docs/architecture.md §4)
  // --- scene state: where the objects are (motion, overrides, deformation) ---
  double time = 0.0;                // seconds: dynamic objects follow their motion, deformables animate
  std::map<uint32_t, glm::mat4> object_transforms;  // object id -> object->world; beats motion and rest pose
  // --- visibility-guided rendering: culling, relevance test, chunk streaming ---
  bool culling = true;              // false: every chunk is relevant (the reference culling must match)
  // Waiting for chunks: by default until the frame is complete. deadline_ms > 0 bounds the wait
  // (at the deadline the frame is drawn with what is resident, flagged incomplete). progressive
  // without a deadline does not wait at all: what is resident or already decoded now is drawn,
  // the rest stays requested for the next frame (flagged incomplete until it is in).
  bool progressive = false;
  double deadline_ms = 0.0;         // 0 = no bound
};

// Per-frame counters of the visibility-guided path (also in stats_json "vgr").
struct FrameStats {
  bool complete = true;             // every relevant chunk was drawn
  uint32_t missing_relevant = 0;    // relevant chunks that were not resident when drawing
  bool budget_exceeded = false;     // the relevant set did not fit the GPU or CPU budget
  bool deadline_hit = false;        // stopped waiting at the deadline
  bool relevance_test = false;      // false: kernel needs every frustum candidate (directed, xray-back) or culling off
  uint32_t chunks_total = 0;
  uint32_t chunks_in_frustum = 0;   // candidates after frustum culling (boxes dilated by D)
  uint32_t chunks_visible = 0;      // potentially visible: drawn in the visibility pass (box or own samples
                                    // in front of the depth drawn before them), or missing
  uint32_t chunks_relevant = 0;     // candidates whose D-dilated box reaches the visible depth (+ missing
                                    // potentially visible ones, + boxes at the near plane)
  uint32_t chunks_drawn = 0;        // drawn into the A-buffer (relevant and resident)
  uint32_t deformables_drawn = 0;
  uint64_t triangles_total = 0;
  uint64_t triangles_drawn = 0;     // into the A-buffer, per geometry pass
  uint64_t cpu_resident_bytes = 0, gpu_resident_bytes = 0;   // after the frame
  uint64_t cpu_peak_bytes = 0, gpu_peak_bytes = 0;           // high-water marks during the frame
  uint64_t cpu_budget_bytes = 0, gpu_budget_bytes = 0;
  size_t pending_requests = 0;      // queued + decoding, after the frame
  uint32_t chunks_decoded = 0;      // decodes that finished during the frame
  double decode_ms = 0.0;           // worker time of those decodes
  double decode_mtris_per_s = 0.0;  // decoded triangles / worker time
  uint32_t gpu_hits = 0, cpu_hits = 0, misses = 0;  // first need of each relevant chunk this frame
  double cache_hit_rate = 1.0;      // (gpu_hits + cpu_hits) / relevant (1 when nothing was relevant)
  uint32_t cancelled_requests = 0;  // queued requests dropped because they became irrelevant
  uint32_t prefetch_requests = 0;   // live after the frame along the camera motion (issued or kept)
  uint32_t prefetch_cancelled = 0;  // queued prefetches the new prediction dropped (stale)
  uint32_t prefetch_arrived = 0;    // prefetched chunks that reached the CPU cache during the frame
  uint32_t prefetch_dropped = 0;    //   ... that found no room nothing in use holds (never evicts those)
  uint32_t cold_rounds = 0;         // rounds decided on the CPU: no chunk of the view was resident
  int iterations = 0;               // visibility / relevance / stream rounds
  uint32_t queries = 0;             // occlusion queries issued
  uint32_t objects_moved = 0;       // objects not in their rest pose
  double wait_ms = 0.0, visibility_ms = 0.0, relevance_ms = 0.0, upload_ms = 0.0, dynamics_ms = 0.0;
  double truth_build_ms = 0.0;      // groundtruth: Embree full build in this frame, 0 if reused
  double truth_refit_ms = 0.0;      //   Embree update of the moved/deformed meshes (refit) + commit, 0 if none
  double truth_decode_ms = 0.0;     //   of which decoding chunks that were not in the CPU cache
  std::vector<uint32_t> relevant_chunks;  // sorted chunk indices (tests, debugging)
};

struct RenderResult {
  int width = 0, height = 0;
  std::vector<float> distance;      // row 0 = top; metres; +inf clear; NaN no surface
  std::vector<uint32_t> nearest_id; // row 0 = top; 0 = none
  std::vector<uint32_t> visible_id; // row 0 = top; A(x), 0 = no surface
  std::vector<float> depth;         // row 0 = top; linear view depth of p(x), metres; +inf no surface
  std::vector<glm::vec3> witness;   // row 0 = top; world point on n(x) at distance d(x); NaN where d is not
                                    // finite (RenderRequest::witness only)
  // How far above the truth d(x) may be (docs/architecture.md §10): for
  // exact-image and grid 2 pixel footprints at the witness depth, bounded by
  // z(x) + d(x), where the nearest point lies in the view; 0 for groundtruth;
  // not stated (NaN per pixel, -1 for the image) for the sampling, directed
  // and X-ray kernels. Never below the truth beyond float rounding.
  std::vector<float> error_bound;   // row 0 = top; NaN where d is not finite or no bound is stated
  float error_bound_m = -1.0f;      // the largest over the finite pixels; -1 = not stated
  std::vector<uint8_t> color;       // RGBA8, row 0 = top, width x color_height (legend below the image)
  int color_height = 0;
  std::string stats_json;           // docs/architecture.md §9 stats.json
  bool complete = true;             // == vgr.complete: false only for progressive/deadline/budget frames
  FrameStats vgr;
};

struct SceneRendererOptions {
  uint64_t gpu_budget_bytes = 2048ull << 20;   // uploaded chunk meshes (+ deformables), bytes
  uint64_t cache_budget_bytes = 1024ull << 20; // decoded chunks kept on the CPU, bytes
  unsigned decode_workers = 0;                 // 0 = hardware threads
  ChunkStreamer::Loader loader;                // default Package::load_chunk; tests inject slow loaders
  bool prefetch = true;                        // request chunks along the camera motion after a frame
  // The ray-cast capture's per-chunk Embree BVHs (object space, LRU) and the
  // out-of-core point queries' (they share them), bytes.
  uint64_t ray_bvh_budget_bytes = 1024ull << 20;
  // Largest SSBO of the raster A-buffer (ssdf::ABufferOptions::max_binding_bytes);
  // 0 = the driver's limit. Tests lower it to reach the triangle table's limit.
  long long max_binding_bytes = 0;
};

class SceneRenderer {
 public:
  // Opens the scene (motion + deformable files; throws PackageError naming the
  // file) and compiles the GL programs; loads no chunk. progress(resident,
  // total) after every chunk upload.
  SceneRenderer(const Package& package, const ssdf::GlContext& context,
                const std::function<void(uint32_t, uint32_t)>& progress = {});
  SceneRenderer(const Package& package, const ssdf::GlContext& context, SceneRendererOptions options,
                const std::function<void(uint32_t, uint32_t)>& progress = {});
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  // Throws std::invalid_argument for bad parameters, PackageError when a chunk
  // fails to load.
  RenderResult render(const RenderRequest& request);

  // World-space closest points (Embree over the true triangles, exact) in
  // the pose of `time` / `object_transforms`: the same truth a groundtruth
  // render uses, following pose changes by refit. For each point the nearest
  // surface within max_distance, skipping `exclude_object` (0 = none) and, if
  // `environment` is non-empty, every object not in it. Throws
  // std::invalid_argument for an override naming no object. GL thread (the
  // pose is the renderer's, deformable meshes included).
  std::vector<ssdf::PointQueryResult> point_query(std::span<const glm::vec3> points, float max_distance,
                                                  uint32_t exclude_object, std::span<const uint32_t> environment,
                                                  double time, const std::map<uint32_t, glm::mat4>& object_transforms);

  const SceneRendererOptions& options() const;

  // What the budgeted caches hold now (each at most its budget in
  // SceneRendererOptions, beyond it only by what one frame needs at once):
  // uploaded chunk meshes + deformables, decoded chunks on the CPU, the ray
  // capture's and point queries' per-unit BVHs. GL thread.
  struct ResidentBytes {
    uint64_t gpu = 0, chunk_cache = 0, ray_bvh = 0;
  };
  ResidentBytes resident_bytes() const;

  // Drops every resident chunk (CPU cache, GPU set, Embree truth; the
  // deformable meshes stay) and every queued decode: the next frame starts
  // cold while the GL objects stay warm (benchmarks: streaming cost apart
  // from first-use allocations; servers: shedding memory). GL thread.
  void evict_all();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vgr
