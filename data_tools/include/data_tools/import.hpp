// data_tools/import.hpp — `ssdf-data import` (docs/architecture.md §6, §9).
//
// Formats by extension: .gltf/.glb (glTF 2.0, KHR_draco_mesh_compression,
// node transforms and hierarchy applied), .obj, .ply, .stl, .step/.stp
// (OpenCASCADE; import_step.cpp) and .ifc (IfcOpenShell through a Python
// helper; import_ifc.cpp). Objects: one per glTF node with a mesh, one per
// OBJ `o`/`g` group, one per STEP solid or shell instance, one per IFC
// product with geometry, else one per input file; ids from 1 in input order.
// Geometry is converted to metres, +Y up.
//
// CAD formats (STEP, IFC) are tessellated here: the chordal deviation is
// --max-error-mm (the same bound as the quantisation; the package records
// both, Manifest::tessellation_error_m and max_error_m), objects carry their
// source identifiers (vgr::ObjectSource), and the file's length unit and
// up axis are converted (Manifest::source_units, up_axis_conversion). STEP
// has no up-axis field: CAD models are +Z up by convention, so STEP is
// turned +Z -> +Y unless ImportOptions::step_up says +Y. IFC is +Z up by
// definition (IFC4 §8.18.3.1 IfcGeometricRepresentationContext) and always
// turned. Parts and products are streamed one at a time to the writer.
//
// Units and axes: glTF is metres, +Y up, right-handed by definition (glTF
// 2.0 spec §3.4), so its node transforms are applied through the whole
// hierarchy (matrix or TRS) and the result is stored as is. OBJ, PLY and
// STL carry no units or up axis: their coordinates are taken as metres,
// +Y up, unchanged — convert before importing if a file means millimetres.
//
// Objects: glTF — one per node with a mesh, in scene order (default scene,
// else every root node), depth first; a mesh instanced by several nodes
// becomes several objects, each with its own world-space geometry (object
// transform = identity). Node name, else mesh name, else "node<N>". Primitive
// modes TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN are imported; POINTS and
// LINE* primitives are skipped and counted. Without indices a primitive is
// non-indexed. OBJ — one object per `o`/`g` name (faces of a repeated name
// join the first object of that name); faces before any group, or a file
// without groups, give one object named after the file stem. PLY / STL —
// one object per file, named after the file stem. Polygons (OBJ, PLY) are
// fan-triangulated.
//
// Degenerate triangles (repeated index or zero area) are kept by the parsers
// and dropped by the PackageWriter, which counts them (package_writer.hpp):
// triangles_in - dropped_degenerate == triangles_written.
//
// Hostile input: every count, offset and index is checked against the bytes
// present before it is used or allocated from; a defect throws ImportError
// "<file>: <where>: <defect>", never a crash.
#pragma once

#include <data_tools/package_writer.hpp>

#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace data_tools {

// A defect in an input file; the message names the file and the defect.
class ImportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The up axis of STEP input (STEP files do not record one).
enum class StepUpAxis { Z, Y };

struct ImportOptions {
  WriterOptions writer;   // chunk size, --max-error-mm (also the CAD chordal deviation), overwrite
  StepUpAxis step_up = StepUpAxis::Z;
  // A STEP part or IFC product whose geometry yields no triangles fails the
  // import naming it (the default), or, with skip_empty, is left out with a
  // note. IFC products without any representation are never objects.
  bool skip_empty = false;
  // The Python interpreter that has ifcopenshell (IFC import). Empty: the
  // environment variable SSDF_IFC_PYTHON, else the project's virtual
  // environment fixed at configure time (scripts/install-deps.sh makes it).
  std::string ifc_python;
};

struct ImportReport {
  uint32_t objects = 0;
  uint64_t triangles_in = 0;       // triangles read from the inputs
  uint64_t triangles_written = 0;  // stored (after dropping degenerate ones)
  uint64_t dropped_degenerate = 0;
  uint32_t chunks = 0;
  uint64_t skipped_primitives = 0;  // glTF points/lines primitives, OBJ `l`/`p` statements
  std::vector<std::string> notes;   // "<file>: <what was skipped or tolerated>", one line each
  uint64_t source_faces = 0;        // STEP B-rep faces tessellated; IFC products read
  uint64_t peak_rss_bytes = 0;      // this process's peak resident set (getrusage) after the import
  uint64_t helper_peak_rss_bytes = 0;  // the IFC helper process's peak resident set, 0 without one
};

// Imports all inputs into one package at `out`. Throws ImportError (bad
// input) or std::runtime_error (I/O); nothing is left at `out` on failure.
// progress(message) is called with human-readable progress lines.
ImportReport import_files(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& out,
                          const ImportOptions& options,
                          const std::function<void(const std::string&)>& progress = {});

}  // namespace data_tools
