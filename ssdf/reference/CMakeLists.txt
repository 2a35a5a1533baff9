# ssdf::reference — what the GL core is measured against
# (docs/architecture.md §2 "Geometric exact", §6 distance.vdb): the Embree
# ground truth (rays + point queries over the true triangles), the OpenVDB
# distance-grid queries and the accuracy metrics. CPU only.
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
# OpenVDB: only src/distance_grid.cpp includes it (cmake/SsdfDependencies.cmake).
ssdf_find_openvdb()

add_library(ssdf_reference
  src/groundtruth.cpp
  src/groundtruth_render.cpp
  src/closest_point.cpp
  src/distance_grid.cpp
  src/accuracy.cpp)
add_library(ssdf::reference ALIAS ssdf_reference)
target_include_directories(ssdf_reference PUBLIC include)
target_link_libraries(ssdf_reference
  PUBLIC ssdf::ssdf ssdf::distance_grid_format glm::glm
  PRIVATE embree OpenVDB::openvdb TBB::tbb Threads::Threads)

# The distance.vdb file contract (grid name, metadata keys), header only:
# the baker (data_tools) and the reader above share it without data_tools
# linking Embree or GL.
add_library(ssdf_distance_grid_format INTERFACE)
add_library(ssdf::distance_grid_format ALIAS ssdf_distance_grid_format)
target_include_directories(ssdf_distance_grid_format INTERFACE contract/include)
