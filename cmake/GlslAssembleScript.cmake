# Script mode of ssdf_validate_glsl (ValidateGlsl.cmake): writes OUT as the
# runtime assembles a stage (ssdf/src/gl.cpp assemble()): the version line,
# the generated shader interface (INTERFACE, as is), the #define lines, an
# empty line, then each source followed by a newline. A #line directive
# before the interface and each source (GL_GOOGLE_cpp_style_line_directive,
# glslang only) makes the validator name the file and its own line.
# Inputs: OUT, INTERFACE, DEFINES and FILES ("|"-separated).
string(REPLACE "|" ";" defines "${DEFINES}")
string(REPLACE "|" ";" files "${FILES}")
set(text "#version 450 core\n#extension GL_GOOGLE_cpp_style_line_directive : require\n")
file(READ "${INTERFACE}" interface)
string(APPEND text "#line 1 \"${INTERFACE}\"\n${interface}")
foreach(d IN LISTS defines)
  if(NOT d STREQUAL "")
    string(APPEND text "#define ${d}\n")
  endif()
endforeach()
string(APPEND text "\n")
foreach(f IN LISTS files)
  file(READ "${f}" src)
  string(APPEND text "#line 1 \"${f}\"\n${src}\n")
endforeach()
file(WRITE "${OUT}.tmp" "${text}")
execute_process(COMMAND ${CMAKE_COMMAND} -E copy_if_different "${OUT}.tmp" "${OUT}")
file(REMOVE "${OUT}.tmp")
