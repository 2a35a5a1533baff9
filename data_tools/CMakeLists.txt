# data_tools: importers, factory generator, package writer, check, VDB bake
# (docs/architecture.md §6, §9). ssdf-data is a thin main over this library.
# It writes packages through vgr::format only: no GL, EGL or Embree here.

# OpenSubdiv (factory cages) and OpenVDB (bake-vdb; only src/vdb_bake.cpp
# includes it): cmake/SsdfDependencies.cmake has the Debian pitfalls.
ssdf_find_opensubdiv()
ssdf_find_openvdb()

# Importers (src/import_*.cpp) and the package writer, apart so that the
# import fuzzer links exactly the parsers (instrumented in SSDF_FUZZ builds).
# tinygltf is header-only (its implementation in src/import_tinygltf.cpp;
# Debian's libtinygltf.so is not linked) and libdraco decodes
# KHR_draco_mesh_compression in import_gltf_draco.cpp.
find_package(draco REQUIRED)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
# STEP: OpenCASCADE 7.6 from Debian (libocct-data-exchange-dev,
# libocct-modeling-algorithms-dev); only import_step*.cpp include it.
# (Its version file accepts only an exact match, so the minimum is checked here.)
find_package(OpenCASCADE REQUIRED CONFIG)
if(OpenCASCADE_VERSION VERSION_LESS 7.6)
  message(FATAL_ERROR "OpenCASCADE ${OpenCASCADE_VERSION} found, the STEP importer needs 7.6 or newer")
endif()
set(SSDF_OCCT_LIBS TKXDESTEP TKXCAF TKLCAF TKCAF TKSTEP TKXSBase TKMesh TKBRep TKTopAlgo TKG3d TKMath TKernel)
add_library(data_tools_import
  src/import.cpp
  src/import_cad_stream.cpp
  src/import_gltf.cpp
  src/import_gltf_container.cpp
  src/import_gltf_draco.cpp
  src/import_gltf_mesh.cpp
  src/import_ifc.cpp
  src/import_obj.cpp
  src/import_p21.cpp
  src/import_ply.cpp
  src/import_step.cpp
  src/import_step_mesh.cpp
  src/import_stl.cpp
  src/import_tinygltf.cpp
  src/package_writer.cpp)
add_library(data_tools::import ALIAS data_tools_import)
target_include_directories(data_tools_import PUBLIC include PRIVATE ${TINYGLTF_INCLUDE_DIR})
target_include_directories(data_tools_import SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(data_tools_import
  PUBLIC vgr::format
  PRIVATE nlohmann_json::nlohmann_json draco::draco Threads::Threads ${SSDF_OCCT_LIBS})
ssdf_fuzz_instrument(data_tools_import)
# IFC: IfcOpenShell from PyPI in the project's virtual environment
# (scripts/install-deps.sh makes ${SSDF_VENV_DIR}); the helper script is
# embedded, so the built ssdf-data needs only that interpreter.
set(SSDF_VENV_DIR "${PROJECT_SOURCE_DIR}/.venv" CACHE PATH "Python virtual environment with ifcopenshell")
ssdf_embed_files(TARGET data_tools_import NAMESPACE data_tools::embedded FILES python/ifc_export.py)
target_compile_definitions(data_tools_import PRIVATE SSDF_IFC_PYTHON_DEFAULT="${SSDF_VENV_DIR}/bin/python3")

add_library(data_tools
  src/check.cpp
  src/factory.cpp
  src/factory_conveyor.cpp
  src/factory_hall.cpp
  src/factory_layout.cpp
  src/factory_mesh.cpp
  src/factory_robot.cpp
  src/vdb_bake.cpp)
add_library(data_tools::data_tools ALIAS data_tools)
target_include_directories(data_tools PUBLIC include PRIVATE ${OSD_INCLUDE_DIR})
target_link_libraries(data_tools
  PUBLIC data_tools::import vgr::format ssdf::distance_grid_format
  PRIVATE nlohmann_json::nlohmann_json ${OSD_CPU_LIBRARY} OpenVDB::openvdb Threads::Threads)

add_executable(ssdf-data tools/ssdf_data_main.cpp)
target_link_libraries(ssdf-data PRIVATE data_tools nlohmann_json::nlohmann_json)
