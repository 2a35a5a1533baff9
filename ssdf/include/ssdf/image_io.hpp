// ssdf/image_io.hpp — PNG output and row-order helpers for rendered images.
// The .npy arrays of docs/architecture.md §9 are written by vgr::write_render_outputs with
// protocol/npy.hpp (shared with the client; ssdf/ never includes protocol/).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace ssdf {

// RGBA8, row 0 = top.
void write_png(const std::filesystem::path& path, const std::vector<uint8_t>& rgba, int width, int height);

// GL row order (row 0 = bottom) -> image row order (row 0 = top), in place.
template <class T>
void flip_rows(std::vector<T>& data, int width, int height, int channels = 1) {
  const size_t row = size_t(width) * channels;
  for (int y = 0; y < height / 2; ++y)
    for (size_t k = 0; k < row; ++k) std::swap(data[y * row + k], data[(height - 1 - y) * row + k]);
}

}  // namespace ssdf
