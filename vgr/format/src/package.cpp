// Scene package format v1: manifest parsing/validation and chunk access.
#include <vgr/format/package.hpp>

#include "json_fields.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace vgr {

using nlohmann::json;

Aabb Aabb::transformed(const glm::mat4& m) const {
  if (empty()) return *this;
  Aabb out;
  for (int i = 0; i < 8; ++i) {
    glm::vec3 c{(i & 1) ? max.x : min.x, (i & 2) ? max.y : min.y, (i & 4) ? max.z : min.z};
    out.add(glm::vec3(m * glm::vec4(c, 1.0f)));
  }
  return out;
}

const char* to_string(ObjectKind kind) {
  switch (kind) {
    case ObjectKind::Static: return "static";
    case ObjectKind::Dynamic: return "dynamic";
    case ObjectKind::Deformable: return "deformable";
  }
  return "static";
}

ObjectKind object_kind_from_string(const std::string& name) {
  if (name == "static") return ObjectKind::Static;
  if (name == "dynamic") return ObjectKind::Dynamic;
  if (name == "deformable") return ObjectKind::Deformable;
  throw std::invalid_argument("unknown object kind '" + name + "' (static|dynamic|deformable)");
}

const char* to_string(UpAxisConversion conversion) {
  switch (conversion) {
    case UpAxisConversion::None: return "none";
    case UpAxisConversion::ZUpToYUp: return "z_up_to_y_up";
  }
  return "none";
}

UpAxisConversion up_axis_conversion_from_string(const std::string& name) {
  if (name == "none") return UpAxisConversion::None;
  if (name == "z_up_to_y_up") return UpAxisConversion::ZUpToYUp;
  throw std::invalid_argument("unknown up-axis conversion '" + name + "' (none|z_up_to_y_up)");
}

const ObjectInfo* Manifest::find_object(uint32_t id) const {
  // Objects are validated to have ids 1..N in order.
  if (id == 0 || id > objects.size()) return nullptr;
  return &objects[id - 1];
}

namespace {

// Field access that names the file and the JSON path on every failure.
struct Reader : detail::JsonFields {
  template <class T>
  T number(const json& obj, const char* key, const std::string& where) const {
    const json& v = field(obj, key, where);
    if (!v.is_number()) fail(where + "." + key, "expected a number, got " + std::string(v.type_name()));
    if constexpr (std::is_integral_v<T>) {
      if (!v.is_number_integer() && !v.is_number_unsigned()) fail(where + "." + key, "expected an integer");
      if constexpr (std::is_unsigned_v<T>) {
        if (v.is_number_integer() && v.get<int64_t>() < 0) fail(where + "." + key, "must not be negative");
      }
      return v.get<T>();
    } else {
      T x = v.get<T>();
      if (!std::isfinite(x)) fail(where + "." + key, "not finite");
      return x;
    }
  }
  std::string string(const json& obj, const char* key, const std::string& where, bool required = true) const {
    if (!required && (!obj.is_object() || !obj.contains(key))) return {};
    const json& v = field(obj, key, where);
    if (!v.is_string()) fail(where + "." + key, "expected a string");
    return v.get<std::string>();
  }
  // An optional source-model string (ObjectSource, source_format, ...):
  // bounded and free of control characters, so that `info`, reports and BCF
  // can print it as it is.
  std::string source_text(const json& obj, const char* key, const std::string& where) const {
    std::string s = string(obj, key, where, false);
    if (s.size() > kMaxSourceText)
      fail(where + "." + key, "longer than " + std::to_string(kMaxSourceText) + " bytes");
    for (unsigned char c : s)
      if (c < 0x20 || c == 0x7f) fail(where + "." + key, "contains a control character");
    return s;
  }
  static constexpr size_t kMaxSourceText = 4096;
  glm::vec3 vec3(const json& v, const std::string& where) const {
    if (!v.is_array() || v.size() != 3) fail(where, "expected [x,y,z]");
    glm::vec3 out;
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number()) fail(where, "expected numbers");
      out[i] = v[i].get<float>();
      if (!std::isfinite(out[i])) fail(where, "not finite");
    }
    return out;
  }
  Aabb aabb(const json& obj, const char* key, const std::string& where) const {
    const json& v = field(obj, key, where);
    std::string w = where + "." + key;
    if (!v.is_array() || v.size() != 2) fail(w, "expected [[min],[max]]");
    Aabb b{vec3(v[0], w + "[0]"), vec3(v[1], w + "[1]")};
    if (b.empty()) fail(w, "min > max");
    return b;
  }
};

