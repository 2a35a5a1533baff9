// ssdf/row_order.hpp — GL read-backs come bottom row first; every image the
// project hands on (files, protocol blobs) is row 0 = top.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <utility>
#include <vector>

namespace ssdf {

// GL row order (row 0 = bottom) <-> image row order (row 0 = top), in place:
// reverses the order of the HEIGHT rows of WIDTH * CHANNELS elements each.
template <class T>
void flip_rows(std::vector<T>& data, int width, int height, int channels = 1) {
  const size_t row = size_t(width) * size_t(channels);
  if (width < 0 || height < 0 || data.size() != row * size_t(height))
    throw std::invalid_argument("flip_rows: image size does not match width * height * channels");
  for (int y = 0; y < height / 2; ++y)
    std::swap_ranges(data.begin() + std::ptrdiff_t(size_t(y) * row), data.begin() + std::ptrdiff_t(size_t(y + 1) * row),
                     data.begin() + std::ptrdiff_t(size_t(height - 1 - y) * row));
}

}  // namespace ssdf
