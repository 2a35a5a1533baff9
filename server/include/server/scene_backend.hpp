// server/scene_backend.hpp — the production RenderBackend: a scene package
// rendered by vgr::SceneRenderer on a headless EGL context (ssdf::GlContext),
// both created and used on the server's render thread only.
//
// Scene state: a session's animation time and object transforms become the
// RenderRequest's time / object_transforms (vgr poses dynamic objects, animates
// deformables and culls moved objects by their current bounds).
//
// Point queries are served by the renderer's Embree ground truth
// (vgr::SceneRenderer::point_query: the true triangles in world space, in the
// session's pose — the same transforms and deformed meshes the renderer
// draws), built on the render thread at the first query and refit when the
// pose changes.
#pragma once

#include <server/backend.hpp>

#include <filesystem>
#include <memory>
#include <string>

namespace server {

// The budgets' defaults here are those of a 16 GiB machine (tests use
// them); ssdfd starts from machine_scene_backend_options(), the same shares
// of this machine's memory (vgr/memory_budget.hpp).
struct SceneBackendOptions {
  uint64_t gpu_budget_bytes = 2048ull << 20;   // vgr::SceneRendererOptions
  uint64_t cache_budget_bytes = 1024ull << 20;
  unsigned decode_workers = 0;                 // 0 = hardware threads
  uint64_t clearance_cache_bytes = 256ull << 20;  // vgr::ClearanceOptions::cache_budget_bytes
  std::string capture = "raster";              // raster | rays | auto: for requests that name none (ssdfd --capture)
  uint64_t ray_bvh_budget_bytes = 1024ull << 20;  // vgr::SceneRendererOptions::ray_bvh_budget_bytes
  // Where each budget came from (Stats): a flag, or the share of what memory.
  std::string gpu_budget_source = "built-in default", cache_budget_source = "built-in default",
              clearance_cache_source = "built-in default", ray_bvh_budget_source = "built-in default";
  uint64_t memory_limit_bytes = 0;             // what the shares are of; 0 unknown
  std::string memory_limit_source;
  // start(): replace gpu_budget_bytes by vgr::default_gpu_budget of the
  // memory the GL driver reports (known only once the context exists).
  bool derive_gpu_budget = false;
};

// The budgets of vgr::default_budgets(vgr::probe_memory_limit()), with
// derive_gpu_budget set (the GPU value is then the fallback for a driver
// that reports no memory: a share of system memory).
SceneBackendOptions machine_scene_backend_options();

// The default camera of a package without cameras/default.json: a
// three-quarter view from above that frames the bounds' sphere at 400x400,
// 60° (docs/architecture.md §7). Degenerate bounds get a 1 m sphere.
protocol::CameraMsg camera_framing(const protocol::Vec3& bounds_min, const protocol::Vec3& bounds_max);

// Opens the package now (throws vgr::PackageError naming the file/field);
// GL and chunk upload happen in start() on the render thread.
std::unique_ptr<RenderBackend> make_scene_backend(const std::filesystem::path& scene_dir,
                                                  const SceneBackendOptions& options = {});

}  // namespace server
