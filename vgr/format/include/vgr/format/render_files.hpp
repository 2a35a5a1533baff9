// vgr/format/render_files.hpp — the render output folder (docs/architecture.md §9),
// written by one writer for every producer: ssdf-render (in-process), ssdfd's
// tools and the client (from the server's blobs).
//
//   DIR/distance.npy    float32 H x W, metres, row 0 = top, +inf clear, NaN no surface
//   DIR/nearest_id.npy  uint32 H x W, 0 = none
//   DIR/color.png       the colour map with its legend (PNG bytes as given)
//   DIR/stats.json      the frame's statistics, written last
//
// Atomicity: every file is written to DIR/<name>.part and renamed over the
// final name, stats.json last, so a reader never sees a torn file and a folder
// whose stats.json parses holds a whole frame (render_files_complete; the
// flythrough's --resume relies on it).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vgr {

// The files of one frame; spans are borrowed for the duration of the call.
struct RenderFiles {
  int width = 0, height = 0;            // of distance and nearest_id (pixels)
  std::span<const float> distance;      // width * height values, or empty (written as 0 x 0)
  std::span<const uint32_t> nearest_id; // width * height values, or empty (written as 0 x 0)
  std::span<const uint8_t> color_png;   // encoded PNG (vgr::encode_png)
  std::string_view stats_json;          // one JSON document (a newline is appended)
};

// An output file could not be written; the message names the file and the
// reason ("No space left on device"). No .part file is left, nor any file the
// failed write_render_files call had published, nor an older stats.json: the
// folder then holds no whole frame.
class RenderFilesError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Creates DIR if needed and publishes the four files as above. Throws
// std::invalid_argument on a size mismatch (nothing written), RenderFilesError
// on an I/O failure.
void write_render_files(const std::filesystem::path& dir, const RenderFiles& files);

// True if DIR holds a whole frame written by write_render_files (all four
// files present, stats.json parses).
bool render_files_complete(const std::filesystem::path& dir);

// Writes BYTES to PATH.part and renames it over PATH (the building block of
// write_render_files; also used for the clearance report next to it).
void write_file_atomic(const std::filesystem::path& path, std::span<const uint8_t> bytes);
inline void write_file_atomic(const std::filesystem::path& path, std::string_view text) {
  write_file_atomic(path, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
}

}  // namespace vgr
