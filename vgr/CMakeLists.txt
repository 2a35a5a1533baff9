# vgr: scene package reader, chunk hierarchy, culling, streaming, dynamic and
# deformable objects (docs/architecture.md §5-6).
find_package(draco REQUIRED)
# OpenSubdiv for deformables (cmake/SsdfDependencies.cmake: Debian pitfall).
ssdf_find_opensubdiv()

# Every src/*.cpp (package, codec, dynamics, culling, residency, streaming,
# render path) and the GL seam in src/gl/ (CONTRIBUTING.md).
file(GLOB VGR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/gl/*.cpp)
add_library(vgr ${VGR_SOURCES})
add_library(vgr::vgr ALIAS vgr)
target_include_directories(vgr PUBLIC include PRIVATE ${OSD_INCLUDE_DIR})
target_link_libraries(vgr
  PUBLIC glm::glm ssdf::ssdf
  PRIVATE protocol::protocol nlohmann_json::nlohmann_json draco::draco ${OSD_CPU_LIBRARY})
