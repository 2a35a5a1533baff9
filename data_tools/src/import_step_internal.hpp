// import_step_internal.hpp — the tessellation half of the STEP importer
// (import_step_mesh.cpp), apart from the assembly walk (import_step.cpp) so
// that each stays readable. Internal; docs/architecture.md §6.
#pragma once

#include "import_internal.hpp"

#include <TopoDS_Shape.hxx>
#include <gp_Trsf.hxx>

#include <string>
#include <vector>

namespace data_tools::import_detail {

// One object of a part: a solid, or everything of the part outside its
// solids (its shells and loose faces, one compound; import_step_mesh.cpp
// says why not one object per shell).
struct StepPiece {
  TopoDS_Shape shape;
  std::string kind_name;  // "solid", "shell", "shells", "faces"
  int ordinal = 1;        // 1-based among pieces of that kind in the part
};
// The pieces of a part in explorer order; empty if it has no face at all.
std::vector<StepPiece> step_pieces(const TopoDS_Shape& part);

struct StepMeshParams {
  double deflection_model = 0.1;  // chordal deflection, model units
  double angle_rad = 0.5;         // angular deflection
  double model_unit_m = 1e-3;     // metres per model unit
  bool y_up = false;              // keep axes (else +Z up -> +Y up)
  bool parallel = false;          // BRepMesh on OCCT's thread pool (import_step.cpp says when)
};
// Deflection = max_error_m (in model units), the angle
// cad_angular_deflection(max_error_m).
StepMeshParams step_mesh_params(float max_error_m, double model_unit_m);

// A piece's triangles in part coordinates (model units, double).
struct StepPieceMesh {
  std::vector<double> positions;
  std::vector<uint32_t> indices;
  size_t triangle_count() const { return indices.size() / 3; }
};
struct StepPartMesh {
  std::vector<StepPieceMesh> pieces;  // parallel to the part's pieces
  uint64_t faces = 0;
  uint64_t faces_without_triangles = 0;
  double deflection_m = 0;            // largest deflection BRepMesh recorded on a face
};
// Tessellates the part once (BRepMesh_IncrementalMesh) and collects each
// piece's triangles, face orientation respected.
StepPartMesh tessellate_part(const TopoDS_Shape& part, const std::vector<StepPiece>& pieces,
                             const StepMeshParams& params);
// A piece placed in the world: part -> assembly placement, metres, +Y up.
ParsedMesh place_piece(const StepPieceMesh& piece, const gp_Trsf& placement, const StepMeshParams& params);
// Frees the part's triangulations (BRepTools::Clean).
void release_tessellation(const TopoDS_Shape& part);

}  // namespace data_tools::import_detail
