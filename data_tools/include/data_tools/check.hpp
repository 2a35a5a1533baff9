// data_tools/check.hpp — `ssdf-data check` and `info` (docs/architecture.md §9).
#pragma once

#include <vgr/format/package.hpp>

#include <functional>
#include <string>

namespace data_tools {

struct CheckReport {
  uint64_t chunks = 0;
  uint64_t triangles = 0;
  uint64_t bytes = 0;
  uint64_t extra_files = 0;  // deformable cages, motion files, distance grid
};

// Opens the package, validates the manifest, decodes every chunk and checks
// it against the table (counts, indices, bounds within the quantisation
// bound), checks object bounds contain their chunks and every referenced file
// exists. Throws vgr::PackageError naming the first broken thing.
CheckReport check_package(const std::filesystem::path& dir,
                          const std::function<void(uint32_t done, uint32_t total)>& progress = {});

// The `info --json` document: {"objects":[{"id","name","kind","triangles",
// "bounds", and when known "source_id","source_name","source_class",
// "source_path"}],"chunks":N,"triangles":N,"bounds":[[x,y,z],[x,y,z]],
// "max_error_m","tessellation_error_m","up_axis_conversion", and when known
// "source_format","source_units"}.
std::string info_json(const vgr::Manifest& manifest);
// The human-readable `info` text: a summary line, the source model and its
// axis conversion, the error budget, one line per object with its source ids.
std::string info_text(const std::string& dir, const vgr::Manifest& manifest);

}  // namespace data_tools