json to_json(const Aabb& b) {
  return json::array({json::array({b.min.x, b.min.y, b.min.z}), json::array({b.max.x, b.max.y, b.max.z})});
}

// A path inside the package: relative, no "..", no root.
bool safe_relative_path(const std::string& p) {
  if (p.empty() || p.front() == '/' || p.find('\\') != std::string::npos) return false;
  std::filesystem::path path(p);
  for (const auto& part : path)
    if (part == "..") return false;
  return true;
}

}  // namespace

Manifest parse_manifest(const std::string& json_text, const std::string& file_name) {
  Reader r{file_name};
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw PackageError(file_name + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object()) r.fail("(root)", "expected an object");

  Manifest m;
  if (r.string(doc, "format", "(root)") != "ssdf-scene") r.fail("format", "expected \"ssdf-scene\"");
  m.format_version = r.number<int>(doc, "format_version", "(root)");
  if (m.format_version != kPackageFormatVersion)
    r.fail("format_version", "unsupported format version " + std::to_string(m.format_version) +
                                 " (this build reads version " + std::to_string(kPackageFormatVersion) + ")");
  if (r.string(doc, "units", "(root)") != "metres") r.fail("units", "expected \"metres\"");
  m.generator = r.string(doc, "generator", "(root)", false);
  m.triangles = r.number<uint64_t>(doc, "triangles", "(root)");
  m.dropped_degenerate_triangles = r.number<uint64_t>(doc, "dropped_degenerate_triangles", "(root)");
  m.max_error_m = r.number<float>(doc, "max_error_m", "(root)");
  m.distance_grid = r.string(doc, "distance_grid", "(root)", false);
  // Source-model fields (optional; packages written before them lack them).
  if (doc.contains("tessellation_error_m")) {
    m.tessellation_error_m = r.number<float>(doc, "tessellation_error_m", "(root)");
    if (m.tessellation_error_m < 0) r.fail("tessellation_error_m", "must not be negative");
  }
  m.source_format = r.source_text(doc, "source_format", "(root)");
  m.source_units = r.source_text(doc, "source_units", "(root)");
  if (doc.contains("up_axis_conversion")) {
    try {
      m.up_axis_conversion = up_axis_conversion_from_string(r.string(doc, "up_axis_conversion", "(root)"));
    } catch (const std::invalid_argument& e) {
      r.fail("up_axis_conversion", e.what());
    }
  }
  if (!m.distance_grid.empty() && !safe_relative_path(m.distance_grid))
    r.fail("distance_grid", "path must stay inside the package");

  const json& objects = r.field(doc, "objects", "(root)");
  if (!objects.is_array()) r.fail("objects", "expected an array");
  for (size_t i = 0; i < objects.size(); ++i) {
    std::string w = "objects[" + std::to_string(i) + "]";
    const json& o = objects[i];
    ObjectInfo obj;
    obj.id = r.number<uint32_t>(o, "id", w);
    if (obj.id != i + 1) r.fail(w + ".id", "expected " + std::to_string(i + 1) + " (ids are 1..N in order)");
    obj.name = r.string(o, "name", w);
    obj.source.id = r.source_text(o, "source_id", w);
    obj.source.name = r.source_text(o, "source_name", w);
    obj.source.cls = r.source_text(o, "source_class", w);
    obj.source.path = r.source_text(o, "source_path", w);
    try {
      obj.kind = object_kind_from_string(r.string(o, "kind", w));
    } catch (const std::invalid_argument& e) {
      r.fail(w + ".kind", e.what());
    }
    const json& t = r.field(o, "transform", w);
    if (!t.is_array() || t.size() != 16) r.fail(w + ".transform", "expected 16 numbers (column-major)");
    for (int k = 0; k < 16; ++k) {
      if (!t[k].is_number()) r.fail(w + ".transform", "expected numbers");
      obj.transform[k / 4][k % 4] = t[k].get<float>();
      if (!std::isfinite(obj.transform[k / 4][k % 4])) r.fail(w + ".transform", "not finite");
    }
    obj.bounds = r.aabb(o, "bounds", w);
    obj.triangles = r.number<uint64_t>(o, "triangles", w);
    const json& cl = r.field(o, "chunks", w);
    if (!cl.is_array()) r.fail(w + ".chunks", "expected an array");
    for (const json& c : cl) {
      if (!c.is_number_unsigned() && !c.is_number_integer()) r.fail(w + ".chunks", "expected chunk indices");
      obj.chunks.push_back(c.get<uint32_t>());
    }
    obj.deformable = r.string(o, "deformable", w, false);
    obj.motion = r.string(o, "motion", w, false);
    for (const std::string* p : {&obj.deformable, &obj.motion})
      if (!p->empty() && !safe_relative_path(*p)) r.fail(w, "file path '" + *p + "' must stay inside the package");
    if (obj.kind == ObjectKind::Deformable && obj.deformable.empty())
      r.fail(w + ".deformable", "a deformable object needs its cage file");
    m.objects.push_back(std::move(obj));
  }

  const json& chunks = r.field(doc, "chunks", "(root)");
  if (!chunks.is_array()) r.fail("chunks", "expected an array");
  uint64_t total = 0;
  for (size_t i = 0; i < chunks.size(); ++i) {
    std::string w = "chunks[" + std::to_string(i) + "]";
    const json& c = chunks[i];
    ChunkInfo ch;
    ch.index = static_cast<uint32_t>(i);
    ch.file = r.string(c, "file", w);
    if (!safe_relative_path(ch.file)) r.fail(w + ".file", "path must stay inside the package");
    ch.object_id = r.number<uint32_t>(c, "object", w);
    if (ch.object_id == 0 || ch.object_id > m.objects.size())
      r.fail(w + ".object", "no object with id " + std::to_string(ch.object_id));
    ch.bounds = r.aabb(c, "bounds", w);
    ch.triangles = r.number<uint32_t>(c, "triangles", w);
    ch.vertices = r.number<uint32_t>(c, "vertices", w);
    ch.bytes = r.number<uint64_t>(c, "bytes", w);
    ch.position_bits = r.number<int>(c, "position_bits", w);
    if (ch.position_bits < 1 || ch.position_bits > 30) r.fail(w + ".position_bits", "must be 1..30");
    ch.max_error_m = r.number<float>(c, "max_error_m", w);
    if (ch.max_error_m < 0) r.fail(w + ".max_error_m", "must not be negative");
    total += ch.triangles;
    m.chunks.push_back(std::move(ch));
  }
  if (total != m.triangles)
    r.fail("triangles", std::to_string(m.triangles) + " but the chunks hold " + std::to_string(total));

  // Object <-> chunk cross references.
  for (const ObjectInfo& o : m.objects) {
    uint64_t tris = 0;
    for (uint32_t c : o.chunks) {
      std::string w = "objects[" + std::to_string(o.id - 1) + "].chunks";
      if (c >= m.chunks.size()) r.fail(w, "chunk index " + std::to_string(c) + " out of range");
      if (m.chunks[c].object_id != o.id)
        r.fail(w, "chunk " + std::to_string(c) + " belongs to object " + std::to_string(m.chunks[c].object_id));
      tris += m.chunks[c].triangles;
    }
    if (tris != o.triangles)
      r.fail("objects[" + std::to_string(o.id - 1) + "].triangles",
             std::to_string(o.triangles) + " but its chunks hold " + std::to_string(tris));
  }

  // Hierarchy: every chunk in exactly one leaf, children in range, no cycles
  // (children always have larger indices than their parent).
  const json& h = r.field(doc, "hierarchy", "(root)");
  const json& nodes = r.field(h, "nodes", "hierarchy");
  const json& leaf_chunks = r.field(h, "leaf_chunks", "hierarchy");
  if (!nodes.is_array() || !leaf_chunks.is_array()) r.fail("hierarchy", "expected arrays 'nodes' and 'leaf_chunks'");
  for (const json& c : leaf_chunks) {
    if (!c.is_number_unsigned() && !c.is_number_integer()) r.fail("hierarchy.leaf_chunks", "expected integers");
    m.leaf_chunks.push_back(c.get<uint32_t>());
  }
  for (size_t i = 0; i < nodes.size(); ++i) {
    std::string w = "hierarchy.nodes[" + std::to_string(i) + "]";
    HierarchyNode n;
    n.bounds = r.aabb(nodes[i], "bounds", w);
    n.left = r.number<int32_t>(nodes[i], "left", w);
    n.right = r.number<int32_t>(nodes[i], "right", w);
    n.first = r.number<uint32_t>(nodes[i], "first", w);
    n.count = r.number<uint32_t>(nodes[i], "count", w);
    if (n.leaf()) {
      if (n.right >= 0) r.fail(w, "leaf with a right child");
      if (uint64_t(n.first) + n.count > m.leaf_chunks.size()) r.fail(w, "leaf range outside leaf_chunks");
    } else {
      for (int32_t child : {n.left, n.right})
        if (child <= int32_t(i) || child >= int32_t(nodes.size()))
          r.fail(w, "child index " + std::to_string(child) + " invalid");
    }
    m.hierarchy.push_back(n);
  }
  std::vector<uint8_t> seen(m.chunks.size(), 0);
  for (const HierarchyNode& n : m.hierarchy) {
    if (!n.leaf()) continue;
    for (uint32_t k = n.first; k < n.first + n.count; ++k) {
      uint32_t c = m.leaf_chunks[k];
      if (c >= m.chunks.size()) r.fail("hierarchy.leaf_chunks", "chunk index " + std::to_string(c) + " out of range");
      if (seen[c]++) r.fail("hierarchy", "chunk " + std::to_string(c) + " in more than one leaf");
    }
  }
  for (size_t c = 0; c < seen.size(); ++c)
    if (!seen[c]) r.fail("hierarchy", "chunk " + std::to_string(c) + " is in no leaf");

  m.bounds = r.aabb(doc, "bounds", "(root)");
  if (m.chunks.empty()) r.fail("chunks", "a package needs at least one chunk");
  return m;
}

