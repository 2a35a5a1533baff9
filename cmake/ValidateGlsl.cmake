# ssdf_validate_glsl(TARGET target PROGRAM name [DEFINES d ...]
#                    [COMP files...] [VERT files...] [FRAG files...])
#
# Checks a GL program at build time: each stage is assembled from the shader
# files exactly as the runtime does (version line, the generated shader
# interface, "#define d" lines, the files in order; ssdf/src/gl.cpp) into
# ${CMAKE_CURRENT_BINARY_DIR}/glsl/<name>.<stage> and compiled with
# glslangValidator (OpenGL GLSL rules, no SPIR-V). The target depends on it,
# so a shader error fails the build with glslang's message naming the shader
# file and line. Files are relative to the calling directory; a define may
# carry a value ("NAME 8"). Without glslangValidator: one warning,
# nothing checked. The shader interface is the file ssdf/CMakeLists.txt
# generates (global property SSDF_SHADER_INTERFACE_GLSL, built by the target
# ssdf_shader_interface_glsl), so this works from any directory after ssdf/.
find_program(GLSLANG_VALIDATOR glslangValidator)
set(_SSDF_GLSL_SCRIPT ${CMAKE_CURRENT_LIST_DIR}/GlslAssembleScript.cmake)
if(NOT GLSLANG_VALIDATOR)
  message(WARNING "glslangValidator not found (package glslang-tools): shaders are not validated at build time")
endif()

function(ssdf_validate_glsl)
  if(NOT GLSLANG_VALIDATOR)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TARGET;PROGRAM" "DEFINES;COMP;VERT;FRAG" ${ARGN})
  string(REPLACE ";" "|" defines_arg "${ARG_DEFINES}")
  get_property(interface GLOBAL PROPERTY SSDF_SHADER_INTERFACE_GLSL)
  if(NOT interface)
    message(FATAL_ERROR "ssdf_validate_glsl: no shader interface yet (call it after ssdf/CMakeLists.txt set it up)")
  endif()
  foreach(stage IN ITEMS comp vert frag)
    string(TOUPPER ${stage} key)
    if(NOT ARG_${key})
      continue()
    endif()
    set(files)
    foreach(f IN LISTS ARG_${key})
      get_filename_component(abs ${f} ABSOLUTE)
      list(APPEND files ${abs})
    endforeach()
    string(REPLACE ";" "|" files_arg "${files}")
    set(out ${CMAKE_CURRENT_BINARY_DIR}/glsl/${ARG_PROGRAM}.${stage})
    add_custom_command(
      OUTPUT ${out}.ok
      COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DINTERFACE=${interface} "-DDEFINES=${defines_arg}"
              "-DFILES=${files_arg}" -P ${_SSDF_GLSL_SCRIPT}
      COMMAND ${GLSLANG_VALIDATOR} ${out}
      COMMAND ${CMAKE_COMMAND} -E touch ${out}.ok
      DEPENDS ${files} ${interface} ssdf_shader_interface_glsl ${_SSDF_GLSL_SCRIPT}
      COMMENT "Validating GLSL ${ARG_PROGRAM}.${stage}"
      VERBATIM)
    target_sources(${ARG_TARGET} PRIVATE ${out}.ok)
  endforeach()
endfunction()
