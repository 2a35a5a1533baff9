# server: ssdfd's sessions, auth, limits, render queue, metrics (docs/architecture.md §7).
# Wires vgr + ssdf (the scene backend) to protocol; the session logic talks to
# the renderer only through server/backend.hpp.
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)   # Debian libasio-dev: standalone, header-only
find_package(CLI11 CONFIG QUIET)
find_package(spdlog CONFIG REQUIRED)   # Debian libspdlog-dev (compiled, external fmt)

add_library(server
  src/version.cpp
  src/log.cpp
  src/png.cpp
  src/job_queue.cpp
  src/server.cpp
  src/sessions.cpp
  src/request_handlers.cpp
  src/render_thread.cpp
  src/listeners.cpp)
add_library(server::server ALIAS server)
target_include_directories(server PUBLIC include)
target_include_directories(server SYSTEM PRIVATE ${ASIO_INCLUDE_DIR})
target_compile_definitions(server PRIVATE ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(server PUBLIC protocol::protocol PRIVATE Threads::Threads spdlog::spdlog)

# The scene backend and ssdfd need the whole render path (A-buffer, kernels,
# Embree ground truth). Until those sources are in the tree the session logic
# still builds and is tested with a fake backend (tests/server).
set(SERVER_RENDER_PATH_PRESENT ON)
foreach(f src/abuffer.cpp src/kernels.cpp src/groundtruth.cpp include/ssdf/groundtruth.hpp)
  if(NOT EXISTS ${PROJECT_SOURCE_DIR}/ssdf/${f})
    set(SERVER_RENDER_PATH_PRESENT OFF)
  endif()
endforeach()
if(SERVER_RENDER_PATH_PRESENT)
  target_sources(server PRIVATE src/scene_backend.cpp)
  target_link_libraries(server PUBLIC vgr::vgr ssdf::ssdf)
  add_executable(ssdfd tools/ssdfd_main.cpp)
  target_link_libraries(ssdfd PRIVATE server)
  if(TARGET CLI11::CLI11)
    target_link_libraries(ssdfd PRIVATE CLI11::CLI11)
  endif()
else()
  message(STATUS "server: render path (ssdf A-buffer/kernels/groundtruth) not in the tree yet; ssdfd not built")
endif()
