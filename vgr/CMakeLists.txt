# vgr: scene package reader, chunk hierarchy, culling, streaming (DESIGN §5-6).
find_package(draco REQUIRED)

add_library(vgr
  src/package.cpp
  src/chunk_codec.cpp
  src/scene_renderer.cpp
)
add_library(vgr::vgr ALIAS vgr)
target_include_directories(vgr PUBLIC include)
target_link_libraries(vgr
  PUBLIC glm::glm ssdf::ssdf
  PRIVATE nlohmann_json::nlohmann_json draco::draco)
