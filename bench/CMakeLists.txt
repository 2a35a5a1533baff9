# Benchmarks: print tables, never assert on time (STYLE §10).
file(GLOB SSDF_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src IN LISTS SSDF_BENCHES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE data_tools::data_tools vgr::vgr ssdf::ssdf)
endforeach()
