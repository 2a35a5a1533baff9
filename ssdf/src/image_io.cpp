#include <ssdf/image_io.hpp>

#include <common/npy.hpp>

// Static linkage: tinygltf's translation unit (data_tools) has its own copy.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>

#include <cstring>
#include <fstream>
#include <stdexcept>

namespace ssdf {

// The .npy reader/writer is shared with client/ (which may not link ssdf):
// common/npy.hpp.
void write_npy(const std::filesystem::path& path, const std::vector<float>& data, int height, int width) {
  common::npy::write(path, data, height, width);
}

void write_npy(const std::filesystem::path& path, const std::vector<uint32_t>& data, int height, int width) {
  common::npy::write(path, data, height, width);
}

NpyArray read_npy(const std::filesystem::path& path) {
  common::npy::Array a = common::npy::read(path);
  NpyArray r;
  r.dtype = std::move(a.dtype);
  r.height = a.height;
  r.width = a.width;
  r.bytes = std::move(a.bytes);
  return r;
}

std::vector<float> NpyArray::as_float() const {
  if (dtype != "<f4") throw std::runtime_error("npy: dtype is " + dtype + ", not <f4");
  std::vector<float> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), bytes.size());
  return v;
}

std::vector<uint32_t> NpyArray::as_uint32() const {
  if (dtype != "<u4") throw std::runtime_error("npy: dtype is " + dtype + ", not <u4");
  std::vector<uint32_t> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), bytes.size());
  return v;
}

void write_png(const std::filesystem::path& path, const std::vector<uint8_t>& rgba, int width, int height) {
  if (rgba.size() != size_t(width) * height * 4)
    throw std::runtime_error(path.string() + ": image buffer size does not match " + std::to_string(width) + "x" +
                             std::to_string(height));
  if (!stbi_write_png(path.c_str(), width, height, 4, rgba.data(), width * 4))
    throw std::runtime_error(path.string() + ": PNG write failed");
}

}  // namespace ssdf
