// import_internal.hpp — what the format parsers of `ssdf-data import` share
// (not installed; the tests and tests/fuzz/fuzz_import.cpp include it by
// relative path to drive the parsers without writing packages).
//
// [SECTION] index
//   ParsedMesh, ImportSink   what a parser hands over, one object at a time
//   parse_*                  one function per format (import_gltf.cpp, ...)
//   helpers                  errors, numbers, triangulation, throttled progress
//
// Contract of every parse_* function: it reads `bytes` (the whole file, named
// `file` in messages), validates everything it hands over (indices in range,
// coordinates finite) and calls sink.add_object() once per object, in the
// order the ids are to be given. Any defect throws ImportError whose message
// starts with `file` and names the defect. Counts stored in headers are
// checked against the bytes actually present before anything is allocated
// from them, so a header claiming 2^31 vertices costs nothing.
#pragma once

#include <data_tools/import.hpp>

#include <nlohmann/json_fwd.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace data_tools::import_detail {

// One object's triangles in world space (metres, +Y up); indices < vertices.
struct ParsedMesh {
  std::vector<float> positions;   // xyz per vertex
  std::vector<uint32_t> indices;  // 3 per triangle
  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
};

struct ImportSink {
  // Called once per object; the mesh may be moved from.
  std::function<void(const std::string& name, ParsedMesh& mesh)> add_object;
  // CAD parsers give ids in source order but tessellate in another (a STEP
  // part once for all its instances): declare_object() returns a handle
  // (ids follow the declaration order), add_mesh() adds triangles to it,
  // any number of times. Declared objects that got no triangles are
  // dropped at the end (PackageWriter::drop_empty_objects).
  std::function<uint32_t(const std::string& name, const vgr::ObjectSource& source)> declare_object;
  std::function<void(uint32_t handle, ParsedMesh& mesh)> add_mesh;
  // Called once all objects are declared, with how many there are (the
  // STEP reader's stream sends its header then); may be empty.
  std::function<void(uint64_t objects)> begin_objects;
  // Package-level source facts (the first file that sets them wins).
  std::function<void(const std::string& format, const std::string& units, vgr::UpAxisConversion up,
                     float tessellation_error_m)>
      set_source_model;
  const ImportOptions* options = nullptr;  // never null inside import_files()
  uint64_t source_faces = 0;               // STEP faces / IFC products read
  uint64_t helper_peak_rss_bytes = 0;      // IFC helper process
  std::function<void(const std::string&)> progress;  // may be empty
  uint64_t skipped_primitives = 0;  // points/lines (glTF modes 0-3, OBJ l/p)
  std::vector<std::string> notes;   // one line each, for the report
};

// Format parsers. `file` is the name used in messages (the path as given);
// `path` is where relative references (glTF buffers) are resolved.
void parse_gltf(const std::string& file, const std::filesystem::path& path, std::span<const uint8_t> bytes,
                ImportSink& sink);
void parse_obj(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink);
void parse_ply(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink);
void parse_stl(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink);

// CAD parsers read the file themselves (OCCT, the IFC helper), never into
// memory as a whole.
void parse_step(const std::string& file, const std::filesystem::path& path, ImportSink& sink);
void parse_ifc(const std::string& file, const std::filesystem::path& path, ImportSink& sink);

// The CAD record stream (import_cad_stream.cpp; the records are documented
// in data_tools/python/ifc_export.py): how the IFC helper and the forked
// STEP reader hand objects over. `read(buf, n)` returns the bytes it put in
// buf, 0 at the end. Every length, count and index is checked before use; a
// defect throws ImportError naming `file`. Calls sink.set_source_model()
// at the end. Returns the number of objects added. The fuzzer drives it
// directly.
using ReadFn = std::function<size_t(uint8_t* buf, size_t n)>;
uint64_t parse_cad_stream(const std::string& file, const ReadFn& read, ImportSink& sink);

// The writing side, for a reader process: buffered records on a file
// descriptor; a vanished reader (EPIPE) makes further records no-ops.
class CadStreamWriter {
 public:
  explicit CadStreamWriter(int fd);
  ~CadStreamWriter();
  CadStreamWriter(const CadStreamWriter&) = delete;
  CadStreamWriter& operator=(const CadStreamWriter&) = delete;
  void record(const nlohmann::json& header, std::span<const float> positions = {},
              std::span<const uint32_t> indices = {});
  void flush();

 private:
  void write_bytes(const void* data, size_t n);
  int fd_;
  bool ok_ = true;
  std::vector<uint8_t> buffer_;
};

