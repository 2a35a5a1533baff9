// vgr/format/npy.hpp — NumPy .npy arrays: the on-disk form of the protocol's
// image blobs, as every render writes them (docs/architecture.md §9): H x W, row 0 = top,
// little-endian, C order, dtype float32 '<f4' (distance) or uint32 '<u4'
// (nearest id). Header-only and dependency-free. Render folders are written
// through vgr::write_render_files (render_files.hpp), which publishes each
// file atomically; write() here writes in place (tests, tools' scratch files).
//
// Format: NPY 1.0 (numpy/lib/format.py): 6-byte magic "\x93NUMPY", version
// 1.0, uint16 LE header length, a Python dict literal padded with spaces so
// that the data starts at a multiple of 64 bytes, ending in '\n'.
//
// Errors: std::runtime_error naming the file and the defect (never an assert:
// the bytes come from a file).
#pragma once

#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

namespace vgr::npy {

static_assert(std::endian::native == std::endian::little, "npy I/O writes host bytes as little-endian");

// Writes count = height*width 4-byte values with the given dtype ("<f4" or
// "<u4"). Throws std::runtime_error naming the file.
inline void write_raw(const std::filesystem::path& path, const char* dtype, const void* data, size_t count,
                      int height, int width) {
  if (height < 0 || width < 0 || count != size_t(height) * size_t(width))
    throw std::runtime_error(path.string() + ": array has " + std::to_string(count) + " values, expected " +
                             std::to_string(height) + "x" + std::to_string(width));
  std::string header = std::string("{'descr': '") + dtype + "', 'fortran_order': False, 'shape': (" +
                       std::to_string(height) + ", " + std::to_string(width) + "), }";
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error(path.string() + ": cannot create");
  const char magic[8] = {'\x93', 'N', 'U', 'M', 'P', 'Y', 1, 0};
  out.write(magic, 8);
  const auto len = static_cast<uint16_t>(header.size());
  const char len_le[2] = {char(len & 0xff), char(len >> 8)};
  out.write(len_le, 2);
  out.write(header.data(), std::streamsize(header.size()));
  out.write(static_cast<const char*>(data), std::streamsize(count * 4));
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

inline void write(const std::filesystem::path& path, const std::vector<float>& data, int height, int width) {
  write_raw(path, "<f4", data.data(), data.size(), height, width);
}
inline void write(const std::filesystem::path& path, const std::vector<uint32_t>& data, int height, int width) {
  write_raw(path, "<u4", data.data(), data.size(), height, width);
}

// A 2-D array as read from disk.
struct Array {
  std::string dtype;             // "<f4" or "<u4"
  int height = 0, width = 0;
  std::vector<uint8_t> bytes;    // height*width*4, C order
  std::vector<float> as_float() const {
    if (dtype != "<f4") throw std::runtime_error("npy: dtype is " + dtype + ", not <f4");
    std::vector<float> v(bytes.size() / 4);
    if (!v.empty()) std::memcpy(v.data(), bytes.data(), bytes.size());
    return v;
  }
  std::vector<uint32_t> as_uint32() const {
    if (dtype != "<u4") throw std::runtime_error("npy: dtype is " + dtype + ", not <u4");
    std::vector<uint32_t> v(bytes.size() / 4);
    if (!v.empty()) std::memcpy(v.data(), bytes.data(), bytes.size());
    return v;
  }
};

// Reads what write() wrote. Throws std::runtime_error naming the file and the
// defect (not an .npy file, truncated header, unsupported dtype/order/shape,
// data size not matching the shape).
inline Array read(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  auto fail = [&](const std::string& why) { throw std::runtime_error(path.string() + ": " + why); };
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0) fail("not an .npy file");
  if (bytes[6] != 1) fail("unsupported .npy version");
  const size_t hlen = uint8_t(bytes[8]) | (size_t(uint8_t(bytes[9])) << 8);
  if (10 + hlen > bytes.size()) fail("truncated header");
  const std::string header = bytes.substr(10, hlen);
  Array a;
  const auto descr = header.find("'descr': '");
  if (descr == std::string::npos) fail("no descr");
  a.dtype = header.substr(descr + 10, 3);
  if (a.dtype != "<f4" && a.dtype != "<u4") fail("unsupported dtype " + a.dtype);
  if (header.find("'fortran_order': False") == std::string::npos) fail("Fortran order not supported");
  const auto shape = header.find("'shape': (");
  if (shape == std::string::npos) fail("no shape");
  if (std::sscanf(header.c_str() + shape + 10, "%d, %d", &a.height, &a.width) != 2 || a.height < 0 || a.width < 0)
    fail("shape is not 2-D");
  const size_t n = size_t(a.height) * size_t(a.width) * 4;
  if (bytes.size() - 10 - hlen != n) fail("data size does not match the shape");
  a.bytes.assign(bytes.begin() + std::ptrdiff_t(10 + hlen), bytes.end());
  return a;
}

}  // namespace vgr::npy
