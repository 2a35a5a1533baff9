# ssdf: the GL core — headless EGL context, GL wrappers, A-buffer, SSDF
# kernels, colour map (docs/architecture.md §3, §4) — and, in reference/, the
# references the core is checked against (Embree ground truth, OpenVDB grid
# queries, accuracy metrics). ssdf includes nothing of ours.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)

file(GLOB SSDF_SHADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.comp
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.vert ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.frag
     ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.glsl)

# The shader interface (include/ssdf/shader_interface.hpp: bindings, units,
# status words, constants, std430 structs) as GLSL #defines, written at build
# time by a host tool compiled from the same table, embedded with the
# shaders and put after the #version line of every program, at run time
# (src/gl.cpp) and by the validation below (ValidateGlsl.cmake).
add_executable(ssdf-shader-interface tools/write_shader_interface_glsl.cpp src/shader_interface_glsl.cpp)
target_include_directories(ssdf-shader-interface PRIVATE include)
set_target_properties(ssdf-shader-interface PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set(SSDF_SHADER_INTERFACE_GLSL ${CMAKE_CURRENT_BINARY_DIR}/generated/shader_interface.glsl)
add_custom_command(
  OUTPUT ${SSDF_SHADER_INTERFACE_GLSL}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/generated
  COMMAND ssdf-shader-interface ${SSDF_SHADER_INTERFACE_GLSL}
  DEPENDS ssdf-shader-interface
  COMMENT "Generating shader_interface.glsl"
  VERBATIM)
add_custom_target(ssdf_shader_interface_glsl DEPENDS ${SSDF_SHADER_INTERFACE_GLSL})
set_property(GLOBAL PROPERTY SSDF_SHADER_INTERFACE_GLSL ${SSDF_SHADER_INTERFACE_GLSL})

file(GLOB SSDF_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ssdf ${SSDF_SOURCES})
add_library(ssdf::ssdf ALIAS ssdf)
target_include_directories(ssdf PUBLIC include)
find_package(TBB REQUIRED)  # the grid kernel's octree build on every core (src/grid_octree.cpp)
target_link_libraries(ssdf
  PUBLIC glm::glm PkgConfig::EPOXY
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads TBB::tbb)
ssdf_embed_files(TARGET ssdf NAMESPACE ssdf::shaders FILES ${SSDF_SHADERS} ${SSDF_SHADER_INTERFACE_GLSL})

# Every program the runtime builds from these files, stage by stage, with the
# defines of each variant that changes the code (ValidateGlsl.cmake): a shader
# error fails the build. Keep in step with the program builders in src/.
include(ValidateGlsl)
set(_sh shaders)
# Kernels (kernel_programs.cpp, kernel_subpixel.cpp): common.glsl and
# kernel_common.glsl first; a PoolProgram in both pool variants (texture
# views: FRAG_TEXTURES after its own defines; SSBOs).
function(_ssdf_kernel_glsl name)
  cmake_parse_arguments(K "POOL" "" "DEFINES;SOURCES" ${ARGN})
  set(srcs ${_sh}/common.glsl ${_sh}/kernel_common.glsl ${K_SOURCES})
  if(K_POOL)
    ssdf_validate_glsl(TARGET ssdf PROGRAM ${name}.textures DEFINES ${K_DEFINES} FRAG_TEXTURES COMP ${srcs})
    ssdf_validate_glsl(TARGET ssdf PROGRAM ${name}.ssbo DEFINES ${K_DEFINES} COMP ${srcs})
  else()
    ssdf_validate_glsl(TARGET ssdf PROGRAM ${name} DEFINES ${K_DEFINES} COMP ${srcs})
  endif()
endfunction()
_ssdf_kernel_glsl(kernel_sample_random POOL DEFINES KERNEL_RANDOM SOURCES ${_sh}/kernel_sample.comp)
_ssdf_kernel_glsl(kernel_sample_halton POOL DEFINES KERNEL_HALTON SOURCES ${_sh}/kernel_sample.comp)
_ssdf_kernel_glsl(kernel_exact POOL SOURCES ${_sh}/kernel_exact.comp)
_ssdf_kernel_glsl(kernel_grid POOL SOURCES ${_sh}/kernel_grid_common.glsl ${_sh}/kernel_grid.comp)
_ssdf_kernel_glsl(kernel_grid_naive POOL DEFINES GRID_NAIVE
                  SOURCES ${_sh}/kernel_grid_common.glsl ${_sh}/kernel_grid.comp)
_ssdf_kernel_glsl(kernel_grid_tree SOURCES ${_sh}/kernel_grid_tree.comp)
foreach(v IN ITEMS POINTS COUNT SCATTER)
  string(TOLOWER ${v} lv)
  _ssdf_kernel_glsl(kernel_grid_build_${lv} POOL DEFINES GRID_${v}
                    SOURCES ${_sh}/kernel_grid_common.glsl ${_sh}/kernel_grid_build.comp)
endforeach()
_ssdf_kernel_glsl(kernel_directed POOL SOURCES ${_sh}/kernel_directed.comp)
_ssdf_kernel_glsl(kernel_directed_cone POOL DEFINES DIRECTED_CONE SOURCES ${_sh}/kernel_directed.comp)
_ssdf_kernel_glsl(kernel_xray POOL SOURCES ${_sh}/kernel_xray.comp)
_ssdf_kernel_glsl(kernel_xray_back POOL DEFINES XRAY_BACK SOURCES ${_sh}/kernel_xray.comp)
_ssdf_kernel_glsl(kernel_subpixel POOL SOURCES ${_sh}/kernel_subpixel.comp)
_ssdf_kernel_glsl(kernel_subpixel_triangles POOL DEFINES SUBPIXEL_TRIANGLES SOURCES ${_sh}/kernel_subpixel.comp)
# A-buffer capture (abuffer_core.cpp GeometryProgram: visible.vert, then
# abuffer_common.glsl + the fragment stage, ABUF_FRAGMENT_STAGE first), with
# and without triangle references (CaptureCore::triangle_defines;
# abuffer_common.glsl picks the refs' bindings by CAPTURE_FILL).
function(_ssdf_capture_glsl name frag)
  ssdf_validate_glsl(TARGET ssdf PROGRAM ${name} DEFINES ABUF_FRAGMENT_STAGE ${ARGN}
                     VERT ${_sh}/visible.vert FRAG ${_sh}/abuffer_common.glsl ${frag})
endfunction()
_ssdf_capture_glsl(abuffer_visible ${_sh}/visible.frag)
_ssdf_capture_glsl(abuffer_capture_count_hash ${_sh}/abuffer_capture.frag CAPTURE_COUNT_HASH)
_ssdf_capture_glsl(abuffer_capture_count ${_sh}/abuffer_capture.frag CAPTURE_COUNT)
_ssdf_capture_glsl(abuffer_capture_stencil ${_sh}/abuffer_capture.frag CAPTURE_STENCIL)
_ssdf_capture_glsl(abuffer_capture_stencil_tri ${_sh}/abuffer_capture.frag CAPTURE_STENCIL ABUF_TRIANGLES)
_ssdf_capture_glsl(abuffer_capture_list ${_sh}/abuffer_capture.frag CAPTURE_LIST ABUF_STATUS ABUF_POOL)
_ssdf_capture_glsl(abuffer_capture_list_tri ${_sh}/abuffer_capture.frag
                   CAPTURE_LIST ABUF_STATUS ABUF_POOL ABUF_TRIANGLES)
_ssdf_capture_glsl(abuffer_capture_fill ${_sh}/abuffer_capture.frag CAPTURE_FILL ABUF_STATUS ABUF_WRITE_FRAGMENTS)
_ssdf_capture_glsl(abuffer_capture_fill_tri ${_sh}/abuffer_capture.frag
                   CAPTURE_FILL ABUF_STATUS ABUF_WRITE_FRAGMENTS ABUF_TRIANGLES)
ssdf_validate_glsl(TARGET ssdf PROGRAM abuffer_fullscreen
                   VERT ${_sh}/abuffer_fullscreen.vert FRAG ${_sh}/abuffer_fullscreen.frag)
# A-buffer compute passes (make_compute: abuffer_common.glsl + the stage)
# and the prefix sum (prefix_sum.cpp).
function(_ssdf_abuf_compute_glsl name comp)
  ssdf_validate_glsl(TARGET ssdf PROGRAM ${name} DEFINES ${ARGN} COMP ${_sh}/abuffer_common.glsl ${comp})
endfunction()
foreach(tri IN ITEMS "" ABUF_TRIANGLES)
  set(sfx "")
  if(tri)
    set(sfx _tri)
  endif()
  _ssdf_abuf_compute_glsl(abuffer_stencil_gather${sfx} ${_sh}/abuffer_stencil_gather.comp ABUF_POOL ABUF_STATUS ${tri})
  _ssdf_abuf_compute_glsl(abuffer_list_count${sfx} ${_sh}/abuffer_list_count.comp ABUF_POOL ABUF_STATUS ${tri})
  _ssdf_abuf_compute_glsl(abuffer_list_count_verify${sfx} ${_sh}/abuffer_list_count.comp
                          ABUF_POOL ABUF_STATUS VERIFY ${tri})
endforeach()
_ssdf_abuf_compute_glsl(abuffer_list_copy ${_sh}/abuffer_list_copy.comp ABUF_POOL ABUF_WRITE_FRAGMENTS)
_ssdf_abuf_compute_glsl(abuffer_list_copy_tri ${_sh}/abuffer_list_copy.comp
                        ABUF_POOL ABUF_WRITE_FRAGMENTS ABUF_TRIANGLES)
_ssdf_abuf_compute_glsl(abuffer_triangles ${_sh}/abuffer_triangles.comp)
_ssdf_abuf_compute_glsl(prefix_sum_block ${_sh}/prefix_sum.comp ABUF_STATUS SCAN_BLOCK)
_ssdf_abuf_compute_glsl(prefix_sum_add ${_sh}/prefix_sum.comp ABUF_STATUS SCAN_ADD)

add_subdirectory(reference)
