// glTF 2.0 importer (.gltf and .glb): tinygltf for the container and the
// buffers, our own validation of every reference the geometry path follows,
// libdraco for KHR_draco_mesh_compression. Spec: Khronos glTF 2.0
// (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html), §3.5 (nodes
// and hierarchy, TRS = T * R * S), §3.6.2 (accessors, byteStride, sparse),
// §3.7.2.1 (primitive modes); KHR_draco_mesh_compression README (the
// primitive's accessors carry no bufferView; the Draco bufferView holds the
// mesh, attributes are found by Draco unique id).
//
// [SECTION] index
//   container   GLB header checks, JSON pre-pass (depth limit, Draco fix-up)
//   accessors   bounds-checked reads (strides, sparse, normalised ints)
//   primitives  POSITION + indices or Draco, modes -> triangle lists
//   hierarchy   scene roots, depth-first, world matrices, one object per node
#include "import_internal.hpp"

// Must match import_tinygltf.cpp: these change inline code in the header.
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>

namespace data_tools::import_detail {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr uint32_t kGlbMagic = 0x46546C67;      // "glTF"
constexpr uint32_t kGlbChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kGlbChunkBin = 0x004E4942;   // "BIN\0"
// glTF documents are a few levels deep; a limit keeps tinygltf's recursive
// JSON -> Value conversion (extras, extensions) off the end of the stack.
constexpr int kMaxJsonDepth = 128;

uint32_t read_u32le(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
void put_u32le(std::string& s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

std::string one_line(std::string s) {
  std::string out;
  for (char c : s) {
    if (c == '\n' || c == '\r') {
      if (!out.empty() && out.back() != ' ') out += "; ";
    } else {
      out += c;
    }
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out;
}

// ---- [SECTION] container ---------------------------------------------------

void check_json_depth(const std::string& file, std::string_view text) {
  int depth = 0;
  bool in_string = false, escape = false;
  for (char c : text) {
    if (in_string) {
      if (escape) escape = false;
      else if (c == '\\') escape = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > kMaxJsonDepth)
        fail(file, "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
}

// Parses the glTF JSON, checks the asset version and returns the text handed
// to tinygltf: images dropped (geometry only: nothing to decode or fetch) and
// `indices` removed from Draco primitives. The latter is needed because
// tinygltf, built without its (unsafe, see import_tinygltf.cpp) Draco
// support, rejects an indices accessor without a bufferView — which is what
// KHR_draco_mesh_compression prescribes. The Draco faces are the indices.
std::string prepare_json(const std::string& file, std::string_view text) {
  check_json_depth(file, text);
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    fail(file, std::string("invalid JSON: ") + e.what());
  }
  if (!doc.is_object()) fail(file, "the glTF JSON is not an object");
  auto asset = doc.find("asset");
  if (asset == doc.end() || !asset->is_object() || !asset->contains("version") || !(*asset)["version"].is_string())
    fail(file, "no asset.version (not a glTF 2.0 file)");
  const std::string version = (*asset)["version"].get<std::string>();
  if (version.rfind("2.", 0) != 0) fail(file, "glTF version '" + version + "' is not supported (need 2.x)");
  doc.erase("images");
  if (auto meshes = doc.find("meshes"); meshes != doc.end() && meshes->is_array())
    for (json& mesh : *meshes) {
      if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array()) continue;
      for (json& prim : mesh["primitives"]) {
        if (!prim.is_object()) continue;
        auto ext = prim.find("extensions");
        if (ext != prim.end() && ext->is_object() && ext->contains("KHR_draco_mesh_compression")) prim.erase("indices");
      }
    }
  return doc.dump(-1, ' ', false, json::error_handler_t::replace);
}

tinygltf::Model load_model(const std::string& file, const fs::path& path, std::span<const uint8_t> bytes) {
  if (bytes.size() >= 0xFFFFFFFFull) fail(file, "larger than 4 GiB (glTF/GLB limit)");
  tinygltf::TinyGLTF loader;
  // Geometry only: images are dropped in prepare_json; this loader is never
  // called but tinygltf insists on one.
  loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                           void*) { return true; },
                        nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = path.parent_path().string();
  bool ok = false;
  const bool glb = bytes.size() >= 4 && read_u32le(bytes.data()) == kGlbMagic;
  try {
    if (glb) {
      // Our own header checks first: they name the defect (tinygltf says
      // only "Invalid glTF binary."). GLB layout: 12-byte header, JSON chunk,
      // optional BIN chunk; every chunk is length, type, data (spec §4.4).
      if (bytes.size() < 20)
        fail(file, "truncated GLB: " + std::to_string(bytes.size()) + " bytes, the header alone needs 20");
      const uint32_t version = read_u32le(bytes.data() + 4);
      const uint32_t length = read_u32le(bytes.data() + 8);
      if (version != 2) fail(file, "GLB container version " + std::to_string(version) + " (need 2)");
      if (length > bytes.size())
        fail(file, "truncated GLB: header says " + std::to_string(length) + " bytes, file has " +
                       std::to_string(bytes.size()));
      const uint32_t json_len = read_u32le(bytes.data() + 12);
      if (read_u32le(bytes.data() + 16) != kGlbChunkJson) fail(file, "GLB: first chunk is not JSON");
      if (uint64_t(20) + json_len > length)
        fail(file, "truncated GLB: JSON chunk of " + std::to_string(json_len) + " bytes runs past the end (" +
                       std::to_string(length) + " bytes)");
      const size_t rest_begin = 20 + size_t(json_len);
      if (rest_begin < length) {
        if (length - rest_begin < 8) fail(file, "truncated GLB: incomplete BIN chunk header");
        const uint32_t bin_len = read_u32le(bytes.data() + rest_begin);
        if (read_u32le(bytes.data() + rest_begin + 4) != kGlbChunkBin) fail(file, "GLB: second chunk is not BIN");
        if (uint64_t(bin_len) + 8 > length - rest_begin)
          fail(file, "truncated GLB: BIN chunk claims " + std::to_string(bin_len) + " bytes, " +
                         std::to_string(length - rest_begin - 8) + " present");
      }
      std::string text = prepare_json(
          file, std::string_view(reinterpret_cast<const char*>(bytes.data()) + 20, json_len));
      while (text.size() % 4) text.push_back(' ');  // chunks end on 4-byte boundaries
      std::string glb_bytes;
      glb_bytes.reserve(20 + text.size() + (length - rest_begin));
      put_u32le(glb_bytes, kGlbMagic);
      put_u32le(glb_bytes, 2);
      const uint64_t new_length = 20 + uint64_t(text.size()) + (length - rest_begin);
      if (new_length >= 0xFFFFFFFFull) fail(file, "larger than 4 GiB (GLB limit)");
      put_u32le(glb_bytes, static_cast<uint32_t>(new_length));
      put_u32le(glb_bytes, static_cast<uint32_t>(text.size()));
      put_u32le(glb_bytes, kGlbChunkJson);
      glb_bytes += text;
      glb_bytes.append(reinterpret_cast<const char*>(bytes.data()) + rest_begin, length - rest_begin);
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(glb_bytes.data()),
                                       static_cast<unsigned int>(glb_bytes.size()), base_dir);
    } else {
      if (path.extension() == ".glb" || path.extension() == ".GLB")
        fail(file, "not a GLB file (no 'glTF' magic in the first 4 bytes)");
      const std::string text =
          prepare_json(file, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
      ok = loader.LoadASCIIFromString(&model, &err, &warn, text.c_str(), static_cast<unsigned int>(text.size()),
                                      base_dir);
    }
  } catch (const ImportError&) {
    throw;
  } catch (const std::exception& e) {
    // tinygltf uses std::vector::at() in places: an exception, not a crash.
    fail(file, std::string("glTF: ") + e.what());
  }
  if (!ok) fail(file, "glTF: " + (err.empty() ? std::string("tinygltf failed without a message") : one_line(err)));
  return model;
}

// ---- [SECTION] accessors ---------------------------------------------------

struct Ctx {
  const std::string& file;
  const tinygltf::Model& model;
  size_t file_bytes;  // bounds data that no bytes back (sparse accessors)
};

const char* component_name(int t) {
  switch (t) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return "BYTE";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return "UNSIGNED_BYTE";
    case TINYGLTF_COMPONENT_TYPE_SHORT: return "SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return "UNSIGNED_SHORT";
    case TINYGLTF_COMPONENT_TYPE_INT: return "INT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return "UNSIGNED_INT";
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return "FLOAT";
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: return "DOUBLE";
    default: return "unknown";
  }
}

size_t component_size(int t) {
  switch (t) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

// One component as double; normalised integers per spec §3.11
// (KHR_mesh_quantization uses them for positions).
double read_component(const uint8_t* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v; std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v; std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v; std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      int32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    default: {  // FLOAT
      float v; std::memcpy(&v, p, 4);
      return v;
    }
  }
}

// Bytes [offset, offset + stride*(count-1) + elem) of bufferView `view`,
// checked against the view and the view against its buffer. Returns the
// first element; `stride` is the view's byteStride for vertex attributes,
// else tightly packed.
const uint8_t* checked_elements(const Ctx& c, const std::string& where, int view, size_t offset, size_t count,
                                size_t elem, bool vertex_attribute, size_t& stride) {
  const auto& views = c.model.bufferViews;
  if (view < 0 || size_t(view) >= views.size())
    fail(c.file, where + ": bufferView " + std::to_string(view) + " does not exist (" + std::to_string(views.size()) +
                     " bufferViews)");
  const tinygltf::BufferView& bv = views[size_t(view)];
  if (bv.buffer < 0 || size_t(bv.buffer) >= c.model.buffers.size())
    fail(c.file, where + ": bufferView " + std::to_string(view) + " names buffer " + std::to_string(bv.buffer) +
                     ", which does not exist");
  const size_t buffer_size = c.model.buffers[size_t(bv.buffer)].data.size();
  if (bv.byteOffset > buffer_size || bv.byteLength > buffer_size - bv.byteOffset)
    fail(c.file, where + ": bufferView " + std::to_string(view) + " (offset " + std::to_string(bv.byteOffset) +
                     ", length " + std::to_string(bv.byteLength) + ") runs past the end of buffer " +
                     std::to_string(bv.buffer) + " (" + std::to_string(buffer_size) + " bytes)");
  stride = (vertex_attribute && bv.byteStride != 0) ? bv.byteStride : elem;
  if (stride < elem)
    fail(c.file, where + ": byteStride " + std::to_string(stride) + " is smaller than one element (" +
                     std::to_string(elem) + " bytes)");
  const size_t len = bv.byteLength;
  if (count > 0 && (offset > len || len - offset < elem || (count - 1) > (len - offset - elem) / stride))
    fail(c.file, where + ": " + std::to_string(count) + " elements of " + std::to_string(elem) + " bytes (stride " +
                     std::to_string(stride) + ") from offset " + std::to_string(offset) + " run past the end of bufferView " +
                     std::to_string(view) + " (" + std::to_string(len) + " bytes)");
  return c.model.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + offset;
}

// Reads accessor `index` as `components` doubles per element into out
// (count * components), applying sparse substitution. `allowed` lists the
// permitted component types. The element count is bounded by the bytes
// present before anything is allocated.
template <class T, class Convert>
std::vector<T> read_accessor(const Ctx& c, const std::string& where_in, int index, int expected_type, int components,
                             std::initializer_list<int> allowed, Convert convert) {
  const auto& accessors = c.model.accessors;
  if (index < 0 || size_t(index) >= accessors.size())
    fail(c.file, where_in + ": accessor " + std::to_string(index) + " does not exist (" +
                     std::to_string(accessors.size()) + " accessors)");
  const tinygltf::Accessor& a = accessors[size_t(index)];
  const std::string where = where_in + ": accessor " + std::to_string(index);
  if (a.type != expected_type)
    fail(c.file, where + ": type " + std::to_string(a.type) + ", expected " +
                     (expected_type == TINYGLTF_TYPE_VEC3 ? "VEC3" : "SCALAR"));
  if (std::find(allowed.begin(), allowed.end(), a.componentType) == allowed.end())
    fail(c.file, where + ": component type " + std::to_string(a.componentType) + " (" +
                     component_name(a.componentType) + ") is not allowed here");
  const size_t csize = component_size(a.componentType);
  const size_t elem = csize * size_t(components);
  std::vector<T> out;
  if (a.bufferView >= 0) {
    size_t stride = 0;
    const uint8_t* p = checked_elements(c, where, a.bufferView, a.byteOffset, a.count, elem,
                                        expected_type != TINYGLTF_TYPE_SCALAR, stride);
    out.resize(a.count * size_t(components));
    for (size_t i = 0; i < a.count; ++i, p += stride)
      for (int k = 0; k < components; ++k)
        out[i * components + k] = convert(read_component(p + k * csize, a.componentType, a.normalized), i);
  } else {
    // No bufferView: all zeros (spec §3.6.2.3), unless sparse fills some in.
    // Bound the count by the file, since no bytes back it.
    if (!a.sparse.isSparse) fail(c.file, where + ": has neither a bufferView nor sparse data");
    if (a.count / 16 > c.file_bytes + (size_t(1) << 16))
      fail(c.file, where + ": " + std::to_string(a.count) + " elements backed only by " +
                       std::to_string(a.sparse.count) + " sparse values in a file of " +
                       std::to_string(c.file_bytes) + " bytes");
    out.assign(a.count * size_t(components), convert(0.0, 0));
  }
  if (a.sparse.isSparse) {
    const auto& sp = a.sparse;
    if (sp.count <= 0 || size_t(sp.count) > a.count)
      fail(c.file, where + ": sparse count " + std::to_string(sp.count) + " not in 1.." + std::to_string(a.count));
    const int itype = sp.indices.componentType;
    if (itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(c.file, where + ": sparse indices component type " + std::to_string(itype) + " is not allowed");
    if (sp.indices.byteOffset < 0 || sp.values.byteOffset < 0) fail(c.file, where + ": negative sparse byteOffset");
    size_t istride = 0, vstride = 0;
    const uint8_t* ip = checked_elements(c, where + " sparse indices", sp.indices.bufferView,
                                         size_t(sp.indices.byteOffset), size_t(sp.count), component_size(itype),
                                         false, istride);
    const uint8_t* vp = checked_elements(c, where + " sparse values", sp.values.bufferView,
                                         size_t(sp.values.byteOffset), size_t(sp.count), elem, false, vstride);
    for (int s = 0; s < sp.count; ++s, ip += istride, vp += vstride) {
      const double target = read_component(ip, itype, false);
      if (target >= double(a.count))
        fail(c.file, where + ": sparse index " + std::to_string(uint64_t(target)) + " out of range (" +
                         std::to_string(a.count) + " elements)");
      const size_t t = static_cast<size_t>(target);
      for (int k = 0; k < components; ++k)
        out[t * components + k] = convert(read_component(vp + k * csize, a.componentType, a.normalized), t);
    }
  }
  return out;
}

// ---- [SECTION] primitives --------------------------------------------------

struct LocalMesh {
  std::vector<float> positions;   // mesh space
  std::vector<uint32_t> indices;  // triangle list
  uint64_t skipped = 0;           // point/line primitives
};

int value_int(const tinygltf::Value& v, bool& ok) {
  ok = false;
  if (v.IsInt()) { ok = true; return v.Get<int>(); }
  if (v.IsNumber()) {
    double d = v.GetNumberAsDouble();
    if (d == std::floor(d) && d >= 0 && d < 2147483647.0) { ok = true; return int(d); }
  }
  return -1;
}

void decode_draco(const Ctx& c, const std::string& where, const tinygltf::Value& ext, std::vector<float>& positions,
                  std::vector<uint32_t>& triangles) {
  bool ok = false;
  if (!ext.IsObject()) fail(c.file, where + ": KHR_draco_mesh_compression is not an object");
  const int view = value_int(ext.Get("bufferView"), ok);
  if (!ok) fail(c.file, where + ": KHR_draco_mesh_compression has no integer bufferView");
  const tinygltf::Value& attrs = ext.Get("attributes");
  if (!attrs.IsObject() || !attrs.Has("POSITION"))
    fail(c.file, where + ": KHR_draco_mesh_compression names no POSITION attribute");
  const int unique_id = value_int(attrs.Get("POSITION"), ok);
  if (!ok) fail(c.file, where + ": KHR_draco_mesh_compression POSITION id is not a non-negative integer");
  size_t stride = 0;
  const size_t len = (view >= 0 && size_t(view) < c.model.bufferViews.size()) ? c.model.bufferViews[size_t(view)].byteLength : 0;
  if (len == 0) {
    // checked_elements names a missing view; an empty one is named here.
    (void)checked_elements(c, where + " (Draco)", view, 0, 0, 1, false, stride);
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + " is empty");
  }
  const uint8_t* p = checked_elements(c, where + " (Draco)", view, 0, len, 1, false, stride);

  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(p), len);
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok() || type.value() != draco::TRIANGULAR_MESH)
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + " is not a Draco triangle mesh");
  draco::Decoder decoder;
  auto result = decoder.DecodeMeshFromBuffer(&buffer);
  if (!result.ok())
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + ": " + result.status().error_msg_string());
  std::unique_ptr<draco::Mesh> mesh = std::move(result).value();
  const draco::PointAttribute* pos = mesh->GetAttributeByUniqueId(static_cast<uint32_t>(unique_id));
  if (!pos) fail(c.file, where + ": Draco data has no attribute with unique id " + std::to_string(unique_id));
  if (pos->num_components() != 3)
    fail(c.file, where + ": Draco POSITION has " + std::to_string(int(pos->num_components())) + " components");
  const uint32_t nv = mesh->num_points();
  positions.resize(size_t(nv) * 3);
  for (uint32_t v = 0; v < nv; ++v) {
    float* q = &positions[size_t(v) * 3];
    if (!pos->ConvertValue<float, 3>(pos->mapped_index(draco::PointIndex(v)), q))
      fail(c.file, where + ": Draco POSITION of vertex " + std::to_string(v) + " cannot be read as float");
  }
  const uint32_t nf = mesh->num_faces();
  triangles.resize(size_t(nf) * 3);
  for (uint32_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = mesh->face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      const uint32_t idx = face[k].value();
      if (idx >= nv)
        fail(c.file, where + ": Draco face " + std::to_string(f) + " index " + std::to_string(idx) +
                         " out of range (" + std::to_string(nv) + " vertices)");
      triangles[size_t(f) * 3 + k] = idx;
    }
  }
}

