#include <vgr/format/npy.hpp>
#include <vgr/format/render_files.hpp>

#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

namespace vgr {

namespace fs = std::filesystem;

namespace {

// Runs WRITE on PATH.part, then renames it over PATH; removes the partial
// file if anything fails.
template <class Write>
void publish(const fs::path& path, Write&& write) {
  const fs::path tmp = path.string() + ".part";
  try {
    write(tmp);
  } catch (const std::exception& e) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw RenderFilesError(e.what());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw RenderFilesError(path.string() + ": rename failed: " + ec.message());
  }
}

// POSIX calls rather than a stream: a full disk must fail here, with its
// reason, and not in a buffered stream's silent flush at destruction (which
// would publish a truncated file).
void write_bytes(const fs::path& path, std::span<const uint8_t> bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw RenderFilesError(path.string() + ": cannot create: " + std::strerror(errno));
  size_t at = 0;
  while (at < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + at, bytes.size() - at);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      throw RenderFilesError(path.string() + ": write failed: " + std::strerror(err));
    }
    at += size_t(n);
  }
  if (::close(fd) != 0) throw RenderFilesError(path.string() + ": write failed: " + std::strerror(errno));
}

// The .npy file of npy::write_raw, in memory (so that write_bytes reports a
// full disk).
std::vector<uint8_t> npy_bytes(const char* dtype, const void* data, size_t count, int height, int width) {
  std::string header = std::string("{'descr': '") + dtype + "', 'fortran_order': False, 'shape': (" +
                       std::to_string(height) + ", " + std::to_string(width) + "), }";
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  const auto len = static_cast<uint16_t>(header.size());
  out.push_back(uint8_t(len & 0xff));
  out.push_back(uint8_t(len >> 8));
  out.insert(out.end(), header.begin(), header.end());
  if (count) {
    const auto* bytes = static_cast<const uint8_t*>(data);
    out.insert(out.end(), bytes, bytes + count * 4);
  }
  return out;
}

}  // namespace

void write_file_atomic(const fs::path& path, std::span<const uint8_t> bytes) {
  publish(path, [&](const fs::path& p) { write_bytes(p, bytes); });
}

void write_render_files(const fs::path& dir, const RenderFiles& f) {
  const size_t n = size_t(f.width > 0 ? f.width : 0) * size_t(f.height > 0 ? f.height : 0);
  auto plane_ok = [n](size_t size) { return size == n || size == 0; };
  if (!plane_ok(f.distance.size()) || !plane_ok(f.nearest_id.size()))
    throw std::invalid_argument("write_render_files: " + std::to_string(f.distance.size()) + " distances / " +
                                std::to_string(f.nearest_id.size()) + " ids for a " + std::to_string(f.width) +
                                "x" + std::to_string(f.height) + " image");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw RenderFilesError(dir.string() + ": cannot create directory: " + ec.message());
  // While the files are replaced the folder holds no whole frame: an older
  // stats.json goes first (else new planes beside an old stats.json would
  // pass for a whole frame), and a failure (a full disk) takes back what this
  // call published, so no partial frame is left.
  fs::remove(dir / "stats.json", ec);
  std::vector<fs::path> published;
  auto put = [&](const fs::path& path, auto&& write) {
    try {
      publish(path, write);
    } catch (...) {
      std::error_code ignored;
      for (const fs::path& p : published) fs::remove(p, ignored);
      throw;
    }
    published.push_back(path);
  };
  // A plane that was not asked for is written as a 0 x 0 array, so the folder
  // always has all four files.
  auto write_plane = [&](const char* name, const char* dtype, const void* data, size_t count) {
    const int h = count ? f.height : 0, w = count ? f.width : 0;
    put(dir / name, [&](const fs::path& p) { write_bytes(p, npy_bytes(dtype, data, count, h, w)); });
  };
  write_plane("distance.npy", "<f4", f.distance.data(), f.distance.size());
  write_plane("nearest_id.npy", "<u4", f.nearest_id.data(), f.nearest_id.size());
  put(dir / "color.png", [&](const fs::path& p) { write_bytes(p, f.color_png); });
  // Last: its presence marks the frame as whole (render_files_complete).
  std::string stats(f.stats_json);
  stats += '\n';
  put(dir / "stats.json", [&](const fs::path& p) {
    write_bytes(p, std::span(reinterpret_cast<const uint8_t*>(stats.data()), stats.size()));
  });
}

bool render_files_complete(const fs::path& dir) {
  for (const char* f : {"distance.npy", "nearest_id.npy", "color.png", "stats.json"})
    if (!fs::is_regular_file(dir / f)) return false;
  std::ifstream in(dir / "stats.json");
  return nlohmann::json::accept(in);
}

}  // namespace vgr
