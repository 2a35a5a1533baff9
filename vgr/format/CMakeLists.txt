# vgr::format — the scene package and the render output files
# (docs/architecture.md §6, §9): manifest, Draco chunk codec, motion and
# deformable specs (with their OpenSubdiv cage refinement: what a spec means
# at time t), .npy / PNG / stats.json output folder with one atomic writer,
# and the render options of the command-line tools (one CLI11 binder).
# No GL, no Embree: data_tools, the fuzzers, vgr, server and client use it.
find_package(draco REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
ssdf_find_opensubdiv()

add_library(vgr_format
  src/package.cpp
  src/chunk_codec.cpp
  src/dynamics.cpp
  src/png.cpp
  src/render_files.cpp
  src/render_options.cpp)
add_library(vgr::format ALIAS vgr_format)
target_include_directories(vgr_format PUBLIC include PRIVATE ${OSD_INCLUDE_DIR})
target_link_libraries(vgr_format
  PUBLIC glm::glm
  PRIVATE nlohmann_json::nlohmann_json draco::draco ${OSD_CPU_LIBRARY} CLI11::CLI11)
ssdf_fuzz_instrument(vgr_format)
