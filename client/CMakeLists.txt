# client: client library, ssdf-client CLI, GLFW viewer (DESIGN §1, §9).
# Speaks protocol only: never links vgr, ssdf or server.
find_package(CLI11 CONFIG REQUIRED)

add_library(client
  src/client.cpp
  src/camera.cpp
  src/outputs.cpp)
add_library(client::client ALIAS client)
target_include_directories(client PUBLIC include)
target_link_libraries(client
  PUBLIC protocol::protocol
  PRIVATE common::common glm::glm nlohmann_json::nlohmann_json)

add_executable(ssdf-client tools/ssdf_client_main.cpp)
target_link_libraries(ssdf-client PRIVATE client CLI11::CLI11 nlohmann_json::nlohmann_json)
