// vgr/format/png.hpp — PNG encoding of RGBA8 images (stb_image_write, compiled
// once, in vgr/format/src/png.cpp). Used for the colour output of every render:
// ssdfd's colour blob, ssdf-render's color.png, the viewer's screenshots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace vgr {

// Row order of the pixels handed in; the PNG is always row 0 = top.
enum class RowOrder { TopDown, BottomUp /* GL read-backs */ };

// RGBA8, width x height pixels. Throws std::invalid_argument if the buffer
// size does not match, std::runtime_error if encoding fails. Thread-safe.
std::vector<uint8_t> encode_png(std::span<const uint8_t> rgba, int width, int height,
                                RowOrder order = RowOrder::TopDown);

// A PNG back to RGBA8, row 0 = top (snapshots drawn on after the server
// encoded them). Throws std::runtime_error with the decoder's reason.
std::vector<uint8_t> decode_png(std::span<const uint8_t> png, int& width, int& height);
// encode_png, then published atomically at PATH (write_file_atomic). Throws
// as encode_png, or vgr::RenderFilesError naming the file.
void write_png(const std::filesystem::path& path, std::span<const uint8_t> rgba, int width, int height,
               RowOrder order = RowOrder::TopDown);

}  // namespace vgr
