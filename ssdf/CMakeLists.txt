# ssdf: headless EGL context, GL wrappers, A-buffer, SSDF kernels, colour
# maps, Embree ground truth (docs/architecture.md §2-4). Must not include server/ or protocol/.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(embree 3 REQUIRED)
# OpenVDB: only src/distance_grid.cpp includes it (cmake/SsdfDependencies.cmake).
ssdf_find_openvdb()

file(GLOB SSDF_SHADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.comp
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.vert ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.frag
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.glsl)

file(GLOB SSDF_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ssdf ${SSDF_SOURCES})
add_library(ssdf::ssdf ALIAS ssdf)
target_include_directories(ssdf PUBLIC include)
target_link_libraries(ssdf
  PUBLIC glm::glm PkgConfig::EPOXY
  PRIVATE embree OpenVDB::openvdb nlohmann_json::nlohmann_json Threads::Threads)
if(SSDF_SHADERS)
  ssdf_embed_files(TARGET ssdf NAMESPACE ssdf::shaders FILES ${SSDF_SHADERS})
endif()

# Offline renderer (docs/architecture.md §9): thin main over ssdf + vgr.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/ssdf_render_main.cpp)
  add_executable(ssdf-render tools/ssdf_render_main.cpp)
  target_link_libraries(ssdf-render PRIVATE ssdf vgr::vgr nlohmann_json::nlohmann_json)
endif()