// The angular deflection that goes with a chordal one for CAD tessellation
// (STEP and IFC alike): it follows the square root of the error, as the
// chord angle of a circle of fixed radius does for a fixed sag
// (s = r (1 - cos(a/2)) ~ r a^2 / 8): OCCT's default 0.5 rad at 0.1 mm, at
// least 0.1 rad, at most 0.5 rad.
inline double cad_angular_deflection(double max_error_m) {
  return std::clamp(0.5 * std::sqrt(max_error_m / 1e-4), 0.1, 0.5);
}

// ISO 10303-21 (the STEP physical file; IFC uses it too): what the header
// says, read from the first 64 KiB and the last bytes without a full parse.
// Throws ImportError naming the file for a file that is not one (no
// "ISO-10303-21;" start), is truncated (no "END-ISO-10303-21;" at the end)
// or has no FILE_SCHEMA.
struct P21Header {
  std::string schema;       // first FILE_SCHEMA entry, upper case ("AUTOMOTIVE_DESIGN", "IFC4")
  std::string description;  // FILE_DESCRIPTION's first string, for messages
};
P21Header read_p21_header(const std::string& file, const std::filesystem::path& path);

// (x, y, z) -> (x, z, -y): a +Z-up source turned +Y up (rotation -90 deg
// about +X; right-handed stays right-handed).
inline void z_up_to_y_up(std::vector<float>& positions) {
  for (size_t i = 0; i + 2 < positions.size(); i += 3) {
    const float y = positions[i + 1];
    positions[i + 1] = positions[i + 2];
    positions[i + 2] = -y;
  }
}

// A one-line progress bar: "file: [#####.....]  50% parts 5/10, 1.2 M triangles".
std::string progress_bar(const std::string& file, uint64_t done, uint64_t total, const std::string& what,
                         uint64_t triangles);

// This process's peak resident set in bytes (getrusage).
uint64_t peak_rss_bytes();

enum class Format { Gltf, Obj, Ply, Stl, Step, Ifc, Unknown };
Format format_from_extension(const std::filesystem::path& path);
// Parses one file of the given format (reads it from disk).
void parse_file(const std::filesystem::path& path, Format format, ImportSink& sink);

// ---- helpers --------------------------------------------------------------

[[noreturn]] inline void fail(const std::string& file, const std::string& what) {
  throw ImportError(file + ": " + what);
}

// Reads a whole input file; ImportError if it cannot be opened or read.
std::vector<uint8_t> read_input(const std::filesystem::path& path);

// Parses a whole token as a number: optional sign, digits, '.', exponent,
// or inf/nan (which the callers then reject as non-finite with a position).
// No trailing characters allowed.
inline bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}
inline bool parse_int64(std::string_view s, int64_t& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

// Token for messages: at most 32 printable characters.
std::string quote_token(std::string_view token);

// Fan triangulation of a convex (or star-shaped around its first vertex)
// polygon: (v0, v_i, v_i+1). Concave polygons get overlapping triangles;
// OBJ and PLY exporters overwhelmingly write convex faces, and a distance
// field only needs the surface covered.
inline void fan_triangulate(std::span<const uint32_t> polygon, std::vector<uint32_t>& out) {
  for (size_t i = 1; i + 1 < polygon.size(); ++i) out.insert(out.end(), {polygon[0], polygon[i], polygon[i + 1]});
}

// Merges bit-identical vertices (after -0 == +0). STL stores a triangle
// soup; shared vertices let Draco's connectivity coder work (and the chunk
// is smaller).
void weld_identical_vertices(ParsedMesh& mesh);

// Throttled progress: at most one line per interval plus the final one.
class ProgressThrottle {
 public:
  explicit ProgressThrottle(const ImportSink& sink, std::chrono::milliseconds interval = std::chrono::milliseconds(100))
      : sink_(sink), interval_(interval) {}
  void operator()(const std::string& line, bool force = false) {
    if (!sink_.progress) return;
    auto now = std::chrono::steady_clock::now();
    if (!force && started_ && now - last_ < interval_) return;
    started_ = true;
    last_ = now;
    sink_.progress(line);
  }
  // Cheap check so callers can skip building the string.
  bool due() const {
    return sink_.progress && (!started_ || std::chrono::steady_clock::now() - last_ >= interval_);
  }

 private:
  const ImportSink& sink_;
  std::chrono::milliseconds interval_;
  std::chrono::steady_clock::time_point last_{};
  bool started_ = false;
};

}  // namespace data_tools::import_detail