// Triangle list of one primitive from its vertex sequence (indices, or
// 0..n-1 when non-indexed), per spec §3.7.2.1.
void assemble(const Ctx& c, const std::string& where, int mode, const std::vector<uint32_t>& seq,
              std::vector<uint32_t>& tri) {
  const size_t n = seq.size();
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (n % 3) fail(c.file, where + ": " + std::to_string(n) + " TRIANGLES indices, not a multiple of 3");
    tri = seq;
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    tri.clear();
    tri.reserve(n >= 3 ? (n - 2) * 3 : 0);
    // p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}: keeps the winding.
    for (size_t i = 0; i + 2 < n; ++i)
      tri.insert(tri.end(), {seq[i], seq[i + 1 + i % 2], seq[i + 2 - i % 2]});
  } else {  // TRIANGLE_FAN: p_i = {v_{i+1}, v_{i+2}, v_0}
    tri.clear();
    tri.reserve(n >= 3 ? (n - 2) * 3 : 0);
    for (size_t i = 0; i + 2 < n; ++i) tri.insert(tri.end(), {seq[i + 1], seq[i + 2], seq[0]});
  }
}

LocalMesh build_mesh(const Ctx& c, int mesh_index) {
  const tinygltf::Mesh& mesh = c.model.meshes[size_t(mesh_index)];
  LocalMesh out;
  std::vector<uint32_t> compact;  // accessor vertex -> out vertex, per primitive
  for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
    const tinygltf::Primitive& prim = mesh.primitives[pi];
    const std::string where = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(pi);
    if (prim.mode >= TINYGLTF_MODE_POINTS && prim.mode <= TINYGLTF_MODE_LINE_STRIP) {
      ++out.skipped;
      continue;
    }
    if (prim.mode < TINYGLTF_MODE_TRIANGLES || prim.mode > TINYGLTF_MODE_TRIANGLE_FAN)
      fail(c.file, where + ": unknown primitive mode " + std::to_string(prim.mode));

    std::vector<float> pos;
    std::vector<uint32_t> tri;
    auto draco_ext = prim.extensions.find("KHR_draco_mesh_compression");
    if (draco_ext != prim.extensions.end()) {
      if (prim.mode == TINYGLTF_MODE_TRIANGLE_FAN)
        fail(c.file, where + ": KHR_draco_mesh_compression with TRIANGLE_FAN (the extension allows triangles/strips)");
      // Draco decodes to a triangle list whatever the mode said.
      decode_draco(c, where, draco_ext->second, pos, tri);
    } else {
      auto it = prim.attributes.find("POSITION");
      if (it == prim.attributes.end()) fail(c.file, where + ": no POSITION attribute");
      pos = read_accessor<float>(
          c, where + " POSITION", it->second, TINYGLTF_TYPE_VEC3, 3,
          {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
           TINYGLTF_COMPONENT_TYPE_SHORT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
          [](double v, size_t) { return static_cast<float>(v); });
      const size_t nv = pos.size() / 3;
      if (nv > 0xFFFFFFFEull) fail(c.file, where + ": more than 2^32-2 vertices");
      std::vector<uint32_t> seq;
      if (prim.indices >= 0) {
        seq = read_accessor<uint32_t>(
            c, where + " indices", prim.indices, TINYGLTF_TYPE_SCALAR, 1,
            {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
             TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
            [](double v, size_t) { return static_cast<uint32_t>(v); });
        for (size_t i = 0; i < seq.size(); ++i)
          if (seq[i] >= nv)
            fail(c.file, where + ": index " + std::to_string(seq[i]) + " out of range (" + std::to_string(nv) +
                             " vertices) at indices element " + std::to_string(i));
      } else {
        seq.resize(nv);
        for (size_t i = 0; i < nv; ++i) seq[i] = static_cast<uint32_t>(i);
      }
      assemble(c, where, prim.mode, seq, tri);
    }
    const size_t nv = pos.size() / 3;
    for (size_t v = 0; v < nv; ++v)
      if (!std::isfinite(pos[3 * v]) || !std::isfinite(pos[3 * v + 1]) || !std::isfinite(pos[3 * v + 2]))
        fail(c.file, where + ": POSITION of vertex " + std::to_string(v) + " is not finite");

    // Keep only the vertices this primitive's triangles use (primitives often
    // share one large POSITION accessor).
    compact.assign(nv, UINT32_MAX);
    for (uint32_t& i : tri) {
      if (compact[i] == UINT32_MAX) {
        if (out.positions.size() / 3 >= 0xFFFFFFFEull) fail(c.file, where + ": mesh has more than 2^32-2 vertices");
        compact[i] = static_cast<uint32_t>(out.positions.size() / 3);
        out.positions.insert(out.positions.end(), {pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]});
      }
      out.indices.push_back(compact[i]);
    }
  }
  return out;
}

