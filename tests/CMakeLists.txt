# One test executable per library (CONTRIBUTING.md), registered with CTest;
# labels (gl, integration) per test case, as below.
find_package(GTest REQUIRED)
include(GoogleTest)

# Real third-party data (docs/architecture.md §8): Debian's assimp-testmodels.
set(SSDF_TESTMODELS_DIR "/usr/share/assimp/models" CACHE PATH "assimp-testmodels models folder")

# Labels are per test case, from what its source file does (one rule, so a
# new file is labelled without anyone remembering to):
#   integration  runs the project's programs as processes: uses SSDF_BIN_DIR
#                or starts ssdfd (support/ssdfd_process.hpp);
#   gl           needs an EGL/OpenGL context: includes gl_test_context.hpp or
#                vgr/scene_renderer.hpp (itself or through a test header beside
#                it), starts ssdfd, or runs ssdf-render / ssdf-client.
# `ctest -LE gl` runs every GL-free test, `ctest -L integration` the process
# tests. Each executable is discovered once per label set, with a gtest
# filter naming the suites of the files in that set; a suite may not span
# files of different label sets (configure fails, naming it).
function(ssdf_test_labels_of src out_var)
  file(READ ${src} text)
  # What the test headers it includes (files under tests/) include counts too.
  get_filename_component(dir ${src} DIRECTORY)
  string(REGEX MATCHALL "#include \"[^\"]+\"" local_includes "${text}")
  foreach(inc IN LISTS local_includes)
    string(REGEX REPLACE "#include \"([^\"]+)\"" "\\1" inc "${inc}")
    foreach(base ${dir} ${CMAKE_CURRENT_SOURCE_DIR})
      get_filename_component(path ${base}/${inc} REALPATH)
      string(FIND "${path}" "${CMAKE_CURRENT_SOURCE_DIR}/" in_tests)
      if(in_tests EQUAL 0 AND EXISTS ${path} AND NOT IS_DIRECTORY ${path})
        file(READ ${path} inc_text)
        string(APPEND text "${inc_text}")
        break()
      endif()
    endforeach()
  endforeach()
  set(labels "")
  set(runs_programs OFF)
  set(starts_server OFF)
  if(text MATCHES "SSDF_BIN_DIR")
    set(runs_programs ON)
  endif()
  if(text MATCHES "#include \"support/ssdfd_process\\.hpp\"")
    set(starts_server ON)
  endif()
  if(text MATCHES "#include [<\"][^>\"]*(gl_test_context|vgr/scene_renderer)\\.hpp[>\"]" OR starts_server
     OR (runs_programs AND text MATCHES "ssdf-render|ssdf-client"))
    list(APPEND labels gl)
  endif()
  if(runs_programs OR starts_server)
    list(APPEND labels integration)
  endif()
  set(${out_var} "${labels}" PARENT_SCOPE)
endfunction()

