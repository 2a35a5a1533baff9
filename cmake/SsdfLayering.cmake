# The data flow of docs/architecture.md §1 as the only links allowed between
# the project's own targets, checked at configure time: a link against the
# flow (say ssdf -> vgr, or data_tools -> the renderer) fails the configure
# step with the offending pair, before anything is compiled. Tests and
# benchmarks may link anything and are not listed.
#
# ssdf_check_layering() must run after every target is defined.

# Target: the targets of ours it may link (directly or through another
# allowed one); every target of ours must appear on the left.
set(SSDF_LAYERS
  "protocol:"
  "ssdf:"
  "ssdf_distance_grid_format:"
  "ssdf_reference:ssdf,ssdf_distance_grid_format"
  "vgr_format:"
  "vgr:vgr_format,ssdf,ssdf_reference,ssdf_distance_grid_format"
  "ssdf-render:vgr,vgr_format,ssdf,ssdf_reference,ssdf_distance_grid_format"
  "data_tools_import:vgr_format"
  "data_tools:data_tools_import,vgr_format,ssdf_distance_grid_format"
  "ssdf-data:data_tools,data_tools_import,vgr_format,ssdf_distance_grid_format"
  "server:protocol,vgr,vgr_format,ssdf,ssdf_reference,ssdf_distance_grid_format"
  "ssdfd:server,protocol,vgr,vgr_format,ssdf,ssdf_reference,ssdf_distance_grid_format"
  "client:protocol,vgr_format"
  "client_viewer:client,protocol,vgr_format"
  "ssdf-client:client,client_viewer,protocol,vgr_format")

function(ssdf_check_layering)
  set(ours "")
  foreach(entry IN LISTS SSDF_LAYERS)
    string(REGEX REPLACE ":.*" "" t "${entry}")
    list(APPEND ours ${t})
  endforeach()
  foreach(entry IN LISTS SSDF_LAYERS)
    string(REGEX REPLACE ":.*" "" t "${entry}")
    string(REGEX REPLACE "^[^:]*:" "" allowed "${entry}")
    string(REPLACE "," ";" allowed "${allowed}")
    if(NOT TARGET ${t})
      message(FATAL_ERROR "cmake/SsdfLayering.cmake names ${t}, which is not a target")
    endif()
    get_target_property(direct ${t} LINK_LIBRARIES)
    get_target_property(iface ${t} INTERFACE_LINK_LIBRARIES)
    foreach(dep IN LISTS direct iface)
      if(NOT dep OR NOT TARGET "${dep}")
        continue()
      endif()
      get_target_property(real "${dep}" ALIASED_TARGET)
      if(NOT real)
        set(real "${dep}")
      endif()
      if(real IN_LIST ours AND NOT real IN_LIST allowed)
        message(FATAL_ERROR "${t} links ${real}: against the data flow (docs/architecture.md §1, cmake/SsdfLayering.cmake)")
      endif()
    endforeach()
  endforeach()
endfunction()
