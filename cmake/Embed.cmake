# ssdf_embed_files(TARGET target NAMESPACE ns FILES f1 f2 ...)
#
# Embeds text files (shaders) into a generated C++ source at build time
# (after Tracy's Embed()). Each file becomes
#   inline constexpr std::string_view ns::<stem>_<ext> = R"...";
# in the generated header <target>_embedded.hpp, regenerated whenever a file
# changes (proper DEPENDS), so shader edits need no manual step.
set(_SSDF_EMBED_SCRIPT ${CMAKE_CURRENT_LIST_DIR}/EmbedScript.cmake)

function(ssdf_embed_files)
  cmake_parse_arguments(ARG "" "TARGET;NAMESPACE" "FILES" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/embedded)
  set(header ${out_dir}/${ARG_TARGET}_embedded.hpp)
  set(abs_files)
  foreach(f IN LISTS ARG_FILES)
    get_filename_component(abs ${f} ABSOLUTE)
    list(APPEND abs_files ${abs})
  endforeach()
  string(REPLACE ";" "|" files_arg "${abs_files}")
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${CMAKE_COMMAND} -DOUT=${header} -DNAMESPACE=${ARG_NAMESPACE}
            "-DFILES=${files_arg}" -P ${_SSDF_EMBED_SCRIPT}
    DEPENDS ${abs_files} ${_SSDF_EMBED_SCRIPT}
    COMMENT "Embedding ${ARG_NAMESPACE} files"
    VERBATIM)
  target_sources(${ARG_TARGET} PRIVATE ${header})
  target_include_directories(${ARG_TARGET} PRIVATE ${out_dir})
endfunction()
