// ssdf/reference/distance_grid_format.hpp — the file contract of a package's
// distance.vdb (docs/architecture.md §6), declared once for its writer
// (`ssdf-data bake-vdb`, data_tools/src/vdb_bake.cpp) and its reader
// (ssdf::DistanceGrid, distance_grid.hpp). Header only, no dependencies: the
// baker includes it without linking the references (Embree) or GL.
//
// One openvdb::FloatGrid named kDistanceGridName, linear transform with cubic
// voxels, world units metres, and the metadata below.
#pragma once

namespace ssdf {

inline constexpr const char* kDistanceGridFile = "distance.vdb";      // default file name in the package
inline constexpr const char* kDistanceGridName = "distance";          // the grid's name in the file
inline constexpr const char* kGridMetaBand = "ssdf_band_m";           // float, metres: values valid below it
inline constexpr const char* kGridMetaVoxel = "ssdf_voxel_m";         // float, metres: voxel edge
inline constexpr const char* kGridMetaExcluded = "ssdf_excluded_objects";  // string: comma-separated ids left out
inline constexpr const char* kGridMetaFormat = "ssdf_grid_format";    // int32 = kDistanceGridFormat
inline constexpr const char* kGridMetaTriangles = "ssdf_triangles";   // int64: triangles baked (informative)
inline constexpr int kDistanceGridFormat = 1;

}  // namespace ssdf
