// vgr/render_outputs.hpp — the four files of one in-process render
// (docs/architecture.md §9), written through the one render-folder writer of
// vgr::format (vgr/format/render_files.hpp: atomic, stats.json last). The
// client writes the same files from the server's blobs with the same writer.
#pragma once

#include <vgr/scene_renderer.hpp>

#include <filesystem>

namespace vgr {

// Creates DIR if needed. Throws vgr::RenderFilesError naming the file.
void write_render_outputs(const std::filesystem::path& dir, const RenderResult& result);

}  // namespace vgr
