#include <ssdf/image_io.hpp>

// Static linkage: tinygltf's translation unit (data_tools) has its own copy.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>

#include <cstring>
#include <fstream>
#include <stdexcept>

namespace ssdf {

namespace {

void write_npy_raw(const std::filesystem::path& path, const char* dtype, const void* data, size_t count, int height,
                   int width) {
  if (count != size_t(height) * size_t(width))
    throw std::runtime_error(path.string() + ": array has " + std::to_string(count) + " values, expected " +
                             std::to_string(height) + "x" + std::to_string(width));
  // NPY format 1.0: magic, version, header length (uint16 LE), a Python dict
  // literal padded with spaces to a multiple of 64 bytes, ending in '\n'.
  std::string header = std::string("{'descr': '") + dtype + "', 'fortran_order': False, 'shape': (" +
                       std::to_string(height) + ", " + std::to_string(width) + "), }";
  size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error(path.string() + ": cannot create");
  const char magic[8] = {'\x93', 'N', 'U', 'M', 'P', 'Y', 1, 0};
  out.write(magic, 8);
  uint16_t len = static_cast<uint16_t>(header.size());
  char len_le[2] = {char(len & 0xff), char(len >> 8)};
  out.write(len_le, 2);
  out.write(header.data(), std::streamsize(header.size()));
  out.write(static_cast<const char*>(data), std::streamsize(count * 4));
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

}  // namespace

void write_npy(const std::filesystem::path& path, const std::vector<float>& data, int height, int width) {
  write_npy_raw(path, "<f4", data.data(), data.size(), height, width);
}

void write_npy(const std::filesystem::path& path, const std::vector<uint32_t>& data, int height, int width) {
  write_npy_raw(path, "<u4", data.data(), data.size(), height, width);
}

NpyArray read_npy(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  auto fail = [&](const std::string& why) { throw std::runtime_error(path.string() + ": " + why); };
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0) fail("not an .npy file");
  if (bytes[6] != 1) fail("unsupported .npy version");
  size_t hlen = uint8_t(bytes[8]) | (size_t(uint8_t(bytes[9])) << 8);
  if (10 + hlen > bytes.size()) fail("truncated header");
  std::string header = bytes.substr(10, hlen);
  NpyArray a;
  auto descr = header.find("'descr': '");
  if (descr == std::string::npos) fail("no descr");
  a.dtype = header.substr(descr + 10, 3);
  if (a.dtype != "<f4" && a.dtype != "<u4") fail("unsupported dtype " + a.dtype);
  if (header.find("'fortran_order': False") == std::string::npos) fail("Fortran order not supported");
  auto shape = header.find("'shape': (");
  if (shape == std::string::npos) fail("no shape");
  if (std::sscanf(header.c_str() + shape + 10, "%d, %d", &a.height, &a.width) != 2 || a.height < 0 || a.width < 0)
    fail("shape is not 2-D");
  size_t n = size_t(a.height) * size_t(a.width) * 4;
  if (bytes.size() - 10 - hlen != n) fail("data size does not match the shape");
  a.bytes.assign(bytes.begin() + 10 + hlen, bytes.end());
  return a;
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
