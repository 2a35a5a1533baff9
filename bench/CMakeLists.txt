# Benchmarks: print tables, never assert on time (CONTRIBUTING.md).
find_package(CLI11 CONFIG REQUIRED)
file(GLOB SSDF_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src IN LISTS SSDF_BENCHES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE data_tools::data_tools vgr::vgr ssdf::ssdf CLI11::CLI11)
endforeach()
# Evaluation-only code of the accuracy harness (error maps, line plots): not
# part of the ssdf library, which renders but does not evaluate. Its text is
# drawn by ssdf's legend rasteriser (ssdf/raster_text.hpp).
add_library(bench_eval_support STATIC eval/plot.cpp)
target_link_libraries(bench_eval_support PUBLIC ssdf::ssdf)
# The accuracy evaluation harness (scripts/run-eval.sh runs it).
add_executable(eval_accuracy eval_accuracy.cpp eval/common.cpp eval/paper_metrics.cpp eval/paper_table.cpp
  eval/truth_summary.cpp eval/distance_table.cpp eval/directed_xray_table.cpp eval/query_table.cpp
  eval/error_vs_samples.cpp)
target_link_libraries(eval_accuracy PRIVATE bench_eval_support vgr::vgr ssdf::ssdf ssdf::reference CLI11::CLI11 nlohmann_json::nlohmann_json)
# bench_import_cad authors its STEP model with OpenCASCADE
# (tests/data_tools/step_author.hpp) and runs ssdf-data.
find_package(OpenCASCADE REQUIRED CONFIG)
target_include_directories(bench_import_cad SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(bench_import_cad PRIVATE TKXDESTEP TKXCAF TKLCAF TKCAF TKSTEP TKXSBase TKPrim TKBRep TKTopAlgo
                      TKG3d TKMath TKernel)
target_compile_definitions(bench_import_cad PRIVATE SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                           SSDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(bench_import_cad ssdf-data)
# bench_server drives a real ssdfd.
if(TARGET bench_server)
  target_link_libraries(bench_server PRIVATE protocol::protocol)
  target_compile_definitions(bench_server PRIVATE SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  if(TARGET ssdfd)
    add_dependencies(bench_server ssdfd)
    target_compile_definitions(bench_server PRIVATE SSDF_HAVE_SSDFD=1)
  endif()
endif()
# bench_scale drives ssdfd replicas behind HAProxy through the client library.
if(TARGET bench_scale)
  target_link_libraries(bench_scale PRIVATE client::client protocol::protocol)
  target_compile_definitions(bench_scale PRIVATE SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                             SSDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(TARGET ssdfd)
    add_dependencies(bench_scale ssdfd)
  endif()
endif()
# bench_narrow_phase compares the clearance narrow phase with FCL when FCL is
# there (Debian: libfcl-dev; not a dependency of the project, CI lacks it).
find_package(fcl CONFIG QUIET)
if(TARGET bench_narrow_phase AND TARGET fcl)
  target_link_libraries(bench_narrow_phase PRIVATE fcl)
  target_compile_definitions(bench_narrow_phase PRIVATE SSDF_HAVE_FCL=1)
  message(STATUS "bench_narrow_phase: with FCL ${fcl_VERSION}")
elseif(TARGET bench_narrow_phase)
  message(STATUS "bench_narrow_phase: FCL not found, our side only")
endif()
