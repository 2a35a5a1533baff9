// server/scene_backend.hpp — the production RenderBackend: a scene package
// rendered by vgr::SceneRenderer on a headless EGL context (ssdf::GlContext),
// both created and used on the server's render thread only.
//
// Point queries are served by ssdf::GroundTruthScene (Embree, the true
// triangles in world space), built lazily on the render thread at the first
// point query.
#pragma once

#include <server/backend.hpp>

#include <filesystem>
#include <memory>

namespace server {

// Opens the package now (throws vgr::PackageError naming the file/field);
// GL and chunk upload happen in start() on the render thread.
std::unique_ptr<RenderBackend> make_scene_backend(const std::filesystem::path& scene_dir);

}  // namespace server
