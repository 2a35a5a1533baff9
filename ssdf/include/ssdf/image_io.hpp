// ssdf/image_io.hpp — the files a render writes (DESIGN §9): NumPy .npy
// arrays (H x W, row 0 = top, little-endian, C order) and PNG images.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace ssdf {

// Writes an H x W array; throws std::runtime_error naming the file.
void write_npy(const std::filesystem::path& path, const std::vector<float>& data, int height, int width);
void write_npy(const std::filesystem::path& path, const std::vector<uint32_t>& data, int height, int width);

// Reads what write_npy wrote (float32 '<f4' or uint32 '<u4', 2-D, C order).
// Throws std::runtime_error naming the file and the defect.
struct NpyArray {
  std::string dtype;             // "<f4" or "<u4"
  int height = 0, width = 0;
  std::vector<uint8_t> bytes;    // height*width*4
  std::vector<float> as_float() const;
  std::vector<uint32_t> as_uint32() const;
};
NpyArray read_npy(const std::filesystem::path& path);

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
