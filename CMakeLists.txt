cmake_minimum_required(VERSION 3.25)
project(ssdf_server VERSION 0.1.0 LANGUAGES C CXX)

# SSDF server: out-of-core screen-space distance fields (docs/architecture.md).
# Library targets per top-level folder, linked along the data flow
# (docs/architecture.md §1): data_tools -> vgr::format <- vgr -> ssdf;
# server -> vgr, protocol; client -> protocol, vgr::format. Executables land
# in build/bin/.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(SSDF_BUILD_TESTS "Build the CTest suite" ON)
option(SSDF_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(SSDF_SANITIZE "Build with AddressSanitizer + UBSan" OFF)
option(SSDF_WERROR "Treat warnings as errors" OFF)

add_compile_options(-Wall -Wextra)
if(SSDF_WERROR)
  add_compile_options(-Werror)
endif()
if(SSDF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Embed)
include(SsdfDependencies)
include(SsdfLayering)

# Dependencies shared by several folders; the folder-specific ones are found
# where they are used (CONTRIBUTING.md).
find_package(glm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# libFuzzer builds (-DSSDF_FUZZ=ON with clang, scripts/run-fuzz.sh): the
# libraries whose parsers the fuzz targets drive carry the fuzzer's coverage
# instrumentation and the sanitizers; everything else is built as usual.
option(SSDF_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
set(SSDF_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
function(ssdf_fuzz_instrument target)
  if(SSDF_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    target_compile_options(${target} PRIVATE ${SSDF_FUZZ_FLAGS})
  endif()
endfunction()

add_subdirectory(protocol)
add_subdirectory(ssdf)
add_subdirectory(vgr)
add_subdirectory(data_tools)
add_subdirectory(server)
add_subdirectory(client)

if(SSDF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SSDF_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# No link against the data flow (docs/architecture.md §1).
ssdf_check_layering()