std::string serialize_manifest(const Manifest& m) {
  json doc;
  doc["format"] = "ssdf-scene";
  doc["format_version"] = m.format_version;
  doc["units"] = "metres";
  doc["up"] = "+Y";
  doc["generator"] = m.generator;
  doc["bounds"] = to_json(m.bounds);
  doc["triangles"] = m.triangles;
  doc["dropped_degenerate_triangles"] = m.dropped_degenerate_triangles;
  doc["max_error_m"] = m.max_error_m;
  if (!m.distance_grid.empty()) doc["distance_grid"] = m.distance_grid;
  if (m.tessellation_error_m > 0) doc["tessellation_error_m"] = m.tessellation_error_m;
  if (!m.source_format.empty()) doc["source_format"] = m.source_format;
  if (!m.source_units.empty()) doc["source_units"] = m.source_units;
  if (m.up_axis_conversion != UpAxisConversion::None) doc["up_axis_conversion"] = to_string(m.up_axis_conversion);
  json objects = json::array();
  for (const ObjectInfo& o : m.objects) {
    json j;
    j["id"] = o.id;
    j["name"] = o.name;
    if (!o.source.id.empty()) j["source_id"] = o.source.id;
    if (!o.source.name.empty()) j["source_name"] = o.source.name;
    if (!o.source.cls.empty()) j["source_class"] = o.source.cls;
    if (!o.source.path.empty()) j["source_path"] = o.source.path;
    j["kind"] = to_string(o.kind);
    json t = json::array();
    for (int k = 0; k < 16; ++k) t.push_back(o.transform[k / 4][k % 4]);
    j["transform"] = t;
    j["bounds"] = to_json(o.bounds);
    j["triangles"] = o.triangles;
    j["chunks"] = o.chunks;
    if (!o.deformable.empty()) j["deformable"] = o.deformable;
    if (!o.motion.empty()) j["motion"] = o.motion;
    objects.push_back(std::move(j));
  }
  doc["objects"] = std::move(objects);
  json chunks = json::array();
  for (const ChunkInfo& c : m.chunks) {
    chunks.push_back({{"file", c.file},
                      {"object", c.object_id},
                      {"bounds", to_json(c.bounds)},
                      {"triangles", c.triangles},
                      {"vertices", c.vertices},
                      {"bytes", c.bytes},
                      {"position_bits", c.position_bits},
                      {"max_error_m", c.max_error_m}});
  }
  doc["chunks"] = std::move(chunks);
  json nodes = json::array();
  for (const HierarchyNode& n : m.hierarchy)
    nodes.push_back({{"bounds", to_json(n.bounds)}, {"left", n.left}, {"right", n.right}, {"first", n.first}, {"count", n.count}});
  doc["hierarchy"] = {{"nodes", std::move(nodes)}, {"leaf_chunks", m.leaf_chunks}};
  return doc.dump(1) + "\n";
}

