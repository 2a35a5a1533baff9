// vgr/format/package.hpp — the scene package, format v1 (docs/architecture.md §6), read side.
//
// A package is a directory:
//   scene.json            manifest: format version, units, objects, chunk table,
//                         BVH hierarchy over chunks
//   chunks/NNNNNN.drc     Draco-compressed triangle meshes, one object each
//   deformable/*.json     optional OpenSubdiv control cages + animation
//   distance.vdb          optional OpenVDB unsigned distance grid
//
// Coordinates: world is right-handed, metres, +Y up. Chunk vertices are in
// *object* space; an object's `transform` (column-major 4x4) maps them to the
// world at rest (time 0). Chunk bounds are object-space; hierarchy bounds are
// world-space at rest.
//
// Errors: everything that comes from a file throws vgr::PackageError whose
// message names the file and the field or chunk at fault. Nothing here asserts
// on file bytes (CONTRIBUTING.md).
#pragma once

#include <glm/glm.hpp>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace vgr {

inline constexpr int kPackageFormatVersion = 1;
inline constexpr const char* kManifestName = "scene.json";

// Axis-aligned box; empty() until something is added.
struct Aabb {
  glm::vec3 min{std::numeric_limits<float>::infinity()};
  glm::vec3 max{-std::numeric_limits<float>::infinity()};

  bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
  void add(const glm::vec3& p) { min = glm::min(min, p); max = glm::max(max, p); }
  void add(const Aabb& b) { if (!b.empty()) { add(b.min); add(b.max); } }
  glm::vec3 center() const { return 0.5f * (min + max); }
  glm::vec3 extent() const { return empty() ? glm::vec3(0.0f) : max - min; }
  // Box grown by r on every side (the relevance test dilates by D).
  Aabb dilated(float r) const { return empty() ? *this : Aabb{min - glm::vec3(r), max + glm::vec3(r)}; }
  bool contains(const glm::vec3& p, float slack = 0.0f) const {
    return glm::all(glm::greaterThanEqual(p, min - slack)) && glm::all(glm::lessThanEqual(p, max + slack));
  }
  bool contains(const Aabb& b, float slack = 0.0f) const {
    return b.empty() || (contains(b.min, slack) && contains(b.max, slack));
  }
  // World box of this box under an affine transform (all 8 corners).
  Aabb transformed(const glm::mat4& m) const;
};

enum class ObjectKind : uint8_t { Static, Dynamic, Deformable };
const char* to_string(ObjectKind kind);
// Throws std::invalid_argument for an unknown name.
ObjectKind object_kind_from_string(const std::string& name);

// Where an object came from in the source model, so that a finding points
// back at the element (docs/architecture.md §6). Every field is optional
// (empty = unknown) and printable UTF-8 without control characters:
//   id     the stable identifier: IFC GlobalId, STEP product path
//          ("Robot/Arm:2/Bracket", "#solid2" appended when a part holds
//          several solids)
//   name   the element's own name: IFC Name, STEP product name
//   cls    what it is in the source: IFC class ("IfcWall"), "STEP solid",
//          "STEP shell", "STEP faces"
//   path   its place in the source hierarchy: IFC site/building/storey
//          ("Site/Building A/Level 1"), STEP parent assembly path
// JSON: "source_id", "source_name", "source_class", "source_path" on the
// object, each written only when non-empty.
struct ObjectSource {
  std::string id;
  std::string name;
  std::string cls;
  std::string path;
  bool empty() const { return id.empty() && name.empty() && cls.empty() && path.empty(); }
};

// Up-axis conversion applied at import (Manifest::up_axis_conversion).
enum class UpAxisConversion : uint8_t {
  None,      // the source was +Y up (or has no convention and was kept as is)
  ZUpToYUp,  // the source was +Z up: rotated -90 deg about +X, (x, y, z) -> (x, z, -y)
};
const char* to_string(UpAxisConversion conversion);  // "none", "z_up_to_y_up"
// Throws std::invalid_argument for an unknown name.
UpAxisConversion up_axis_conversion_from_string(const std::string& name);

struct ObjectInfo {
  uint32_t id = 0;                 // >= 1; 0 means "no object" everywhere
  std::string name;
  ObjectSource source;             // optional, see ObjectSource
  ObjectKind kind = ObjectKind::Static;
  glm::mat4 transform{1.0f};       // object -> world at rest
  Aabb bounds;                     // world-space at rest
  uint64_t triangles = 0;
  std::vector<uint32_t> chunks;    // indices into Manifest::chunks
  std::string deformable;          // relative path of the cage file, kind == Deformable
  std::string motion;              // relative path of the rigid motion file, kind == Dynamic
};

