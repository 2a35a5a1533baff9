// STEP assemblies authored with OpenCASCADE's own writer (XCAF document ->
// STEPCAFControl_Writer), for the CAD importer's tests, its fuzz seeds
// (tests/fuzz/fuzz_import_cad_seeds.cpp) and bench/bench_import_cad.cpp.
// OCCT only: no test framework.
#pragma once

#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <STEPControl_Controller.hxx>
#include <STEPControl_StepModelType.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <gp_Ax2.hxx>
#include <gp_Trsf.hxx>

#include <filesystem>
#include <stdexcept>
#include <string>

namespace step_author {

namespace fs = std::filesystem;

// An assembly document: parts (shapes) and assemblies, named, instanced
// with locations, written as STEP by OCCT. Lengths in millimetres (OCCT's
// session unit), written in `unit` ("MM" or "M").
class StepAuthor {
 public:
  StepAuthor() {
    // OCCT's writer prints transfer statistics on stdout.
    Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream));
    // Defines the write.step.* parameters: before it, setting them is a no-op.
    STEPControl_Controller::Init();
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

}  // namespace step_author
