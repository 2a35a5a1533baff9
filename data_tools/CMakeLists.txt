# data_tools: importers, factory generator, package writer, check, VDB bake
# (DESIGN §6, §9). ssdf-data is a thin main over this library.

# Pitfall (DESIGN §8): Debian's OpenSubdivConfig.cmake names static libraries
# it does not ship, so find the CPU library directly.
find_path(OSD_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
find_library(OSD_CPU_LIBRARY osdCPU REQUIRED)

# OpenVDB's FindOpenVDB module (Debian ships it, not a config file; it needs
# libboost-iostreams-dev, DESIGN §8). Only src/vdb_bake.cpp includes it.
find_path(DATA_TOOLS_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/lib/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB
  REQUIRED NO_DEFAULT_PATH)
list(APPEND CMAKE_MODULE_PATH ${DATA_TOOLS_OPENVDB_MODULE_DIR})
# Pitfall: FindOpenVDB.cmake does set(BUILD_SHARED_LIBS ON) in the caller's
# scope, which silently turns every later add_library() here into a shared
# library (and breaks linking the non-PIC static vgr): save and restore it.
set(DATA_TOOLS_SAVED_BUILD_SHARED_LIBS ${BUILD_SHARED_LIBS})
find_package(OpenVDB REQUIRED)
set(BUILD_SHARED_LIBS ${DATA_TOOLS_SAVED_BUILD_SHARED_LIBS})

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
