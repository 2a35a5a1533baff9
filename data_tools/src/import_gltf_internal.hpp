// Private to the glTF 2.0 importer: what its parts share. The container
// (import_gltf_container.cpp) yields a tinygltf::Model; primitives
// (import_gltf_mesh.cpp, Draco in import_gltf_draco.cpp) become LocalMeshes;
// the node walk (import_gltf.cpp) places them. Spec references: see
// import_gltf.cpp.
#pragma once

#include "import_internal.hpp"

// Must match import_tinygltf.cpp: these change inline code in the header.
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace data_tools::import_detail::gltf {

// The model being imported, for error messages and bounds.
struct Ctx {
  const std::string& file;
  const tinygltf::Model& model;
  size_t file_bytes;  // bounds data that no bytes back (sparse accessors)
};

// One glTF mesh in mesh space: all its triangle primitives, compacted.
struct LocalMesh {
  std::vector<float> positions;   // mesh space
  std::vector<uint32_t> indices;  // triangle list
  uint64_t skipped = 0;           // point/line primitives
};

// Container: GLB header checks, JSON pre-pass (depth limit, images dropped,
// Draco fix-up), tinygltf load. Every defect is an ImportError naming `file`.
tinygltf::Model load_model(const std::string& file, const std::filesystem::path& path, std::span<const uint8_t> bytes);

// Bytes [offset, offset + stride*(count-1) + elem) of bufferView `view`,
// checked against the view and the view against its buffer. Returns the
// first element; `stride` is the view's byteStride for vertex attributes,
// else tightly packed.
const uint8_t* checked_elements(const Ctx& c, const std::string& where, int view, size_t offset, size_t count,
                                size_t elem, bool vertex_attribute, size_t& stride);

// Mesh `mesh_index` (in range): POSITION + indices or Draco per primitive,
// modes turned into triangle lists, point/line primitives counted as skipped.
LocalMesh build_mesh(const Ctx& c, int mesh_index);

// KHR_draco_mesh_compression of one primitive (`ext`, the extension object)
// decoded into a triangle list, every reference checked first.
void decode_draco(const Ctx& c, const std::string& where, const tinygltf::Value& ext, std::vector<float>& positions,
                  std::vector<uint32_t>& triangles);

}  // namespace data_tools::import_detail::gltf
