# server: ssdfd's sessions, auth, limits, render queue, metrics
# (docs/architecture.md §7). Wires the renderer (vgr, which brings ssdf) to
# protocol; the session logic talks to the renderer only through
# server/backend.hpp, so tests/server also drive it with a fake backend.
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)   # Debian libasio-dev: standalone, header-only
find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)   # Debian libspdlog-dev (compiled, external fmt)
find_package(Boost 1.74 REQUIRED)      # Debian libboost-dev, headers only: Beast for --http (HTTP + WebSocket)

# The browser page (client/web, docs/architecture.md §11), bundled into one ES
# module at build time and embedded in ssdfd: flatc --ts writes the message
# code, Debian's esbuild bundles it with the page's modules and the
# FlatBuffers runtime that `npm ci` (scripts/install-deps.sh) put into
# client/web/node_modules, pinned by client/web/package-lock.json.
find_program(SSDF_ESBUILD esbuild REQUIRED)
set(SSDF_WEB_DIR ${PROJECT_SOURCE_DIR}/client/web)
if(NOT EXISTS ${SSDF_WEB_DIR}/node_modules/flatbuffers/package.json)
  message(FATAL_ERROR "client/web/node_modules/flatbuffers is missing: run scripts/install-deps.sh "
                      "(it runs `npm ci` in client/web)")
endif()
file(GLOB SSDF_WEB_MODULES CONFIGURE_DEPENDS ${SSDF_WEB_DIR}/src/*.js)
set(SSDF_WEB_GEN ${CMAKE_CURRENT_BINARY_DIR}/web-gen)
set(SSDF_WEB_APP ${CMAKE_CURRENT_BINARY_DIR}/web/app.js)
add_custom_command(
  OUTPUT ${SSDF_WEB_APP}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${SSDF_WEB_GEN}
  COMMAND ${SSDF_FLATC} --ts -o ${SSDF_WEB_GEN} ${PROJECT_SOURCE_DIR}/protocol/schema/ssdf.fbs
  COMMAND ${CMAKE_COMMAND} -E env NODE_PATH=${SSDF_WEB_DIR}/node_modules:${SSDF_WEB_GEN}
          ${SSDF_ESBUILD} ${SSDF_WEB_DIR}/src/main.js --bundle --format=esm --target=es2020 --log-level=warning
          --outfile=${SSDF_WEB_APP}
  DEPENDS ${PROJECT_SOURCE_DIR}/protocol/schema/ssdf.fbs ${SSDF_WEB_MODULES} ${SSDF_WEB_DIR}/package-lock.json
  COMMENT "Bundling the browser page (client/web) with esbuild"
  VERBATIM)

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
  src/http_listener.cpp
  src/ws_sessions.cpp
  src/scene_backend.cpp)
add_library(server::server ALIAS server)
target_include_directories(server PUBLIC include)
target_include_directories(server SYSTEM PRIVATE ${ASIO_INCLUDE_DIR})
target_compile_definitions(server PRIVATE ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(server PRIVATE Boost::headers)
ssdf_embed_files(TARGET server NAMESPACE server::web
  FILES ${SSDF_WEB_DIR}/index.html ${SSDF_WEB_DIR}/style.css ${SSDF_WEB_APP})
target_link_libraries(server PUBLIC protocol::protocol vgr::vgr PRIVATE vgr::format Threads::Threads spdlog::spdlog)

add_executable(ssdfd tools/ssdfd_main.cpp)
target_link_libraries(ssdfd PRIVATE server CLI11::CLI11)
