# client: client library, ssdf-client CLI, GLFW viewer (docs/architecture.md §1, §9).
# Speaks protocol and writes output files through vgr::format: never links the
# renderer (vgr), ssdf or server.
find_package(CLI11 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)  # Debian libzip-dev: the BCF zip

add_library(client
  src/client.cpp
  src/camera.cpp
  src/outputs.cpp
  src/clearance_findings.cpp
  src/bcf.cpp
  src/bcf_export.cpp
  src/shade.cpp)
add_library(client::client ALIAS client)
target_include_directories(client PUBLIC include)
target_link_libraries(client
  PUBLIC protocol::protocol
  PRIVATE vgr::format glm::glm nlohmann_json::nlohmann_json PkgConfig::LIBZIP)

add_executable(ssdf-client
  tools/ssdf_client_main.cpp
  tools/command_util.cpp
  tools/render_options.cpp
  tools/frame_sequence.cpp
  tools/info_command.cpp
  tools/stats_command.cpp
  tools/render_command.cpp
  tools/point_command.cpp
  tools/clearance_command.cpp
  tools/flythrough_command.cpp
  tools/move_command.cpp
  tools/animate_command.cpp
  tools/viewer_command.cpp)
target_link_libraries(ssdf-client PRIVATE client vgr::format CLI11::CLI11 nlohmann_json::nlohmann_json)

# The viewer (GLFW + OpenGL 4.5 through libepoxy), apart from the library so
# that programs using only the protocol client do not pull in a window system.
find_package(glfw3 3.3 REQUIRED)
pkg_check_modules(CLIENT_EPOXY REQUIRED IMPORTED_TARGET epoxy)
add_library(client_viewer src/viewer.cpp)
add_library(client::viewer ALIAS client_viewer)
target_link_libraries(client_viewer PUBLIC client PRIVATE vgr::format glfw PkgConfig::CLIENT_EPOXY glm::glm)
target_link_libraries(ssdf-client PRIVATE client_viewer)
