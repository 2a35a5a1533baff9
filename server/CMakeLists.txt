# server: ssdfd's sessions, auth, limits, render queue, metrics
# (docs/architecture.md §7). Wires the renderer (vgr, which brings ssdf) to
# protocol; the session logic talks to the renderer only through
# server/backend.hpp, so tests/server also drive it with a fake backend.
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)   # Debian libasio-dev: standalone, header-only
find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)   # Debian libspdlog-dev (compiled, external fmt)

add_library(server
  src/version.cpp
  src/log.cpp
  src/backend.cpp
  src/health.cpp
  src/job_queue.cpp
  src/server.cpp
  src/sessions.cpp
  src/request_handlers.cpp
  src/render_thread.cpp
  src/analysis_thread.cpp
  src/listeners.cpp
  src/scene_backend.cpp)
add_library(server::server ALIAS server)
target_include_directories(server PUBLIC include)
target_include_directories(server SYSTEM PRIVATE ${ASIO_INCLUDE_DIR})
target_compile_definitions(server PRIVATE ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(server PUBLIC protocol::protocol vgr::vgr PRIVATE vgr::format Threads::Threads spdlog::spdlog)

add_executable(ssdfd tools/ssdfd_main.cpp)
target_link_libraries(ssdfd PRIVATE server CLI11::CLI11)
