#include <vgr/format/npy.hpp>
#include <vgr/format/render_files.hpp>

#include <nlohmann/json.hpp>

#include <fstream>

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

void write_bytes(const fs::path& path, std::span<const uint8_t> bytes) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw RenderFilesError(path.string() + ": cannot create");
  out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  if (!out) throw RenderFilesError(path.string() + ": write failed");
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
  // A plane that was not asked for is written as a 0 x 0 array, so the folder
  // always has all four files.
  auto write_plane = [&](const char* name, const char* dtype, const void* data, size_t count) {
    const int h = count ? f.height : 0, w = count ? f.width : 0;
    publish(dir / name, [&](const fs::path& p) { npy::write_raw(p, dtype, data, count, h, w); });
  };
  write_plane("distance.npy", "<f4", f.distance.data(), f.distance.size());
  write_plane("nearest_id.npy", "<u4", f.nearest_id.data(), f.nearest_id.size());
  publish(dir / "color.png", [&](const fs::path& p) { write_bytes(p, f.color_png); });
  // Last: its presence marks the frame as whole (render_files_complete).
  std::string stats(f.stats_json);
  stats += '\n';
  publish(dir / "stats.json", [&](const fs::path& p) {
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
