// `ssdf-data import`: dispatch by format, hand every parsed object to the
// package writer, report (docs/architecture.md §6, §9). The parsers live in
// import_{gltf,obj,ply,stl}.cpp; tinygltf's implementation in import_tinygltf.cpp.
#include "import_internal.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <unordered_map>

namespace data_tools {

namespace fs = std::filesystem;

namespace import_detail {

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
  return Format::Unknown;
}

void parse_file(const fs::path& path, Format format, ImportSink& sink) {
  const std::string file = path.string();
  const std::vector<uint8_t> bytes = read_input(path);
  const std::string stem = path.stem().string().empty() ? std::string("object") : path.stem().string();
  switch (format) {
    case Format::Gltf: parse_gltf(file, path, bytes, sink); break;
    case Format::Obj: parse_obj(file, stem, bytes, sink); break;
    case Format::Ply: parse_ply(file, stem, bytes, sink); break;
    case Format::Stl: parse_stl(file, stem, bytes, sink); break;
    case Format::Unknown: fail(file, "unsupported file type (expected .gltf .glb .obj .ply .stl)");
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
      fail(p.string(), "unsupported file type '" + p.extension().string() + "' (expected .gltf .glb .obj .ply .stl)");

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
    uint64_t file_triangles = 0;
    sink.add_object = [&](const std::string& name, ParsedMesh& mesh) {
      const uint32_t id = writer.add_object(name);
      try {
        writer.add_mesh(id, mesh.positions, mesh.indices);
      } catch (const std::invalid_argument& e) {
        // The parsers validate first, so this is a parser bug; still a
        // message naming the file rather than a crash.
        fail(file, "object '" + name + "': " + e.what());
      }
      file_triangles += mesh.triangle_count();
    };
    parse_file(path, format_from_extension(path), sink);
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
  if (progress) progress("writing " + out.string());
  const vgr::Manifest& m = writer.commit();
  report.objects = static_cast<uint32_t>(m.objects.size());
  report.triangles_written = m.triangles;
  report.dropped_degenerate = m.dropped_degenerate_triangles;
  report.chunks = static_cast<uint32_t>(m.chunks.size());
  return report;
}

}  // namespace data_tools
