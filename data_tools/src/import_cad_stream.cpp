// The record stream by which a CAD reader in another process (the IFC
// helper, the forked STEP reader) hands objects to the importer
// (import_internal.hpp; data_tools/python/ifc_export.py documents the
// records), and its writing side (CadStreamWriter).
//
// Why another process: IfcOpenShell is a Python wheel, and OpenCASCADE 7.6
// dereferences null handles on some malformed STEP entities (SIGSEGV in
// StepGeom_Vector::Orientation on a type-mismatched reference, found by the
// mutation test): a reader that dies takes only its own process with it,
// and the importer reports the file as corrupt instead of dumping core
// (docs/architecture.md §9).
#include "import_internal.hpp"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <unordered_map>

namespace data_tools::import_detail {

namespace {

constexpr uint32_t kMaxHeaderBytes = 1u << 20;    // one product's JSON header
constexpr uint64_t kMaxElements = 1ull << 28;     // vertices or triangles of one product

struct Reader {
  const std::string& file;
  const ReadFn& read;
  uint64_t offset = 0;
  // Reads exactly n bytes; false at a clean end (nothing read), ImportError
  // for an end in the middle.
  bool exact(uint8_t* buf, size_t n, const char* what) {
    size_t got = 0;
    while (got < n) {
      size_t r = read(buf + got, n - got);
      if (r == 0) {
        if (got == 0 && std::strcmp(what, "record length") == 0) return false;
        fail(file, "reader stream ends inside " + std::string(what) + " at byte " + std::to_string(offset + got));
      }
      got += r;
    }
    offset += n;
    return true;
  }
};

std::string text_field(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

// nlohmann's value() throws type_error for a field of another type: the
// stream is input, so a wrong type reads as absent.
int64_t int_field(const nlohmann::json& j, const char* key, int64_t fallback) {
  auto it = j.find(key);
  return it != j.end() && it->is_number_integer() ? it->get<int64_t>() : fallback;
}

// "#1234 IfcWall 'Wall 12' (2O2Fr$t4X7Zf8NOew3FLOH)"
std::string entity_label(const nlohmann::json& j) {
  std::string s;
  if (auto it = j.find("step_id"); it != j.end() && it->is_number_integer()) s = "#" + std::to_string(it->get<int64_t>()) + " ";
  s += text_field(j, "class");
  if (!text_field(j, "name").empty()) s += " '" + quote_token(text_field(j, "name")).substr(1);
  if (!text_field(j, "guid").empty()) s += " (" + text_field(j, "guid") + ")";
  return s;
}

}  // namespace

uint64_t parse_cad_stream(const std::string& file, const ReadFn& read, ImportSink& sink) {
  Reader in{file, read};
  std::string what = "products";  // what the progress bar counts (header "counting")
  bool check_missing = true;      // IFC: declared products without geometry are named here
  ProgressThrottle progress(sink);
  const bool skip_empty = sink.options && sink.options->skip_empty;
  uint64_t total = 0, done = 0, triangles = 0, added = 0;
  bool have_header = false, ended = false, z_up = true;
  std::string format, units;
  float tessellation_error = 0;
  // Declared products by STEP id: object handle, whether geometry came,
  // the label for messages. Object ids follow the declarations (file order).
  struct Declared {
    uint32_t handle;
    bool has_mesh = false;
    std::string label;
  };
  std::unordered_map<int64_t, Declared> declared;
  std::vector<int64_t> order;
  auto declare = [&](const nlohmann::json& j) -> Declared& {
    const int64_t id = int_field(j, "step_id", -1);
    if (id < 0) fail(file, "reader stream: record without a step id at byte " + std::to_string(in.offset));
    if (auto it = declared.find(id); it != declared.end()) return it->second;
    const std::string guid = text_field(j, "guid"), name = text_field(j, "name"), cls = text_field(j, "class");
    // IFC: "<Name> [<GlobalId>]"; STEP sends its own object name and id.
    std::string object_name = text_field(j, "object_name");
    if (object_name.empty()) object_name = (name.empty() ? cls : name) + (guid.empty() ? "" : " [" + guid + "]");
    std::string source_id = text_field(j, "source_id");
    if (source_id.empty()) source_id = guid;
    order.push_back(id);
    return declared
        .emplace(id, Declared{sink.declare_object(object_name, {source_id, name, cls, text_field(j, "path")}), false,
                              entity_label(j)})
        .first->second;
  };
  std::string json_text;
  while (!ended) {
    uint8_t len_bytes[4];
    if (!in.exact(len_bytes, 4, "record length")) break;
    const uint32_t len = uint32_t(len_bytes[0]) | uint32_t(len_bytes[1]) << 8 | uint32_t(len_bytes[2]) << 16 |
                         uint32_t(len_bytes[3]) << 24;
    if (len == 0 || len > kMaxHeaderBytes)
      fail(file, "reader stream: record header of " + std::to_string(len) + " bytes at byte " +
                     std::to_string(in.offset - 4));
    json_text.resize(len);
    in.exact(reinterpret_cast<uint8_t*>(json_text.data()), len, "a record header");
    nlohmann::json j = nlohmann::json::parse(json_text, nullptr, false);
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
      fail(file, "reader stream: malformed record header at byte " + std::to_string(in.offset - len));
    const std::string type = j["type"].get<std::string>();
    if (type == "header") {
      if (have_header) fail(file, "reader stream: a second header");
      have_header = true;
      if (j.contains("products") && j["products"].is_number_unsigned()) total = j["products"].get<uint64_t>();
      format = text_field(j, "schema");
      units = text_field(j, "units");
      z_up = text_field(j, "up") != "y";
      if (!text_field(j, "counting").empty()) what = text_field(j, "counting");
      if (j.contains("check_missing") && j["check_missing"].is_boolean()) check_missing = j["check_missing"].get<bool>();  // IFC is +Z up by definition; STEP says which
      tessellation_error = j.contains("tessellation_error_m") && j["tessellation_error_m"].is_number()
                               ? j["tessellation_error_m"].get<float>()
                               : (sink.options ? sink.options->writer.max_error_m : 0.0f);
      progress(progress_bar(file, 0, total, what, 0), true);
      continue;
    }
    if (!have_header) fail(file, "reader stream: " + quote_token(type) + " record before the header");
    if (type == "end") {
      ended = true;
      if (j.contains("tessellation_error_m") && j["tessellation_error_m"].is_number())
        tessellation_error = std::max(tessellation_error, j["tessellation_error_m"].get<float>());
      // The work done at the source: B-rep faces (STEP), else products.
      sink.source_faces += j.contains("source_faces") && j["source_faces"].is_number_unsigned()
                               ? j["source_faces"].get<uint64_t>()
                               : done;
    } else if (type == "error") {
      fail(file, text_field(j, "message").empty() ? "the reader failed" : text_field(j, "message"));
    } else if (type == "note") {
      if (!text_field(j, "text").empty()) sink.notes.push_back(text_field(j, "text"));
    } else if (type == "declare") {
      declare(j);
    } else if (type == "product") {
      const int64_t nv = int_field(j, "verts", -1), nt = int_field(j, "tris", -1);
      Declared& d = declare(j);
      if (nv < 0 || nt < 0 || uint64_t(nv) > kMaxElements || uint64_t(nt) > kMaxElements)
        fail(file, "reader stream: product " + d.label + ": bad vertex/triangle counts");
      ParsedMesh mesh;
      mesh.positions.resize(size_t(nv) * 3);
      mesh.indices.resize(size_t(nt) * 3);
      in.exact(reinterpret_cast<uint8_t*>(mesh.positions.data()), mesh.positions.size() * 4, "vertex data");
      in.exact(reinterpret_cast<uint8_t*>(mesh.indices.data()), mesh.indices.size() * 4, "triangle data");
      for (size_t i = 0; i < mesh.positions.size(); ++i)
        if (!std::isfinite(mesh.positions[i]))
          fail(file, "product " + d.label + ": vertex " + std::to_string(i / 3) + " is not finite");
      for (uint32_t idx : mesh.indices)
        if (idx >= uint64_t(nv))
          fail(file, "product " + d.label + ": triangle index " + std::to_string(idx) + " out of range");
      if (z_up) z_up_to_y_up(mesh.positions);
      triangles += mesh.triangle_count();
      if (mesh.triangle_count()) {
        sink.add_mesh(d.handle, mesh);
        if (!d.has_mesh) ++added;
        d.has_mesh = true;
      }
      ++done;
    } else {
      fail(file, "reader stream: unknown record type " + quote_token(type));
    }
    if (progress.due()) progress(progress_bar(file, done, total, what, triangles));
  }
  if (!have_header) fail(file, "the reader produced no output");
  if (!ended) fail(file, "reader stream ended without its end record");
  // Declared products the iterator gave nothing for: no geometry.
  // (The STEP reader decides on its parts itself: check_missing false.)
  for (int64_t id : check_missing ? order : std::vector<int64_t>{}) {
    const Declared& d = declared.at(id);
    if (d.has_mesh) continue;
    const std::string msg = "product " + d.label + ": no geometry";
    if (!skip_empty) fail(file, msg + "; pass --skip-empty to leave such products out");
    sink.notes.push_back(msg + ", left out");
  }
  progress(progress_bar(file, done, total, what, triangles), true);
  if (!(tessellation_error >= 0) || !std::isfinite(tessellation_error)) fail(file, "bad tessellation error in the stream");
  sink.set_source_model(format.empty() ? "unknown" : format, units,
                        z_up ? vgr::UpAxisConversion::ZUpToYUp : vgr::UpAxisConversion::None, tessellation_error);
  return added;
}


CadStreamWriter::CadStreamWriter(int fd) : fd_(fd) {}

CadStreamWriter::~CadStreamWriter() { flush(); }

void CadStreamWriter::write_bytes(const void* data, size_t n) {
  const auto* p = static_cast<const uint8_t*>(data);
  buffer_.insert(buffer_.end(), p, p + n);
  if (buffer_.size() >= (1u << 20)) flush();
}

void CadStreamWriter::flush() {
  size_t off = 0;
  while (off < buffer_.size()) {
    ssize_t w = ::write(fd_, buffer_.data() + off, buffer_.size() - off);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      ok_ = false;  // the reader went away; nothing more to do
      break;
    }
    off += size_t(w);
  }
  buffer_.clear();
}

void CadStreamWriter::record(const nlohmann::json& header, std::span<const float> positions,
                             std::span<const uint32_t> indices) {
  if (!ok_) return;
  const std::string text = header.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  const uint32_t n = static_cast<uint32_t>(text.size());
  const uint8_t len[4] = {uint8_t(n), uint8_t(n >> 8), uint8_t(n >> 16), uint8_t(n >> 24)};
  write_bytes(len, 4);
  write_bytes(text.data(), text.size());
  write_bytes(positions.data(), positions.size_bytes());  // little-endian hosts (x86-64, arm64)
  write_bytes(indices.data(), indices.size_bytes());
}

}  // namespace data_tools::import_detail