# The gtest filter patterns for the suites defined in SRC (TEST, TEST_F,
# TEST_P with its instantiation prefixes, TYPED_TEST).
function(ssdf_test_suites_of src out_var)
  file(STRINGS ${src} lines REGEX "^[ \t]*(TEST|TEST_F|TEST_P|TYPED_TEST)\\([ \t]*[A-Za-z0-9_]+")
  set(suites "")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^[ \t]*(TEST|TEST_F|TEST_P|TYPED_TEST)\\([ \t]*([A-Za-z0-9_]+).*" "\\2" suite "${line}")
    list(APPEND suites ${suite})
  endforeach()
  list(REMOVE_DUPLICATES suites)
  set(${out_var} "${suites}" PARENT_SCOPE)
endfunction()

function(ssdf_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # "support/...", "ssdf/..."
  target_compile_definitions(${name} PRIVATE
    SSDF_TESTMODELS_DIR="${SSDF_TESTMODELS_DIR}"
    SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    SSDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Group the suites by the label set of their file.
  set(groups "")
  foreach(src IN LISTS ARG_SOURCES)
    ssdf_test_labels_of(${src} labels)
    string(REPLACE ";" "+" key "none+${labels}")
    ssdf_test_suites_of(${src} suites)
    foreach(suite IN LISTS suites)
      get_property(seen GLOBAL PROPERTY SSDF_SUITE_${name}_${suite})
      if(seen AND NOT seen STREQUAL key)
        message(FATAL_ERROR "${src}: test suite ${suite} is also defined in a file with other labels "
                            "(${seen} vs ${key}); give it its own name")
      endif()
      set_property(GLOBAL PROPERTY SSDF_SUITE_${name}_${suite} ${key})
      list(APPEND SUITES_${key} "${suite}.*" "*/${suite}.*")
    endforeach()
    list(APPEND groups ${key})
  endforeach()
  list(REMOVE_DUPLICATES groups)
  foreach(key IN LISTS groups)
    string(REPLACE "+" ";" labels "${key}")
    list(REMOVE_ITEM labels none)
    list(REMOVE_DUPLICATES SUITES_${key})
    string(REPLACE ";" ":" filter "${SUITES_${key}}")
    string(REPLACE "+" "_" list_var "${name}_${key}_TESTS")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${filter}" TEST_LIST ${list_var})
    # gtest_discover_tests flattens a list-valued property (LABELS gl
    # integration), so the labels are set by a CTest include file that runs
    # after the discovered tests are defined.
    if(labels)
      set(label_file "${CMAKE_CURRENT_BINARY_DIR}/${list_var}_labels.cmake")
      file(WRITE "${label_file}" "if(DEFINED ${list_var})\n  set_tests_properties(\${${list_var}} PROPERTIES LABELS \"${labels}\")\nendif()\n")
      set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${label_file}")
    endif()
  endforeach()
endfunction()

# Every tests/<area>/test_*.cpp joins its area's executable.
file(GLOB VGR_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vgr/test_*.cpp)
# data_tools: test_accuracy imports a real model (assimp-testmodels) into a temp package.
ssdf_add_test(test_vgr SOURCES ${VGR_TESTS} LIBS vgr::vgr data_tools::data_tools nlohmann_json::nlohmann_json)
file(GLOB DATA_TOOLS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data_tools/test_*.cpp)
# ssdf::reference: the VDB grid and imported meshes are checked against Embree.
ssdf_add_test(test_data_tools SOURCES ${DATA_TOOLS_TESTS} LIBS data_tools::data_tools ssdf::reference nlohmann_json::nlohmann_json)
add_dependencies(test_data_tools ssdf-data)
# The STEP tests author their assemblies with OpenCASCADE's own writer
# (data_tools/step_author.hpp; the CAD fuzz seeds and bench_import_cad too).
find_package(OpenCASCADE REQUIRED CONFIG)
set(SSDF_OCCT_TEST_LIBS TKXDESTEP TKXCAF TKLCAF TKCAF TKSTEP TKXSBase TKPrim TKMesh TKBRep TKTopAlgo TKG3d TKMath
    TKernel)
target_include_directories(test_data_tools SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(test_data_tools PRIVATE ${SSDF_OCCT_TEST_LIBS})
file(GLOB SSDF_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ssdf/test_*.cpp)
ssdf_add_test(test_ssdf SOURCES ${SSDF_TESTS} LIBS ssdf::ssdf ssdf::reference)
file(GLOB PROTOCOL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/protocol/test_*.cpp)
ssdf_add_test(test_protocol SOURCES ${PROTOCOL_TESTS} LIBS protocol::protocol)
file(GLOB SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/test_*.cpp)
find_package(Boost 1.74 REQUIRED)  # Beast: the HTTP / WebSocket client of test_server_http.cpp
ssdf_add_test(test_server SOURCES ${SERVER_TESTS} LIBS server::server protocol::protocol data_tools::data_tools vgr::vgr
  Boost::headers)
add_dependencies(test_server ssdfd ssdf-render ssdf-data)  # test_ssdfd runs ssdf-data check
target_compile_definitions(test_server PRIVATE SSDF_HAVE_SSDFD=1)
# libFuzzer targets (clang only; scripts/run-fuzz.sh builds and runs them
# for a bounded time in CI): the frame decoder + every payload verifier, and
# the importers of `ssdf-data import` (data_tools::import and vgr::format,
# instrumented in this build by ssdf_fuzz_instrument). fuzz_frame_seeds writes
# a seed corpus of valid frames of every message type.
if(SSDF_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(SSDF_FUZZ_LINK_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
  add_executable(fuzz_frame fuzz/fuzz_frame.cpp)
  target_compile_options(fuzz_frame PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_options(fuzz_frame PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_libraries(fuzz_frame PRIVATE protocol::protocol)
  add_executable(fuzz_frame_seeds fuzz/fuzz_frame_seeds.cpp)
  target_link_options(fuzz_frame_seeds PRIVATE -fsanitize=address,undefined)
  target_link_libraries(fuzz_frame_seeds PRIVATE protocol::protocol)
  add_executable(fuzz_import fuzz/fuzz_import.cpp)
  target_compile_options(fuzz_import PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_options(fuzz_import PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_libraries(fuzz_import PRIVATE data_tools::import vgr::format nlohmann_json::nlohmann_json)
  # The CAD importers: STEP through OpenCASCADE (not instrumented: Debian's
  # build) and the IFC helper's record stream; seeds written by OCCT.
  add_executable(fuzz_import_cad fuzz/fuzz_import_cad.cpp)
  target_compile_options(fuzz_import_cad PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_options(fuzz_import_cad PRIVATE ${SSDF_FUZZ_LINK_FLAGS})
  target_link_libraries(fuzz_import_cad PRIVATE data_tools::import vgr::format nlohmann_json::nlohmann_json)
  add_executable(fuzz_import_cad_seeds fuzz/fuzz_import_cad_seeds.cpp)
  target_include_directories(fuzz_import_cad_seeds SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
  target_link_libraries(fuzz_import_cad_seeds PRIVATE ${SSDF_OCCT_TEST_LIBS})
elseif(SSDF_FUZZ)
  message(WARNING "SSDF_FUZZ needs clang (libFuzzer); ${CMAKE_CXX_COMPILER_ID} found, fuzz targets not built")
endif()

# Command-line contracts of the tools (docs/architecture.md §9), run as real processes.
ssdf_add_test(test_tools SOURCES tools/test_render_cli.cpp LIBS vgr::format nlohmann_json::nlohmann_json)
add_dependencies(test_tools ssdf-data ssdf-render)

# Client library + ssdf-client CLI against a real ssdfd.
file(GLOB CLIENT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/client/test_*.cpp)
ssdf_add_test(test_client SOURCES ${CLIENT_TESTS}
              LIBS client::client vgr::format data_tools::data_tools nlohmann_json::nlohmann_json)
add_dependencies(test_client ssdfd ssdf-client ssdf-render)  # ssdf-render: bit-for-bit comparison
target_compile_definitions(test_client PRIVATE SSDF_HAVE_SSDFD=1)

# Python client (client/python) against a real ssdfd, and its generated
# FlatBuffers code checked against the schema. Skipped (exit 77) when python3
# lacks pytest/numpy/flatbuffers (scripts/install-deps.sh pip-installs them).
find_program(SSDF_PYTHON3 python3)
if(SSDF_PYTHON3)
  add_test(NAME python_client
    COMMAND sh -c "${SSDF_PYTHON3} -c 'import pytest, numpy, flatbuffers' 2>/dev/null || { echo 'skip: python3 lacks pytest/numpy/flatbuffers (pip install pytest numpy flatbuffers)'; exit 77; }; exec ${SSDF_PYTHON3} -m pytest -q -p no:cacheprovider client/python/tests"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_client PROPERTIES ENVIRONMENT "SSDF_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};PYTHONDONTWRITEBYTECODE=1"
                       SKIP_RETURN_CODE 77 LABELS "gl;integration" TIMEOUT 300)
endif()
# The browser page (client/web) in headless Chromium via Selenium against a
# real ssdfd --http (tests/web/test_page.py); skipped (77) only without
# chromium / chromedriver. Screenshots: build/tests/web-log/.
add_test(NAME web_page
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/test_page.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
          ${CMAKE_CURRENT_BINARY_DIR}/web-log ${SSDF_TESTMODELS_DIR})
set_tests_properties(web_page PROPERTIES SKIP_RETURN_CODE 77 LABELS "gl;integration" TIMEOUT 180)
if(SSDF_FLATC)
  add_test(NAME python_wire_up_to_date
    COMMAND sh -c "d=$(mktemp -d) && bash client/python/generate.sh $d/wire && diff -r $d/wire client/python/ssdf_client/wire; rc=$?; rm -rf $d; exit $rc"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()
