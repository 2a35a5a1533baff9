// glTF container: the GLB header (checked here, so that errors name the
// defect), a JSON pre-pass (nesting limit, images dropped, `indices` removed
// from Draco primitives) and the tinygltf load. Spec: Khronos glTF 2.0 §4.4
// (GLB), KHR_draco_mesh_compression README.
#include "import_gltf_internal.hpp"

#include <nlohmann/json.hpp>

#include <exception>

namespace data_tools::import_detail::gltf {

namespace {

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

}  // namespace

tinygltf::Model load_model(const std::string& file, const std::filesystem::path& path, std::span<const uint8_t> bytes) {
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

}  // namespace data_tools::import_detail::gltf