// ---- [SECTION] hierarchy ---------------------------------------------------

glm::dmat4 local_matrix(const Ctx& c, int n) {
  const tinygltf::Node& node = c.model.nodes[size_t(n)];
  const std::string where = "node " + std::to_string(n);
  auto finite = [&](const std::vector<double>& v, const char* what) {
    for (double d : v)
      if (!std::isfinite(d)) fail(c.file, where + ": " + what + " has a non-finite value");
  };
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16)
      fail(c.file, where + ": matrix has " + std::to_string(node.matrix.size()) + " values, expected 16");
    finite(node.matrix, "matrix");
    return glm::make_mat4(node.matrix.data());  // column-major, as glTF
  }
  glm::dmat4 m(1.0);
  if (!node.translation.empty()) {
    if (node.translation.size() != 3) fail(c.file, where + ": translation must have 3 values");
    finite(node.translation, "translation");
    m = glm::translate(glm::dmat4(1.0), glm::dvec3(node.translation[0], node.translation[1], node.translation[2]));
  }
  if (!node.rotation.empty()) {
    if (node.rotation.size() != 4) fail(c.file, where + ": rotation must have 4 values");
    finite(node.rotation, "rotation");
    glm::dquat q(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);  // glTF: x, y, z, w
    const double len = glm::length(q);
    if (!(len > 1e-12)) fail(c.file, where + ": rotation quaternion has zero length");
    m = m * glm::mat4_cast(q / len);
  }
  if (!node.scale.empty()) {
    if (node.scale.size() != 3) fail(c.file, where + ": scale must have 3 values");
    finite(node.scale, "scale");
    m = glm::scale(m, glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
  }
  return m;
}

}  // namespace