int position_bits_for(float extent_m, float max_error_m) {
  if (!(max_error_m > 0.0f)) return 30;
  for (int bits = 1; bits <= 30; ++bits)
    if (quantisation_error_bound(extent_m, bits) <= max_error_m) return bits;
  return 30;
}

float quantisation_error_bound(float extent_m, int position_bits) {
  double step = double(extent_m) / double((1u << position_bits) - 1u);
  // Half a step per axis. The decoded float itself carries rounding of about
  // one ulp of the coordinate's magnitude; callers comparing positions add that.
  return float(std::sqrt(3.0) * 0.5 * step * 1.0001);
}

std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw PackageError(path.string() + ": cannot open");
  in.seekg(0, std::ios::end);
  std::streamoff size = in.tellg();
  in.seekg(0);
  if (size < 0) throw PackageError(path.string() + ": cannot read");
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw PackageError(path.string() + ": read failed");
  return bytes;
}

std::string read_text_file(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return std::string(bytes.begin(), bytes.end());
}

Package Package::open(const std::filesystem::path& dir) {
  Package p;
  p.dir_ = dir;
  std::filesystem::path manifest_path = dir / kManifestName;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) throw PackageError(dir.string() + ": not a package directory");
  if (!std::filesystem::exists(manifest_path, ec)) throw PackageError(manifest_path.string() + ": missing");
  std::vector<uint8_t> bytes = read_file_bytes(manifest_path);
  p.manifest_ = parse_manifest(std::string(bytes.begin(), bytes.end()), manifest_path.string());
  return p;
}

