// PNG to memory with stb_image_write. STB_IMAGE_WRITE_STATIC keeps stb's
// symbols local to this file: ssdf/src/image_io.cpp compiles its own copy.
#include "png.hpp"

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#endif
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <stdexcept>
#include <string>

namespace server {

std::vector<uint8_t> encode_png(const std::vector<uint8_t>& rgba, int width, int height) {
  if (width <= 0 || height <= 0 || rgba.size() != size_t(width) * size_t(height) * 4)
    throw std::runtime_error("encode_png: " + std::to_string(rgba.size()) + " bytes do not make a " +
                             std::to_string(width) + "x" + std::to_string(height) + " RGBA image");
  std::vector<uint8_t> out;
  auto sink = [](void* ctx, void* data, int size) {
    auto* v = static_cast<std::vector<uint8_t>*>(ctx);
    const auto* p = static_cast<const uint8_t*>(data);
    v->insert(v->end(), p, p + size);
  };
  // Colour-mapped distance images are flat regions + a legend: the Sub
  // filter on every row beats stb's per-row trial of all five filters in
  // both time and size (measured on the default factory's 400x456 colour
  // image: 16.7 ms / 113 KB vs 26.7 ms / 115 KB). These globals are local to
  // this file (STB_IMAGE_WRITE_STATIC) and only the render thread encodes.
  stbi_write_force_png_filter = 1;
  if (!stbi_write_png_to_func(sink, &out, width, height, 4, rgba.data(), width * 4) || out.empty())
    throw std::runtime_error("encode_png: stb_image_write failed");
  return out;
}

}  // namespace server
