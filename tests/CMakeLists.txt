# One test executable per library (CONTRIBUTING.md), registered with CTest and
# labelled: gl (needs EGL/llvmpipe), slow, integration.
find_package(GTest REQUIRED)
include(GoogleTest)

# Real third-party data (docs/architecture.md §8): Debian's assimp-testmodels.
set(SSDF_TESTMODELS_DIR "/usr/share/assimp/models" CACHE PATH "assimp-testmodels models folder")

function(ssdf_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # "support/..."
  target_compile_definitions(${name} PRIVATE
    SSDF_TESTMODELS_DIR="${SSDF_TESTMODELS_DIR}"
    SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    SSDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()

# Every tests/<area>/test_*.cpp joins its area's executable.
file(GLOB VGR_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vgr/test_*.cpp)
ssdf_add_test(test_vgr SOURCES ${VGR_TESTS} LIBS vgr::vgr data_tools::data_tools LABELS gl)
file(GLOB DATA_TOOLS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data_tools/test_*.cpp)
if(DATA_TOOLS_TESTS)
  ssdf_add_test(test_data_tools SOURCES ${DATA_TOOLS_TESTS} LIBS data_tools::data_tools ssdf::ssdf nlohmann_json::nlohmann_json)
  add_dependencies(test_data_tools ssdf-data)
endif()
file(GLOB SSDF_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ssdf/test_*.cpp)
if(SSDF_TESTS)
  # data_tools: test_accuracy imports a real model (assimp-testmodels) into a temp package.
  ssdf_add_test(test_ssdf SOURCES ${SSDF_TESTS} LIBS ssdf::ssdf vgr::vgr data_tools::data_tools LABELS gl)
endif()
file(GLOB PROTOCOL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/protocol/test_*.cpp)
if(PROTOCOL_TESTS)
  ssdf_add_test(test_protocol SOURCES ${PROTOCOL_TESTS} LIBS protocol::protocol)
endif()
file(GLOB SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/test_*.cpp)
if(SERVER_TESTS)
  ssdf_add_test(test_server SOURCES ${SERVER_TESTS} LIBS server::server protocol::protocol data_tools::data_tools
                LABELS integration)
  if(TARGET ssdfd)
    add_dependencies(test_server ssdfd)
    target_link_libraries(test_server PRIVATE vgr::vgr ssdf::ssdf)
    target_compile_definitions(test_server PRIVATE SSDF_HAVE_SSDFD=1)
  endif()
endif()
# libFuzzer targets (clang only; scripts/run-fuzz.sh builds and runs them
# for a bounded time in CI): the frame decoder + every payload verifier, and
# the importers of `ssdf-data import`. fuzz_frame_seeds writes a seed corpus
# of valid frames of every message type.
option(SSDF_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
if(SSDF_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(SSDF_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
  add_executable(fuzz_frame fuzz/fuzz_frame.cpp)
  target_compile_options(fuzz_frame PRIVATE ${SSDF_FUZZ_FLAGS})
  target_link_options(fuzz_frame PRIVATE ${SSDF_FUZZ_FLAGS})
  target_link_libraries(fuzz_frame PRIVATE protocol::protocol)
  add_executable(fuzz_frame_seeds fuzz/fuzz_frame_seeds.cpp)
  target_link_libraries(fuzz_frame_seeds PRIVATE protocol::protocol)
  # The parsers are compiled into the target itself so that they carry the
  # fuzzer's coverage instrumentation (the data_tools library does not).
  find_package(draco REQUIRED)
  add_executable(fuzz_import fuzz/fuzz_import.cpp
    ${PROJECT_SOURCE_DIR}/data_tools/src/import.cpp ${PROJECT_SOURCE_DIR}/data_tools/src/import_gltf.cpp
    ${PROJECT_SOURCE_DIR}/data_tools/src/import_obj.cpp ${PROJECT_SOURCE_DIR}/data_tools/src/import_ply.cpp
    ${PROJECT_SOURCE_DIR}/data_tools/src/import_stl.cpp ${PROJECT_SOURCE_DIR}/data_tools/src/import_tinygltf.cpp
    ${PROJECT_SOURCE_DIR}/data_tools/src/package_writer.cpp
    ${PROJECT_SOURCE_DIR}/vgr/src/package.cpp ${PROJECT_SOURCE_DIR}/vgr/src/chunk_codec.cpp)
  target_compile_options(fuzz_import PRIVATE ${SSDF_FUZZ_FLAGS})
  target_link_options(fuzz_import PRIVATE ${SSDF_FUZZ_FLAGS})
  # Only the package format of vgr (reader types + Draco codec), not the
  # renderer: keeps the clang build to these files in CI.
  target_include_directories(fuzz_import PRIVATE ${PROJECT_SOURCE_DIR}/data_tools/include
    ${PROJECT_SOURCE_DIR}/vgr/include ${TINYGLTF_INCLUDE_DIR})
  target_link_libraries(fuzz_import PRIVATE glm::glm draco::draco nlohmann_json::nlohmann_json Threads::Threads)
elseif(SSDF_FUZZ)
  message(WARNING "SSDF_FUZZ needs clang (libFuzzer); ${CMAKE_CXX_COMPILER_ID} found, fuzz targets not built")
endif()

# Command-line contracts of the tools (docs/architecture.md §9), run as real processes.
ssdf_add_test(test_tools SOURCES tools/test_render_cli.cpp LIBS protocol::protocol nlohmann_json::nlohmann_json LABELS "gl;integration")
add_dependencies(test_tools ssdf-data ssdf-render)

# Client library + ssdf-client CLI against a real ssdfd (issue 7).
file(GLOB CLIENT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/client/test_*.cpp)
if(CLIENT_TESTS AND TARGET ssdfd)
  ssdf_add_test(test_client SOURCES ${CLIENT_TESTS}
                LIBS client::client data_tools::data_tools nlohmann_json::nlohmann_json
                LABELS integration)
  add_dependencies(test_client ssdfd ssdf-client)
  if(TARGET ssdf-render)
    add_dependencies(test_client ssdf-render)  # bit-for-bit comparison
  endif()
  target_compile_definitions(test_client PRIVATE SSDF_HAVE_SSDFD=1)
endif()

# Python client (client/python) against a real ssdfd, and its generated
# FlatBuffers code checked against the schema. Skipped (exit 77) when python3
# lacks pytest/numpy/flatbuffers (scripts/install-deps.sh pip-installs them).
find_program(SSDF_PYTHON3 python3)
if(SSDF_PYTHON3 AND TARGET ssdfd)
  add_test(NAME python_client
    COMMAND sh -c "${SSDF_PYTHON3} -c 'import pytest, numpy, flatbuffers' 2>/dev/null || { echo 'skip: python3 lacks pytest/numpy/flatbuffers (pip install pytest numpy flatbuffers)'; exit 77; }; exec ${SSDF_PYTHON3} -m pytest -q -p no:cacheprovider client/python/tests"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_client PROPERTIES ENVIRONMENT "SSDF_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};PYTHONDONTWRITEBYTECODE=1"
                       SKIP_RETURN_CODE 77 LABELS integration TIMEOUT 300)
endif()
if(SSDF_FLATC)
  add_test(NAME python_wire_up_to_date
    COMMAND sh -c "d=$(mktemp -d) && bash client/python/generate.sh $d/wire && diff -r $d/wire client/python/ssdf_client/wire; rc=$?; rm -rf $d; exit $rc"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()