std::vector<uint8_t> Package::read_chunk_bytes(uint32_t index) const {
  if (index >= manifest_.chunks.size())
    throw PackageError(dir_.string() + ": chunk index " + std::to_string(index) + " out of range");
  const ChunkInfo& c = manifest_.chunks[index];
  std::vector<uint8_t> bytes = read_file_bytes(dir_ / c.file);
  if (bytes.size() != c.bytes)
    throw PackageError((dir_ / c.file).string() + ": chunk " + std::to_string(index) + " has " +
                       std::to_string(bytes.size()) + " bytes, the chunk table says " + std::to_string(c.bytes));
  return bytes;
}

void Package::verify_chunk(uint32_t index, const ChunkMesh& mesh) const {
  const ChunkInfo& c = manifest_.chunks[index];
  std::string what = (dir_ / c.file).string() + ": chunk " + std::to_string(index);
  if (mesh.triangle_count() != c.triangles)
    throw PackageError(what + ": decoded " + std::to_string(mesh.triangle_count()) + " triangles, the chunk table says " +
                       std::to_string(c.triangles));
  if (mesh.vertex_count() != c.vertices)
    throw PackageError(what + ": decoded " + std::to_string(mesh.vertex_count()) + " vertices, the chunk table says " +
                       std::to_string(c.vertices));
  float slack = 1e-5f * std::max(1.0f, glm::length(c.bounds.extent()));
  for (size_t v = 0; v < mesh.vertex_count(); ++v) {
    glm::vec3 p{mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]};
    if (!c.bounds.contains(p, slack))
      throw PackageError(what + ": vertex " + std::to_string(v) + " lies outside the chunk's bounds");
  }
}

ChunkMesh Package::load_chunk(uint32_t index) const {
  std::vector<uint8_t> bytes = read_chunk_bytes(index);
  const ChunkInfo& c = manifest_.chunks[index];
  ChunkMesh mesh = decode_chunk(bytes, (dir_ / c.file).string() + ": chunk " + std::to_string(index));
  verify_chunk(index, mesh);
  return mesh;
}

}  // namespace vgr
