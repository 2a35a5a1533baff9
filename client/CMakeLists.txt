# client: see DESIGN §1. Holds little until its issue lands.
add_library(client src/version.cpp)
add_library(client::client ALIAS client)
target_include_directories(client PUBLIC include)
