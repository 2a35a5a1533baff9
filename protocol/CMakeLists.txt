# protocol: wire framing, FlatBuffers messages, validation (docs/architecture.md §7).
# Depends on nothing of ours (client/ links it without vgr or ssdf).
find_package(FlatBuffers REQUIRED CONFIG)
find_program(SSDF_FLATC flatc REQUIRED)

# Generated at build time from the schema; re-runs whenever the schema or
# flatc changes. The generated header is private to protocol/src.
set(PROTOCOL_SCHEMA ${CMAKE_CURRENT_SOURCE_DIR}/schema/ssdf.fbs)
set(PROTOCOL_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(PROTOCOL_GEN_HEADER ${PROTOCOL_GEN_DIR}/ssdf_generated.h)
add_custom_command(
  OUTPUT ${PROTOCOL_GEN_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROTOCOL_GEN_DIR}
  COMMAND ${SSDF_FLATC} --cpp --scoped-enums -o ${PROTOCOL_GEN_DIR} ${PROTOCOL_SCHEMA}
  DEPENDS ${PROTOCOL_SCHEMA} ${SSDF_FLATC}
  COMMENT "flatc --cpp protocol/schema/ssdf.fbs"
  VERBATIM)
add_custom_target(protocol_schema DEPENDS ${PROTOCOL_GEN_HEADER})

add_library(protocol
  src/version.cpp
  src/frame.cpp
  src/messages.cpp
  src/messages_decode.cpp
  src/messages_encode.cpp
  src/sync_client.cpp
  ${PROTOCOL_GEN_HEADER})
add_library(protocol::protocol ALIAS protocol)
add_dependencies(protocol protocol_schema)
target_include_directories(protocol PUBLIC include PRIVATE ${PROTOCOL_GEN_DIR})
# Only FlatBuffers' headers are used (builder, verifier); the include path
# comes with the imported target's interface.
target_include_directories(protocol SYSTEM PRIVATE $<TARGET_PROPERTY:flatbuffers::flatbuffers,INTERFACE_INCLUDE_DIRECTORIES>)
# Fuzz builds: the frame decoder and verifiers carry the fuzzer's coverage (fuzz_frame).
ssdf_fuzz_instrument(protocol)
