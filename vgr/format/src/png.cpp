// PNG to memory with stb_image_write and back with stb_image: the project's
// one copy of each (STB_*_STATIC keeps their symbols local to this file, so
// other libraries' stb copies, e.g. inside tinygltf, cannot clash).
#include <vgr/format/png.hpp>
#include <vgr/format/render_files.hpp>

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#endif
#include <stb/stb_image_write.h>
#define STBI_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <mutex>
#include <stdexcept>
#include <string>

namespace vgr {

std::vector<uint8_t> encode_png(std::span<const uint8_t> rgba, int width, int height, RowOrder order) {
  if (width <= 0 || height <= 0 || rgba.size() != size_t(width) * size_t(height) * 4)
    throw std::invalid_argument("encode_png: " + std::to_string(rgba.size()) + " bytes do not make a " +
                                std::to_string(width) + "x" + std::to_string(height) + " RGBA image");
  // Colour-mapped distance images are flat regions + a legend: the Sub
  // filter on every row beats stb's per-row trial of all five filters in
  // both time and size (measured on the default factory's 400x456 colour
  // image: 16.7 ms / 113 KB vs 26.7 ms / 115 KB). stb keeps the choice in a
  // global of this file: set once, before any encode, so concurrent encodes
  // only read it.
  static std::once_flag filter_once;
  std::call_once(filter_once, [] { stbi_write_force_png_filter = 1; });
  std::vector<uint8_t> out;
  auto sink = [](void* ctx, void* data, int size) {
    auto* v = static_cast<std::vector<uint8_t>*>(ctx);
    const auto* p = static_cast<const uint8_t*>(data);
    v->insert(v->end(), p, p + size);
  };
  // Bottom-up input: start at the last row and step back (stb takes a negative stride).
  const uint8_t* first = order == RowOrder::TopDown ? rgba.data() : rgba.data() + size_t(height - 1) * size_t(width) * 4;
  const int stride = order == RowOrder::TopDown ? width * 4 : -width * 4;
  if (!stbi_write_png_to_func(sink, &out, width, height, 4, first, stride) || out.empty())
    throw std::runtime_error("encode_png: stb_image_write failed");
  return out;
}

std::vector<uint8_t> decode_png(std::span<const uint8_t> png, int& width, int& height) {
  if (png.size() > size_t(1) << 30) throw std::runtime_error("decode_png: input over 1 GiB");
  int w = 0, h = 0, channels = 0;
  stbi_uc* px = stbi_load_from_memory(png.data(), int(png.size()), &w, &h, &channels, 4);
  if (!px) throw std::runtime_error(std::string("decode_png: ") + stbi_failure_reason());
  std::vector<uint8_t> out(px, px + size_t(w) * size_t(h) * 4);
  stbi_image_free(px);
  width = w;
  height = h;
  return out;
}

void write_png(const std::filesystem::path& path, std::span<const uint8_t> rgba, int width, int height,
               RowOrder order) {
  write_file_atomic(path, encode_png(rgba, width, height, order));
}

}  // namespace vgr
