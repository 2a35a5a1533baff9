# data_tools: importers, factory generator, package writer, check, VDB bake
# (docs/architecture.md §6, §9). ssdf-data is a thin main over this library.

# OpenSubdiv (factory cages) and OpenVDB (bake-vdb; only src/vdb_bake.cpp
# includes it): cmake/SsdfDependencies.cmake has the Debian pitfalls.
ssdf_find_opensubdiv()
ssdf_find_openvdb()

# Importers (src/import_*.cpp): tinygltf header-only (its implementation in
# src/import_tinygltf.cpp; Debian's libtinygltf.so is not linked) and libdraco
# for KHR_draco_mesh_compression, which import_gltf.cpp decodes itself.
find_package(draco REQUIRED)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)

file(GLOB DATA_TOOLS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(data_tools ${DATA_TOOLS_SOURCES})
add_library(data_tools::data_tools ALIAS data_tools)
target_include_directories(data_tools PUBLIC include PRIVATE ${OSD_INCLUDE_DIR} ${TINYGLTF_INCLUDE_DIR})
target_link_libraries(data_tools PRIVATE draco::draco)
target_link_libraries(data_tools
  PUBLIC vgr::vgr
  PRIVATE nlohmann_json::nlohmann_json ${OSD_CPU_LIBRARY} OpenVDB::openvdb Threads::Threads)

add_executable(ssdf-data tools/ssdf_data_main.cpp)
target_link_libraries(ssdf-data PRIVATE data_tools nlohmann_json::nlohmann_json)
