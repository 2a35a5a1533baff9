# Finders for the two Debian packages whose CMake files need care
# (docs/architecture.md §8). Macros, so the variables and imported targets land in the
# calling folder's scope (CONTRIBUTING.md: find in the folder that needs it).

# Debian's OpenSubdivConfig.cmake names static libraries it does not ship:
# find the CPU library and headers directly. Sets OSD_INCLUDE_DIR, OSD_CPU_LIBRARY.
macro(ssdf_find_opensubdiv)
  find_path(OSD_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
  find_library(OSD_CPU_LIBRARY osdCPU REQUIRED)
endmacro()

# OpenVDB: Debian ships the FindOpenVDB module, not a config file; it needs
# libboost-iostreams-dev. It also does set(BUILD_SHARED_LIBS ON) in the
# caller's scope, which silently turns every later add_library() there into
# a shared library (and breaks linking the non-PIC static vgr): save and
# restore it. Provides OpenVDB::openvdb.
macro(ssdf_find_openvdb)
  find_path(SSDF_OPENVDB_MODULE_DIR FindOpenVDB.cmake
    PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/lib/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB
    REQUIRED NO_DEFAULT_PATH)
  list(APPEND CMAKE_MODULE_PATH ${SSDF_OPENVDB_MODULE_DIR})
  set(_ssdf_saved_build_shared_libs ${BUILD_SHARED_LIBS})
  find_package(OpenVDB REQUIRED)
  set(BUILD_SHARED_LIBS ${_ssdf_saved_build_shared_libs})
endmacro()
