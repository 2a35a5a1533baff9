// vgr/render_outputs.hpp — the four files of one render (docs/architecture.md §9):
// DIR/distance.npy (float32 H x W, row 0 = top, metres, +inf clear, NaN no
// surface), DIR/nearest_id.npy (uint32), DIR/color.png (with legend),
// DIR/stats.json. The client writes the same files from the wire blobs with
// the same .npy writer (protocol/npy.hpp).
#pragma once

#include <vgr/scene_renderer.hpp>

#include <filesystem>

namespace vgr {

// Creates DIR if needed. Throws std::runtime_error naming the file.
void write_render_outputs(const std::filesystem::path& dir, const RenderResult& result);

}  // namespace vgr
