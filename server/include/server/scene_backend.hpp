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

struct SceneBackendOptions {
  uint64_t gpu_budget_bytes = 2048ull << 20;   // vgr::SceneRendererOptions
  uint64_t cache_budget_bytes = 1024ull << 20;
  unsigned decode_workers = 0;                 // 0 = hardware threads
  uint64_t clearance_cache_bytes = 256ull << 20;  // vgr::ClearanceOptions::cache_budget_bytes
  std::string capture = "raster";
  uint64_t ray_bvh_budget_bytes = 1024ull << 20;  // vgr::SceneRendererOptions::ray_bvh_budget_bytes  // raster | rays | auto: for requests that name none (ssdfd --capture)
};

// The default camera of a package without cameras/default.json: a
// three-quarter view from above that frames the bounds' sphere at 400x400,
// 60° (docs/architecture.md §7). Degenerate bounds get a 1 m sphere.
protocol::CameraMsg camera_framing(const protocol::Vec3& bounds_min, const protocol::Vec3& bounds_max);

// Opens the package now (throws vgr::PackageError naming the file/field);
// GL and chunk upload happen in start() on the render thread.
std::unique_ptr<RenderBackend> make_scene_backend(const std::filesystem::path& scene_dir,
                                                  const SceneBackendOptions& options = {});

}  // namespace server
