// data_tools/vdb_bake.hpp — `ssdf-data bake-vdb` (docs/architecture.md §6, §9):
// an OpenVDB unsigned distance grid of a package's static geometry, stored
// in the package as distance.vdb and named in scene.json (distance_grid).
//
// What is baked: every chunk of every *static* object (dynamic and deformable
// objects move, so they belong to no precomputed environment), decoded from
// Draco exactly as the renderer sees it, with the object transform applied,
// minus the objects in `exclude` (the environment a moving query object is
// checked against: bake without it, then sample at its points).
// openvdb::tools::meshToUnsignedDistanceField computes distances at voxel
// centres in a narrow band around the triangles; the band is widened by two
// voxels beyond band_m so that trilinear samples at distances < band_m never
// touch an inactive (background) voxel.
//
// File contract: ssdf/reference/distance_grid_format.hpp (one openvdb::FloatGrid,
// cubic voxels of voxel_m, metres, the metadata named there), shared with the
// reader ssdf::DistanceGrid.
//
// Atomicity: distance.vdb is written to a temporary file in the package and
// renamed; scene.json likewise (vgr::serialize_manifest). A failed bake
// leaves the package as it was.
#pragma once

#include <ssdf/reference/distance_grid_format.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace data_tools {

struct VdbBakeOptions {
  float voxel_m = 0.05f;               // voxel edge (metres); 50 mm keeps the default factory under 0.5 GB
  float band_m = 0.25f;                // distances < band_m are valid; choose >= the D you query with
  std::vector<uint32_t> exclude;       // object ids to leave out
  std::string file_name = ssdf::kDistanceGridFile;
  // Refuse bakes whose estimated voxel count (surface area x 2 band / voxel^3)
  // exceeds this (0 = no limit): a too-fine voxel on a big scene would
  // otherwise run the machine out of memory. Measured peak ~15 bytes per
  // active voxel (200k-triangle factory: 30 M voxels at 50 mm, 0.47 GB).
  uint64_t max_voxels = 400'000'000;
};

struct VdbBakeReport {
  std::filesystem::path file;          // the written grid
  uint32_t objects_baked = 0;
  uint32_t objects_excluded = 0;       // by `exclude`
  uint32_t objects_skipped = 0;        // dynamic / deformable
  uint64_t triangles = 0;
  uint64_t estimated_voxels = 0;
  uint64_t active_voxels = 0;
  uint64_t grid_bytes = 0;             // in-core tree size
  uint64_t file_bytes = 0;
  double decode_s = 0.0, convert_s = 0.0, write_s = 0.0, total_s = 0.0;
  uint64_t peak_rss_bytes = 0;         // getrusage(RUSAGE_SELF).ru_maxrss after the bake
};

// Throws vgr::PackageError for a broken package, std::invalid_argument for
// bad options (non-positive voxel/band, unknown excluded id, nothing left to
// bake, estimate over max_voxels), std::runtime_error for I/O failures.
// progress gets one-line messages ("decoded 12/40 chunks", "voxelising").
VdbBakeReport bake_vdb(const std::filesystem::path& package_dir, const VdbBakeOptions& options,
                       const std::function<void(const std::string&)>& progress = {});

}  // namespace data_tools
