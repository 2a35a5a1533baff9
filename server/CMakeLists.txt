# server: see DESIGN §1. Holds little until its issue lands.
add_library(server src/version.cpp)
add_library(server::server ALIAS server)
target_include_directories(server PUBLIC include)
