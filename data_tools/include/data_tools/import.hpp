// data_tools/import.hpp — `ssdf-data import` (DESIGN §6, §9).
//
// Formats by extension: .gltf/.glb (glTF 2.0, KHR_draco_mesh_compression,
// node transforms and hierarchy applied), .obj, .ply, .stl. Objects: one per
// glTF node with a mesh, one per OBJ `o`/`g` group, else one per input file;
// ids from 1 in input order. Geometry is converted to metres, +Y up.
#pragma once

#include <data_tools/package_writer.hpp>

#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace data_tools {

// A defect in an input file; the message names the file and the defect.
class ImportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ImportOptions {
  WriterOptions writer;   // chunk size, --max-error-mm, overwrite
};

struct ImportReport {
  uint32_t objects = 0;
  uint64_t triangles_in = 0;       // triangles read from the inputs
  uint64_t triangles_written = 0;  // stored (after dropping degenerate ones)
  uint64_t dropped_degenerate = 0;
  uint32_t chunks = 0;
};

// Imports all inputs into one package at `out`. Throws ImportError (bad
// input) or std::runtime_error (I/O); nothing is left at `out` on failure.
// progress(message) is called with human-readable progress lines.
ImportReport import_files(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& out,
                          const ImportOptions& options,
                          const std::function<void(const std::string&)>& progress = {});

}  // namespace data_tools
