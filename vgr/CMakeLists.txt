# vgr: the visibility-guided renderer (docs/architecture.md §5): culling,
# residency, streaming, dynamics, the visibility pass, SceneRenderer and its
# stats, and the in-process renderer ssdf-render. The package format it reads
# is its own target, vgr::format (format/), which needs no GL.
add_subdirectory(format)

# Every src/*.cpp and the GL seam in src/gl/ (CONTRIBUTING.md).
file(GLOB VGR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/gl/*.cpp)
add_library(vgr ${VGR_SOURCES})
add_library(vgr::vgr ALIAS vgr)
target_include_directories(vgr PUBLIC include)
find_package(TBB REQUIRED)  # the clearance analysis' narrow phase, the ray capture's rows
find_package(embree 3 REQUIRED)  # the ray-cast capture (src/ray_scene.cpp, src/ray_capture.cpp)
target_link_libraries(vgr
  PUBLIC glm::glm vgr::format ssdf::ssdf ssdf::reference
  PRIVATE nlohmann_json::nlohmann_json TBB::tbb embree)

# The visibility pass's shaders (src/gl/visibility_pass.cpp), embedded like
# ssdf's (vgr::shaders) and validated at build time the way the runtime
# assembles them: after the #version line, ssdf's generated shader interface
# (ssdf/shader_interface.hpp), then the stages.
file(GLOB VGR_SHADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.vert
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.frag)
ssdf_embed_files(TARGET vgr NAMESPACE vgr::shaders FILES ${VGR_SHADERS})
include(ValidateGlsl)
ssdf_validate_glsl(TARGET vgr PROGRAM vgr_visibility_mesh
                   VERT shaders/visibility_mesh.vert FRAG shaders/visibility_empty.frag)
ssdf_validate_glsl(TARGET vgr PROGRAM vgr_visibility_box
                   VERT shaders/visibility_box.vert FRAG shaders/visibility_empty.frag)

# Offline renderer (docs/architecture.md §9): a thin main over SceneRenderer.
find_package(CLI11 CONFIG REQUIRED)
add_executable(ssdf-render tools/ssdf_render_main.cpp)
target_link_libraries(ssdf-render PRIVATE vgr nlohmann_json::nlohmann_json CLI11::CLI11)
