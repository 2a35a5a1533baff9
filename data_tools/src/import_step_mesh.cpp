// Tessellation of STEP parts (import_step_internal.hpp): BRepMesh once per
// part, triangles per piece, placement per instance.
#include "import_step_internal.hpp"

#include <BRepMesh_IncrementalMesh.hxx>
#include <BRepTools.hxx>
#include <BRep_Builder.hxx>
#include <BRep_Tool.hxx>
#include <Poly_Triangulation.hxx>
#include <TopExp_Explorer.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Compound.hxx>
#include <TopoDS_Face.hxx>

#include <algorithm>
#include <cmath>

namespace data_tools::import_detail {

std::vector<StepPiece> step_pieces(const TopoDS_Shape& part) {
  std::vector<StepPiece> out;
  if (part.IsNull()) return out;
  auto has_face = [](const TopoDS_Shape& s) { return TopExp_Explorer(s, TopAbs_FACE).More(); };
  int n = 0;
  for (TopExp_Explorer e(part, TopAbs_SOLID); e.More(); e.Next())
    if (has_face(e.Current())) out.push_back({e.Current(), "solid", ++n});
  // Shells outside solids and loose faces: one object per part. OCCT's
  // shape healing on read (ShapeFix_Shell) splits a STEP shell into its
  // connected components, so "a shell" after reading is an artefact of the
  // reader, not of the model (an open shell of 3000 unconnected triangles
  // comes back as 3000 shells); the part is the unit the author meant.
  TopoDS_Compound surfaces;
  BRep_Builder builder;
  builder.MakeCompound(surfaces);
  int shells = 0, faces = 0;
  for (TopExp_Explorer e(part, TopAbs_SHELL, TopAbs_SOLID); e.More(); e.Next())
    if (has_face(e.Current())) {
      builder.Add(surfaces, e.Current());
      ++shells;
    }
  for (TopExp_Explorer e(part, TopAbs_FACE, TopAbs_SHELL); e.More(); e.Next()) {
    builder.Add(surfaces, e.Current());
    ++faces;
  }
  if (shells + faces > 0) out.push_back({surfaces, faces ? "faces" : shells == 1 ? "shell" : "shells", 1});
  return out;
}

StepMeshParams step_mesh_params(float max_error_m, double model_unit_m) {
  StepMeshParams p;
  p.model_unit_m = model_unit_m;
  p.deflection_model = double(max_error_m) / model_unit_m;
  p.angle_rad = cad_angular_deflection(max_error_m);
  return p;
}

StepPartMesh tessellate_part(const TopoDS_Shape& part, const std::vector<StepPiece>& pieces,
                             const StepMeshParams& params) {
  // Absolute deflection (relative = false): a bound in model units for every
  // face, whatever its size.
  BRepMesh_IncrementalMesh mesher(part, params.deflection_model, Standard_False, params.angle_rad,
                                  params.parallel ? Standard_True : Standard_False);
  StepPartMesh out;
  out.pieces.resize(pieces.size());
  for (size_t k = 0; k < pieces.size(); ++k) {
    StepPieceMesh& pm = out.pieces[k];
    for (TopExp_Explorer e(pieces[k].shape, TopAbs_FACE); e.More(); e.Next()) {
      const TopoDS_Face& face = TopoDS::Face(e.Current());
      ++out.faces;
      TopLoc_Location loc;
      const Handle(Poly_Triangulation)& tri = BRep_Tool::Triangulation(face, loc);
      if (tri.IsNull() || tri->NbTriangles() == 0) {
        ++out.faces_without_triangles;
        continue;
      }
      out.deflection_m = std::max(out.deflection_m, tri->Deflection() * params.model_unit_m);
      const gp_Trsf t = loc.Transformation();
      const uint32_t base = static_cast<uint32_t>(pm.positions.size() / 3);
      for (int i = 1; i <= tri->NbNodes(); ++i) {
        gp_Pnt p = tri->Node(i).Transformed(t);
        pm.positions.insert(pm.positions.end(), {p.X(), p.Y(), p.Z()});
      }
      // A reversed face's triangles wind the other way (outward normals).
      const bool reversed = face.Orientation() == TopAbs_REVERSED;
      for (int i = 1; i <= tri->NbTriangles(); ++i) {
        int a, b, c;
        tri->Triangle(i).Get(a, b, c);
        if (reversed) std::swap(b, c);
        // Poly_Triangulation indices are 1-based and checked by OCCT
        // against NbNodes when it builds them.
        pm.indices.insert(pm.indices.end(), {base + uint32_t(a - 1), base + uint32_t(b - 1), base + uint32_t(c - 1)});
      }
    }
  }
  return out;
}

ParsedMesh place_piece(const StepPieceMesh& piece, const gp_Trsf& placement, const StepMeshParams& params) {
  ParsedMesh out;
  out.positions.resize(piece.positions.size());
  for (size_t i = 0; i + 2 < piece.positions.size(); i += 3) {
    gp_XYZ p(piece.positions[i], piece.positions[i + 1], piece.positions[i + 2]);
    placement.Transforms(p);
    const double s = params.model_unit_m;
    out.positions[i] = float(p.X() * s);
    out.positions[i + 1] = float(p.Y() * s);
    out.positions[i + 2] = float(p.Z() * s);
  }
  if (!params.y_up) z_up_to_y_up(out.positions);
  out.indices = piece.indices;
  return out;
}

void release_tessellation(const TopoDS_Shape& part) { BRepTools::Clean(part); }

}  // namespace data_tools::import_detail
