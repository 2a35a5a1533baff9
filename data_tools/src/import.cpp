// `ssdf-data import`: dispatch by format, hand every parsed object to the
// package writer, report (docs/architecture.md §6, §9). The parsers live in
// import_{gltf,obj,ply,stl}.cpp; tinygltf's implementation in import_tinygltf.cpp.
#include "import_internal.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <unordered_map>

#include <sys/resource.h>

namespace data_tools {

namespace fs = std::filesystem;

namespace import_detail {

namespace {
constexpr const char* kExtensions = ".gltf .glb .obj .ply .stl .step .stp .ifc";
}

std::vector<uint8_t> read_input(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail(path.string(), "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path.string(), std::string("cannot open: ") + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) fail(path.string(), "cannot determine the file size");
  in.seekg(0, std::ios::beg);
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    fail(path.string(), "read failed after " + std::to_string(in.gcount()) + " of " + std::to_string(size) + " bytes");
  return bytes;
}

std::string quote_token(std::string_view token) {
  std::string s = "'";
  for (size_t i = 0; i < token.size() && i < 32; ++i) {
    unsigned char c = static_cast<unsigned char>(token[i]);
    s += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (token.size() > 32) s += "...";
  return s + "'";
}

void weld_identical_vertices(ParsedMesh& mesh) {
  struct Key {
    float x, y, z;
    bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  struct Hash {
    size_t operator()(const Key& k) const {
      uint32_t b[3];
      std::memcpy(b, &k, sizeof b);
      uint64_t h = 1469598103934665603ull;
      for (uint32_t v : b) h = (h ^ v) * 1099511628211ull;
      return static_cast<size_t>(h ^ (h >> 29));
    }
  };
  const size_t nv = mesh.vertex_count();
  std::unordered_map<Key, uint32_t, Hash> index;
  index.reserve(nv / 4 + 16);
  std::vector<uint32_t> remap(nv);
  std::vector<float> out;
  out.reserve(mesh.positions.size() / 4 + 3);
  for (size_t v = 0; v < nv; ++v) {
    // +0.0f turns -0 into +0 so the two compare and hash alike.
    Key k{mesh.positions[3 * v] + 0.0f, mesh.positions[3 * v + 1] + 0.0f, mesh.positions[3 * v + 2] + 0.0f};
    auto [it, inserted] = index.try_emplace(k, static_cast<uint32_t>(out.size() / 3));
    if (inserted) out.insert(out.end(), {k.x, k.y, k.z});
    remap[v] = it->second;
  }
  for (uint32_t& i : mesh.indices) i = remap[i];
  mesh.positions = std::move(out);
}

Format format_from_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == ".gltf" || ext == ".glb") return Format::Gltf;
  if (ext == ".obj") return Format::Obj;
  if (ext == ".ply") return Format::Ply;
  if (ext == ".stl") return Format::Stl;
  if (ext == ".step" || ext == ".stp") return Format::Step;
  if (ext == ".ifc") return Format::Ifc;
  return Format::Unknown;
}

std::string progress_bar(const std::string& file, uint64_t done, uint64_t total, const std::string& what,
                         uint64_t triangles) {
  constexpr int kWidth = 24;
  const double f = total ? std::min(1.0, double(done) / double(total)) : 0.0;
  const int filled = int(f * kWidth + 0.5);
  char tail[160];
  std::snprintf(tail, sizeof tail, "] %3d%% %s %llu/%llu, %.2f M triangles", int(f * 100 + 0.5), what.c_str(),
                (unsigned long long)done, (unsigned long long)total, double(triangles) / 1e6);
  return file + ": [" + std::string(size_t(filled), '#') + std::string(size_t(kWidth - filled), '.') + tail;
}

uint64_t peak_rss_bytes() {
  struct rusage u {};
  if (::getrusage(RUSAGE_SELF, &u) != 0) return 0;
  return uint64_t(u.ru_maxrss) * 1024;  // kilobytes on Linux
}

void parse_file(const fs::path& path, Format format, ImportSink& sink) {
  const std::string file = path.string();
  // CAD files are read by their libraries, from the path (never whole into memory here).
  if (format == Format::Step) return parse_step(file, path, sink);
  if (format == Format::Ifc) return parse_ifc(file, path, sink);
  const std::vector<uint8_t> bytes = read_input(path);
  const std::string stem = path.stem().string().empty() ? std::string("object") : path.stem().string();
  switch (format) {
    case Format::Gltf: parse_gltf(file, path, bytes, sink); break;
    case Format::Obj: parse_obj(file, stem, bytes, sink); break;
    case Format::Ply: parse_ply(file, stem, bytes, sink); break;
    case Format::Stl: parse_stl(file, stem, bytes, sink); break;
    case Format::Step:
    case Format::Ifc: break;  // handled above
    case Format::Unknown: fail(file, "unsupported file type (expected " + std::string(kExtensions) + ")");
  }
}

}  // namespace import_detail

ImportReport import_files(const std::vector<fs::path>& inputs, const fs::path& out, const ImportOptions& options,
                          const std::function<void(const std::string&)>& progress) {
  using namespace import_detail;
  if (inputs.empty()) throw ImportError("import: no input files given");
  // Reject unknown types before anything is created.
  for (const fs::path& p : inputs)
    if (format_from_extension(p) == Format::Unknown)
      fail(p.string(), "unsupported file type '" + p.extension().string() + "' (expected " + kExtensions + ")");

  // The writer builds everything in a temporary sibling of `out` and removes
  // it in its destructor unless commit() ran: every exception below leaves
  // nothing behind.
  PackageWriter writer(out, options.writer);
  ImportReport report;

  for (size_t i = 0; i < inputs.size(); ++i) {
    const fs::path& path = inputs[i];
    const std::string file = path.string();
    if (progress) progress(file + ": reading (" + std::to_string(i + 1) + "/" + std::to_string(inputs.size()) + ")");
    ImportSink sink;
    sink.progress = progress;
    sink.options = &options;
    uint64_t file_triangles = 0;
    sink.declare_object = [&](const std::string& name, const vgr::ObjectSource& source) {
      const uint32_t id = writer.add_object(name);
      if (!source.empty()) writer.set_source(id, source);
      return id;
    };
    sink.add_mesh = [&](uint32_t id, ParsedMesh& mesh) {
      try {
        writer.add_mesh(id, mesh.positions, mesh.indices);
      } catch (const std::invalid_argument& e) {
        // The parsers validate first, so this is a parser bug; still a
        // message naming the file rather than a crash.
        fail(file, "object '" + writer.manifest().objects.at(id - 1).name + "': " + e.what());
      }
      file_triangles += mesh.triangle_count();
    };
    sink.add_object = [&](const std::string& name, ParsedMesh& mesh) {
      sink.add_mesh(sink.declare_object(name, {}), mesh);
    };
    sink.set_source_model = [&](const std::string& format, const std::string& units, vgr::UpAxisConversion up,
                                float tessellation_error_m) {
      const vgr::Manifest& m = writer.manifest();
      if (!m.source_format.empty()) {
        // Several CAD inputs: keep the first description, the worst error.
        writer.set_source_model(m.source_format, m.source_units, m.up_axis_conversion,
                                std::max(m.tessellation_error_m, tessellation_error_m));
        if (m.source_format != format || m.up_axis_conversion != up)
          report.notes.push_back(file + ": " + format + " (" + vgr::to_string(up) +
                                 "): the package records the first input's source format and axis conversion");
        return;
      }
      writer.set_source_model(format, units, up, tessellation_error_m);
    };
    parse_file(path, format_from_extension(path), sink);
    report.source_faces += sink.source_faces;
    report.helper_peak_rss_bytes = std::max(report.helper_peak_rss_bytes, sink.helper_peak_rss_bytes);
    if (file_triangles == 0)
      fail(file, "no triangles to import" +
                     (sink.skipped_primitives
                          ? " (" + std::to_string(sink.skipped_primitives) + " point/line primitives skipped)"
                          : std::string()));
    report.triangles_in += file_triangles;
    report.skipped_primitives += sink.skipped_primitives;
    for (std::string& n : sink.notes) report.notes.push_back(file + ": " + n);
  }

  if (writer.manifest().chunks.empty()) {
    std::string names;
    for (const fs::path& p : inputs) names += (names.empty() ? "" : ", ") + p.string();
    throw ImportError(names + ": every triangle is degenerate (zero area); nothing to write");
  }
  // CAD objects declared before their tessellation was known (and allowed
  // to come out empty by ImportOptions::skip_empty; the parser noted each)
  // leave no trace.
  (void)writer.drop_empty_objects();
  if (progress) progress("writing " + out.string());
  const vgr::Manifest& m = writer.commit();
  report.peak_rss_bytes = peak_rss_bytes();
  report.objects = static_cast<uint32_t>(m.objects.size());
  report.triangles_written = m.triangles;
  report.dropped_degenerate = m.dropped_degenerate_triangles;
  report.chunks = static_cast<uint32_t>(m.chunks.size());
  return report;
}

}  // namespace data_tools
