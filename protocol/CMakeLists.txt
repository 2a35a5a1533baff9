# protocol: see DESIGN §1. Holds little until its issue lands.
add_library(protocol src/version.cpp)
add_library(protocol::protocol ALIAS protocol)
target_include_directories(protocol PUBLIC include)