struct ChunkInfo {
  uint32_t index = 0;
  std::string file;                // relative to the package directory
  uint32_t object_id = 0;
  Aabb bounds;                     // object-space, of the decoded vertices
  uint32_t triangles = 0;          // as decoded
  uint32_t vertices = 0;           // as decoded
  uint64_t bytes = 0;              // size of the .drc file
  int position_bits = 0;           // Draco quantisation bits
  float max_error_m = 0.0f;        // bound on |decoded - original| per vertex (metres)
};

// Binary BVH over chunks (world space at rest). Leaves reference a contiguous
// range of Manifest::leaf_chunks; inner nodes have two children.
struct HierarchyNode {
  Aabb bounds;
  int32_t left = -1, right = -1;   // child node indices, -1 for a leaf
  uint32_t first = 0, count = 0;   // leaf: range in Manifest::leaf_chunks
  bool leaf() const { return left < 0; }
};

struct Manifest {
  int format_version = kPackageFormatVersion;
  std::string generator;
  Aabb bounds;                     // world-space at rest
  uint64_t triangles = 0;
  uint64_t dropped_degenerate_triangles = 0;  // removed at import (see data_tools)
  float max_error_m = 0.0f;        // worst per-chunk quantisation bound
  // Source model facts (all optional, absent in older packages):
  // tessellation_error_m is the chordal deviation bound of the tessellation
  // that made the triangles from curved source geometry (STEP B-rep, IFC
  // swept solids), 0 for mesh inputs; the total error of a stored vertex
  // position against the source surface is tessellation_error_m +
  // max_error_m. source_format names the input ("STEP AP214", "IFC4"),
  // source_units its length unit ("millimetre"), up_axis_conversion what
  // the importer did to make the world +Y up.
  float tessellation_error_m = 0.0f;
  std::string source_format;
  std::string source_units;
  UpAxisConversion up_axis_conversion = UpAxisConversion::None;
  std::vector<ObjectInfo> objects; // sorted by id, ids 1..N
  std::vector<ChunkInfo> chunks;   // chunk i has index i
  std::vector<HierarchyNode> hierarchy;  // node 0 is the root (empty if no chunks)
  std::vector<uint32_t> leaf_chunks;     // chunk indices, grouped by leaf
  std::string distance_grid;       // relative path of distance.vdb, or empty

  const ObjectInfo* find_object(uint32_t id) const;
};

// A decoded chunk: positions xyz (object space), triangle list indices.
struct ChunkMesh {
  std::vector<float> positions;    // 3 floats per vertex
  std::vector<uint32_t> indices;   // 3 per triangle
  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
};

class PackageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses and validates a manifest (field types, ranges, cross references:
// object ids unique and 1..N, chunk->object links, hierarchy covering every
// chunk exactly once). Throws PackageError naming the file and field.
Manifest parse_manifest(const std::string& json_text, const std::string& file_name = kManifestName);
std::string serialize_manifest(const Manifest& manifest);

// Draco codec for one chunk (the only place that knows Draco's API).
// encode: quantises positions with `position_bits` (1..30).
std::vector<uint8_t> encode_chunk(const ChunkMesh& mesh, int position_bits, int encode_speed = 5,
                                  int decode_speed = 5);
// decode: throws PackageError("<what>: ...") on corrupt data or bad indices.
ChunkMesh decode_chunk(std::span<const uint8_t> bytes, const std::string& what);

// Quantisation bits needed so that every coordinate lands within max_error_m
// (Euclidean) of its original, for a chunk whose largest side is extent_m:
// Draco's grid step is extent / (2^bits - 1), the worst error half a step per
// axis, so error = sqrt(3)/2 * step. Returns bits in [1, 30].
int position_bits_for(float extent_m, float max_error_m);
float quantisation_error_bound(float extent_m, int position_bits);

// An opened package. Thread-safe for concurrent load_chunk() calls.
class Package {
 public:
  // Reads and validates scene.json. Throws PackageError.
  static Package open(const std::filesystem::path& dir);

  const Manifest& manifest() const { return manifest_; }
  const std::filesystem::path& dir() const { return dir_; }
  // Reads + decodes chunk i and checks it against the chunk table (counts,
  // index range, bounds within max_error). Throws PackageError.
  ChunkMesh load_chunk(uint32_t index) const;
  // Raw bytes of chunk i (the streaming path decodes on its own workers).
  std::vector<uint8_t> read_chunk_bytes(uint32_t index) const;
  // Checks a decoded mesh against the table entry of chunk i.
  void verify_chunk(uint32_t index, const ChunkMesh& mesh) const;

 private:
  std::filesystem::path dir_;
  Manifest manifest_;
};

// Reads a whole file; throws PackageError naming it.
std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path);
// The same, as text (manifests, cameras, paths, specs).
std::string read_text_file(const std::filesystem::path& path);

}  // namespace vgr
