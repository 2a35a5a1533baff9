# One test executable per library (STYLE §10), registered with CTest and
# labelled: gl (needs EGL/llvmpipe), slow, integration.
find_package(GTest REQUIRED)
include(GoogleTest)

# Real third-party data (DESIGN §8): Debian's assimp-testmodels.
set(SSDF_TESTMODELS_DIR "/usr/share/assimp/models" CACHE PATH "assimp-testmodels models folder")

function(ssdf_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SSDF_TESTMODELS_DIR="${SSDF_TESTMODELS_DIR}"
    SSDF_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    SSDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()

# Every tests/<area>/test_*.cpp joins its area's executable.
file(GLOB VGR_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vgr/test_*.cpp)
ssdf_add_test(test_vgr SOURCES ${VGR_TESTS} LIBS vgr::vgr data_tools::data_tools)
file(GLOB DATA_TOOLS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data_tools/test_*.cpp)
if(DATA_TOOLS_TESTS)
  ssdf_add_test(test_data_tools SOURCES ${DATA_TOOLS_TESTS} LIBS data_tools::data_tools nlohmann_json::nlohmann_json)
  add_dependencies(test_data_tools ssdf-data)
endif()
file(GLOB SSDF_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ssdf/test_*.cpp)
if(SSDF_TESTS)
  ssdf_add_test(test_ssdf SOURCES ${SSDF_TESTS} LIBS ssdf::ssdf vgr::vgr LABELS gl)
endif()
