#include <ssdf/image_io.hpp>

// Static linkage: tinygltf's translation unit (data_tools) has its own copy.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>

#include <cstring>
#include <fstream>
#include <stdexcept>

namespace ssdf {

void write_png(const std::filesystem::path& path, const std::vector<uint8_t>& rgba, int width, int height) {
  if (rgba.size() != size_t(width) * height * 4)
    throw std::runtime_error(path.string() + ": image buffer size does not match " + std::to_string(width) + "x" +
                             std::to_string(height));
  if (!stbi_write_png(path.c_str(), width, height, 4, rgba.data(), width * 4))
    throw std::runtime_error(path.string() + ": PNG write failed");
}

}  // namespace ssdf
