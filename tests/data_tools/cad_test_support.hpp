// Shared by the CAD importer tests (test_import_step*.cpp, test_import_ifc.cpp)
// and bench/bench_import_cad.cpp: STEP assemblies authored with
// OpenCASCADE's own writer (XCAF document -> STEPCAFControl_Writer), the
// minimum distance between two imported objects (Embree closest points,
// ssdf::reference), and running the IFC authoring script of the project's
// virtual environment.
#pragma once

#include "import_test_support.hpp"

#include <ssdf/reference/groundtruth.hpp>

#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <STEPControl_StepModelType.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <gp_Ax2.hxx>
#include <gp_Trsf.hxx>

namespace cad_test {

using namespace import_test;

// An assembly document: parts (shapes) and assemblies, named, instanced
// with locations, written as STEP by OCCT. Lengths in millimetres (OCCT's
// session unit), written in `unit` ("MM" or "M").
class StepAuthor {
 public:
  StepAuthor() {
    // OCCT's writer prints transfer statistics on stdout.
    Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream));
    app_ = XCAFApp_Application::GetApplication();
    app_->NewDocument("MDTV-XCAF", doc_);
    tool_ = XCAFDoc_DocumentTool::ShapeTool(doc_->Main());
  }
  ~StepAuthor() { app_->Close(doc_); }
  StepAuthor(const StepAuthor&) = delete;
  StepAuthor& operator=(const StepAuthor&) = delete;

  TDF_Label part(const std::string& name, const TopoDS_Shape& shape) {
    TDF_Label l = tool_->AddShape(shape, Standard_False);
    TDataStd_Name::Set(l, name.c_str());
    return l;
  }
  TDF_Label assembly(const std::string& name) {
    TDF_Label l = tool_->NewShape();
    TDataStd_Name::Set(l, name.c_str());
    return l;
  }
  TDF_Label instance(const TDF_Label& assembly, const TDF_Label& child, const gp_Trsf& placement,
                     const std::string& name = "") {
    TDF_Label c = tool_->AddComponent(assembly, child, TopLoc_Location(placement));
    if (!name.empty()) TDataStd_Name::Set(c, name.c_str());
    return c;
  }
  // schema: 1 AP214CD, 2 AP214DIS, 3 AP203, 4 AP214IS, 5 AP242DIS (write.step.schema).
  void write(const fs::path& path, const char* unit = "MM", int schema = 4) {
    tool_->UpdateAssemblies();
    Interface_Static::SetCVal("write.step.unit", unit);
    Interface_Static::SetIVal("write.step.schema", schema);
    STEPCAFControl_Writer w;
    w.SetNameMode(true);
    if (!w.Transfer(doc_, STEPControl_AsIs)) throw std::runtime_error("STEP transfer failed");
    if (w.Write(path.c_str()) != IFSelect_RetDone) throw std::runtime_error("STEP write failed: " + path.string());
    Interface_Static::SetCVal("write.step.unit", "MM");
    Interface_Static::SetIVal("write.step.schema", 1);
  }

 private:
  Handle(XCAFApp_Application) app_;
  Handle(TDocStd_Document) doc_;
  Handle(XCAFDoc_ShapeTool) tool_;
};

inline gp_Trsf translation(double x, double y, double z) {
  gp_Trsf t;
  t.SetTranslation(gp_Vec(x, y, z));
  return t;
}
inline TopoDS_Shape box(double dx, double dy, double dz) { return BRepPrimAPI_MakeBox(dx, dy, dz).Shape(); }
// Cylinder of radius r and height h, axis +Z through (cx, cy, 0).
inline TopoDS_Shape cylinder(double cx, double cy, double r, double h) {
  return BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(cx, cy, 0), gp_Dir(0, 0, 1)), r, h).Shape();
}

// Minimum distance between objects a and b of a package: every stored
// vertex of one against the other's triangles, both ways (exact closest
// points on triangles, Embree). Vertices lie on the tessellated surfaces, so
// this is the distance of the stored meshes up to the vertex sampling; for
// the flat faces and cylinder sides of the tests the closest points are
// vertices or lie on a face of the other mesh.
inline double min_distance(const vgr::Package& pkg, uint32_t a, uint32_t b) {
  auto vertices_and_scene = [&](uint32_t from, uint32_t to, std::vector<glm::vec3>& points) {
    ssdf::GroundTruthScene scene(1);
    for (uint32_t c : pkg.manifest().objects[to - 1].chunks) {
      vgr::ChunkMesh m = pkg.load_chunk(c);
      scene.add_mesh(to, m.positions, m.indices, pkg.manifest().objects[to - 1].transform);
    }
    for (uint32_t c : pkg.manifest().objects[from - 1].chunks) {
      vgr::ChunkMesh m = pkg.load_chunk(c);
      const glm::mat4& t = pkg.manifest().objects[from - 1].transform;
      for (size_t v = 0; v < m.vertex_count(); ++v)
        points.push_back(glm::vec3(t * glm::vec4(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2], 1)));
    }
    scene.commit();
    return scene;
  };
  double best = std::numeric_limits<double>::infinity();
  for (auto [from, to] : {std::pair{a, b}, std::pair{b, a}}) {
    std::vector<glm::vec3> points;
    ssdf::GroundTruthScene scene = vertices_and_scene(from, to, points);
    for (const ssdf::PointQueryResult& r : scene.query_points(points, std::numeric_limits<float>::infinity(), 0, {}, 1))
      best = std::min(best, double(r.distance));
  }
  return best;
}

inline uint32_t object_named(const vgr::Manifest& m, const std::string& name) {
  for (const vgr::ObjectInfo& o : m.objects)
    if (o.name == name) return o.id;
  ADD_FAILURE() << "no object named '" << name << "'";
  return 1;
}

// The project's virtual environment with ifcopenshell (scripts/install-deps.sh).
inline std::string venv_python() {
  if (const char* p = std::getenv("SSDF_IFC_PYTHON")) return p;
  return std::string(SSDF_SOURCE_DIR) + "/.venv/bin/python3";
}

}  // namespace cad_test
