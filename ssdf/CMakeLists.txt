# ssdf: the GL core — headless EGL context, GL wrappers, A-buffer, SSDF
# kernels, colour map (docs/architecture.md §3, §4) — and, in reference/, the
# references the core is checked against (Embree ground truth, OpenVDB grid
# queries, accuracy metrics). ssdf includes nothing of ours.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)

file(GLOB SSDF_SHADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.comp
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.vert ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.frag
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.glsl)

file(GLOB SSDF_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ssdf ${SSDF_SOURCES})
add_library(ssdf::ssdf ALIAS ssdf)
target_include_directories(ssdf PUBLIC include)
target_link_libraries(ssdf
  PUBLIC glm::glm PkgConfig::EPOXY
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
if(SSDF_SHADERS)
  ssdf_embed_files(TARGET ssdf NAMESPACE ssdf::shaders FILES ${SSDF_SHADERS})
endif()

add_subdirectory(reference)
