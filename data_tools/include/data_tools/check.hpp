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
// "bounds"}],"chunks":N,"triangles":N,"bounds":[[x,y,z],[x,y,z]]}.
std::string info_json(const vgr::Manifest& manifest);

}  // namespace data_tools
