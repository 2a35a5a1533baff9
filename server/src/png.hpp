// PNG encoding to memory for the colour blob (stb_image_write, private to
// server/src).
#pragma once

#include <cstdint>
#include <vector>

namespace server {

// RGBA8, row 0 = top. Throws std::runtime_error if encoding fails.
std::vector<uint8_t> encode_png(const std::vector<uint8_t>& rgba, int width, int height);

}  // namespace server
