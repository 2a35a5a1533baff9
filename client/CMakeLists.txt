# client: client library, ssdf-client CLI, GLFW viewer (DESIGN §1, §9).
# Speaks protocol only: never links vgr, ssdf or server.
find_package(glfw3 3.3 REQUIRED)

add_library(client src/version.cpp)
add_library(client::client ALIAS client)
target_include_directories(client PUBLIC include)
target_link_libraries(client PUBLIC protocol::protocol PRIVATE glfw)
