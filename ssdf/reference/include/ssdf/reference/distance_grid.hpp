// ssdf/reference/distance_grid.hpp — the package's OpenVDB unsigned distance grid,
// query side (docs/architecture.md §6 `distance.vdb`). Baked by `ssdf-data
// bake-vdb` (data_tools/vdb_bake.hpp): the distance from every voxel centre
// of a narrow band around the static geometry (optionally without some
// objects) to the nearest triangle.
//
// Use: a fast approximate backend for world-space point queries and the
// "VDB" baseline of the evaluation (sample the environment grid at the
// visible points of the query object). Accuracy: trilinear interpolation of
// a 1-Lipschitz function from voxel-centre samples is off by at most the
// distance to the farthest cell corner weighted by the interpolation weights,
// <= sqrt(3)/2 voxel at a cell centre, so |sample - exact| <= one voxel inside
// the band (tests/data_tools/test_vdb.cpp checks it against Embree).
//
// File contract (distance_grid_format.hpp, shared with the baker): one openvdb::FloatGrid
// named kDistanceGridName, linear transform with cubic voxels, world units
// metres, metadata kGridMetaBand (float, metres: the band within which values
// are valid), kGridMetaVoxel (float), kGridMetaExcluded (string, comma-
// separated object ids left out), kGridMetaFormat (int32 = 1).
//
// Threading: after open(), every const member may be called from any thread.
#pragma once

#include <ssdf/reference/distance_grid_format.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace ssdf {

// A missing, unreadable or malformed grid file; the message names the file
// and the defect.
class DistanceGridError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DistanceGridInfo {
  std::filesystem::path file;
  float voxel_m = 0.0f;                    // voxel edge, metres
  float band_m = 0.0f;                     // samples >= band_m are reported +inf
  std::vector<uint32_t> excluded_objects;  // ids left out at bake time
  uint64_t active_voxels = 0;
  uint64_t memory_bytes = 0;               // in-core size of the tree
  glm::vec3 bounds_min{0.0f}, bounds_max{0.0f};  // world box of the active voxels
};

class DistanceGrid {
 public:
  DistanceGrid();
  ~DistanceGrid();
  DistanceGrid(DistanceGrid&&) noexcept;
  DistanceGrid& operator=(DistanceGrid&&) noexcept;
  DistanceGrid(const DistanceGrid&) = delete;
  DistanceGrid& operator=(const DistanceGrid&) = delete;

  // Reads the grid. Throws DistanceGridError("<file>: <defect>").
  static DistanceGrid open(const std::filesystem::path& vdb_file);

  explicit operator bool() const { return impl_ != nullptr; }
  const DistanceGridInfo& info() const;

  // Unsigned distance (metres) at a world point, trilinear
  // (openvdb::tools::BoxSampler); +inf where the value is >= band_m (outside
  // the narrow band) or the point is not finite.
  float sample(const glm::vec3& world) const;
  // Batch form; threads 0 = all cores.
  std::vector<float> sample(std::span<const glm::vec3> world, int threads = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ssdf