void parse_gltf(const std::string& file, const fs::path& path, std::span<const uint8_t> bytes, ImportSink& sink) {
  const tinygltf::Model model = load_model(file, path, bytes);
  const Ctx c{file, model, bytes.size()};

  // Extensions that change how geometry is stored must be understood.
  static const std::set<std::string> kGeometryExtensionsOk = {"KHR_draco_mesh_compression", "KHR_mesh_quantization"};
  for (const std::string& e : model.extensionsRequired) {
    const bool cosmetic = e.rfind("KHR_materials_", 0) == 0 || e.rfind("KHR_texture_", 0) == 0 ||
                          e == "KHR_lights_punctual" || e.rfind("EXT_texture_", 0) == 0;
    if (!cosmetic && !kGeometryExtensionsOk.count(e))
      fail(file, "requires extension " + e + ", which this importer does not support");
  }

  // Roots: the default scene, else every node that is nobody's child.
  const size_t nn = model.nodes.size();
  std::vector<int> parents(nn, 0);
  for (size_t n = 0; n < nn; ++n)
    for (int ch : model.nodes[n].children) {
      if (ch < 0 || size_t(ch) >= nn)
        fail(file, "node " + std::to_string(n) + ": child " + std::to_string(ch) + " does not exist (" +
                       std::to_string(nn) + " nodes)");
      if (++parents[size_t(ch)] > 1) fail(file, "node " + std::to_string(ch) + " has more than one parent");
    }
  std::vector<int> roots;
  if (model.defaultScene >= 0 || !model.scenes.empty()) {
    const int s = model.defaultScene >= 0 ? model.defaultScene : -1;
    if (s >= 0 && size_t(s) >= model.scenes.size())
      fail(file, "default scene " + std::to_string(s) + " does not exist (" + std::to_string(model.scenes.size()) +
                     " scenes)");
    if (s >= 0) roots = model.scenes[size_t(s)].nodes;
  }
  if (roots.empty() && model.defaultScene < 0)
    for (size_t n = 0; n < nn; ++n)
      if (parents[n] == 0) roots.push_back(static_cast<int>(n));
  for (int r : roots)
    if (r < 0 || size_t(r) >= nn)
      fail(file, "scene node " + std::to_string(r) + " does not exist (" + std::to_string(nn) + " nodes)");

  // Depth-first, children in order: the object order (ids) is the document
  // order of the tree. Count mesh nodes and mesh uses first (progress, cache).
  std::vector<int> order;
  {
    std::vector<char> seen(nn, 0);
    std::vector<int> stack(roots.rbegin(), roots.rend());
    while (!stack.empty()) {
      const int n = stack.back();
      stack.pop_back();
      if (seen[size_t(n)]) fail(file, "node " + std::to_string(n) + " is reached twice (glTF nodes must form trees)");
      seen[size_t(n)] = 1;
      order.push_back(n);
      const auto& ch = model.nodes[size_t(n)].children;
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
    }
  }
  std::vector<uint32_t> uses(model.meshes.size(), 0);
  uint32_t mesh_nodes = 0;
  for (int n : order) {
    const int m = model.nodes[size_t(n)].mesh;
    if (m < 0) continue;
    if (size_t(m) >= model.meshes.size())
      fail(file, "node " + std::to_string(n) + ": mesh " + std::to_string(m) + " does not exist (" +
                     std::to_string(model.meshes.size()) + " meshes)");
    ++uses[size_t(m)];
    ++mesh_nodes;
  }

  // World matrices in the same depth-first order, then one object per node
  // with a mesh. Meshes used by several nodes are decoded once and kept
  // until their last use.
  std::vector<glm::dmat4> world(nn, glm::dmat4(1.0));
  std::vector<int> parent_of(nn, -1);
  for (size_t n = 0; n < nn; ++n)
    for (int ch : model.nodes[n].children) parent_of[size_t(ch)] = static_cast<int>(n);
  std::map<int, LocalMesh> cache;
  ProgressThrottle progress(sink);
  const std::string short_name = path.filename().string();
  uint32_t done = 0;
  for (int n : order) {
    const int p = parent_of[size_t(n)];
    world[size_t(n)] = (p >= 0 ? world[size_t(p)] : glm::dmat4(1.0)) * local_matrix(c, n);
    const tinygltf::Node& node = model.nodes[size_t(n)];
    if (node.mesh < 0) continue;
    ++done;
    if (progress.due() || done == mesh_nodes)
      progress(short_name + ": node " + std::to_string(done) + "/" + std::to_string(mesh_nodes), done == mesh_nodes);

    auto it = cache.find(node.mesh);
    if (it == cache.end()) it = cache.emplace(node.mesh, build_mesh(c, node.mesh)).first;
    const LocalMesh& local = it->second;
    sink.skipped_primitives += local.skipped;

    const glm::dmat4& M = world[size_t(n)];
    ParsedMesh mesh;
    mesh.positions.resize(local.positions.size());
    for (size_t v = 0; v < local.positions.size() / 3; ++v) {
      const glm::dvec4 w = M * glm::dvec4(local.positions[3 * v], local.positions[3 * v + 1],
                                          local.positions[3 * v + 2], 1.0);
      for (int k = 0; k < 3; ++k) {
        const float f = static_cast<float>(w[k]);
        if (!std::isfinite(f))
          fail(file, "node " + std::to_string(n) + ": vertex " + std::to_string(v) +
                         " is not finite after the node transform");
        mesh.positions[3 * v + k] = f;
      }
    }
    mesh.indices = local.indices;
    if (--uses[size_t(node.mesh)] == 0) cache.erase(it);

    std::string name = node.name;
    if (name.empty()) name = model.meshes[size_t(node.mesh)].name;
    if (name.empty()) name = "node" + std::to_string(n);
    if (mesh.indices.empty()) {
      sink.notes.push_back("node " + std::to_string(n) + " (" + name + "): mesh without triangles, no object");
      continue;
    }
    sink.add_object(name, mesh);
  }
  if (roots.empty() && nn > 0) sink.notes.push_back("the default scene has no nodes");
}

}  // namespace data_tools::import_detail
