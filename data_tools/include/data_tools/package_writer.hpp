// data_tools/package_writer.hpp — writes scene packages (format v1, docs/architecture.md §6).
//
// Usage: construct with the destination, add objects and their meshes (any
// size: meshes are split into spatially coherent chunks and encoded at once,
// so memory stays bounded by the largest single mesh handed in), then
// commit(). Everything is written into a temporary sibling directory that is
// renamed onto the destination only by commit(): a writer destroyed without
// commit() (an exception, a failed import) removes it, so a half-written
// package never exists under the destination name.
//
// Degenerate triangles (a repeated vertex index, or zero area in float) are
// dropped and counted in Manifest::dropped_degenerate_triangles: they have no
// surface, would never rasterise, and Draco's encoder drops them anyway.
// Triangles that collapse only after quantisation are dropped by Draco; the
// chunk table records the decoded counts, so the manifest always describes
// what is stored.
#pragma once

#include <vgr/format/package.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>

namespace data_tools {

struct WriterOptions {
  uint32_t chunk_triangles = 32768;   // target triangles per chunk (16k–64k)
  float max_error_m = 0.0001f;        // Draco quantisation bound (0.1 mm)
  std::string generator = "ssdf-data";
  bool overwrite = false;             // replace an existing destination
  int encode_speed = 5;               // Draco speed options (0 best .. 10 fastest)
  int decode_speed = 5;
};

class PackageWriter {
 public:
  // Throws std::runtime_error if the destination exists (and !overwrite) or
  // the temporary directory cannot be made.
  PackageWriter(std::filesystem::path destination, WriterOptions options);
  ~PackageWriter();  // removes the temporary directory unless committed
  PackageWriter(const PackageWriter&) = delete;
  PackageWriter& operator=(const PackageWriter&) = delete;

  // Returns the new object's id (1, 2, ... in call order).
  uint32_t add_object(const std::string& name, vgr::ObjectKind kind = vgr::ObjectKind::Static,
                      const glm::mat4& transform = glm::mat4(1.0f));
  // Adds triangles (object space) to an object; splits into chunks, encodes
  // and writes them now. Indices must be < positions.size()/3 and positions
  // finite: violations throw std::invalid_argument naming the index.
  void add_mesh(uint32_t object_id, std::span<const float> positions, std::span<const uint32_t> indices);
  // Extra file inside the package (e.g. "deformable/hose.json").
  void add_file(const std::string& relative_path, std::span<const uint8_t> bytes);
  void set_deformable(uint32_t object_id, const std::string& relative_path);
  void set_motion(uint32_t object_id, const std::string& relative_path);
  // Source-model identifiers of an object (vgr::ObjectSource). Control
  // characters become spaces and each field is cut to 4096 bytes at a UTF-8
  // boundary, so whatever a CAD file holds, the manifest stays valid.
  void set_source(uint32_t object_id, vgr::ObjectSource source);
  // Package-level source facts (vgr::Manifest::source_format ...).
  void set_source_model(const std::string& format, const std::string& units, vgr::UpAxisConversion up,
                        float tessellation_error_m);
  // Removes objects that received no triangles (declared before their
  // geometry was known, e.g. a CAD part whose tessellation came out empty)
  // and renumbers the rest 1..N in their order. Returns the ids removed
  // (old numbering). Call before commit().
  std::vector<uint32_t> drop_empty_objects();

  // Builds the hierarchy, writes scene.json, renames into place.
  const vgr::Manifest& commit();

  // Called after every chunk: (triangles written so far, chunks so far).
  std::function<void(uint64_t, uint32_t)> on_progress;

  const vgr::Manifest& manifest() const { return manifest_; }
  const std::filesystem::path& temp_dir() const { return temp_dir_; }

 private:
  void write_chunk(uint32_t object_id, const vgr::ChunkMesh& mesh);

  std::filesystem::path destination_;
  std::filesystem::path temp_dir_;
  WriterOptions options_;
  vgr::Manifest manifest_;
  bool committed_ = false;
};

// Splits triangle list `indices` into groups of at most max_triangles by
// recursive median split of triangle centroids along the longest axis
// (spatially coherent). Returns triangle index lists.
std::vector<std::vector<uint32_t>> split_spatially(std::span<const float> positions,
                                                   std::span<const uint32_t> indices,
                                                   uint32_t max_triangles);

// Builds the BVH over chunk world bounds (median split, leaves of up to
// leaf_size chunks). Fills manifest.hierarchy and manifest.leaf_chunks.
void build_hierarchy(vgr::Manifest& manifest, uint32_t leaf_size = 4);

}  // namespace data_tools
