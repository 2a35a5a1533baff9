// STEP (AP203 / AP214 / AP242) import through OpenCASCADE's STEPCAF reader
// (docs/architecture.md §6, §9; data_tools/import.hpp).
//
// What is kept: the assembly tree (XCAF labels: assemblies, components with
// their locations, parts), product and instance names, instance transforms.
// Every solid of a part instance is an object, and so is every shell that
// belongs to no solid; a part's faces outside any shell form one more
// object. Ids follow the assembly tree depth first.
//
// Tessellation: BRepMesh_IncrementalMesh with an absolute chordal deflection
// of --max-error-mm (in the model's units) and an angular deflection that
// follows it (import_step_mesh.cpp). Each part is tessellated once for all
// its instances, in part order; its triangles are transformed per instance
// and handed to the writer, then the part's triangulation is freed
// (BRepTools::Clean), so at most one part's tessellation is in memory. The
// B-rep itself stays loaded (OCCT reads the whole file; it is small next to
// its tessellation).
//
// Units: OCCT converts lengths to its session unit (millimetres unless
// changed) while reading; the importer scales that to metres and records
// the file's own unit (Manifest::source_units). Axes: +Z up turned +Y up
// unless ImportOptions::step_up is Y.
#include "import_internal.hpp"
#include "import_step_internal.hpp"

#include <Interface_Check.hxx>
#include <Interface_CheckIterator.hxx>
#include <Interface_InterfaceModel.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <STEPCAFControl_Reader.hxx>
#include <STEPControl_Reader.hxx>
#include <Standard_Failure.hxx>
#include <TCollection_AsciiString.hxx>
#include <TColStd_SequenceOfAsciiString.hxx>
#include <TDF_LabelSequence.hxx>
#include <TDF_Tool.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <UnitsMethods.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <XSControl_WorkSession.hxx>

#include <algorithm>
#include <cctype>
#include <map>
#include <mutex>

namespace data_tools::import_detail {

namespace {

// OCCT prints load and transfer diagnostics on stdout through its default
// messenger; stdout belongs to the tool's result line (and --json), and the
// importer reports failures itself.
void silence_occt() {
  static std::once_flag once;
  std::call_once(once, [] { Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream)); });
}

// The application protocol of a FILE_SCHEMA name, "" if OCCT's reader is
// not meant for it.
std::string step_protocol(const std::string& schema) {
  auto starts = [&](const char* p) { return schema.rfind(p, 0) == 0; };
  if (starts("CONFIG_CONTROL_DESIGN") || starts("CONFIG_CONTROL_3D_DESIGN")) return "STEP AP203";
  if (starts("AP203_CONFIGURATION_CONTROLLED_3D_DESIGN")) return "STEP AP203e2";
  if (starts("AUTOMOTIVE_DESIGN")) return "STEP AP214";
  if (starts("AP242_MANAGED_MODEL_BASED_3D_ENGINEERING")) return "STEP AP242";
  if (starts("AP214") || starts("AP242")) return "STEP " + schema.substr(0, 5);
  return {};
}

// An XCAF document, closed when the importer is done with it (the
// application keeps every open document alive otherwise).
class XcafDocument {
 public:
  XcafDocument() : app_(XCAFApp_Application::GetApplication()) { app_->NewDocument("MDTV-XCAF", doc_); }
  ~XcafDocument() {
    if (!doc_.IsNull() && doc_->CanClose() == CDM_CCS_OK) app_->Close(doc_);
  }
  XcafDocument(const XcafDocument&) = delete;
  XcafDocument& operator=(const XcafDocument&) = delete;
  Handle(TDocStd_Document)& get() { return doc_; }

 private:
  Handle(XCAFApp_Application) app_;
  Handle(TDocStd_Document) doc_;
};

std::string label_name(const TDF_Label& label) {
  Handle(TDataStd_Name) attr;
  if (!label.FindAttribute(TDataStd_Name::GetID(), attr)) return {};
  // Non-ASCII names become UTF-8 (the manifest's encoding).
  return TCollection_AsciiString(attr->Get()).ToCString();
}

// The first load failure OCCT recorded, as "entity #N: message".
std::string first_load_failure(STEPControl_Reader& reader) {
  Handle(XSControl_WorkSession) ws = reader.WS();
  if (ws.IsNull() || ws->Model().IsNull()) return {};
  Interface_CheckIterator checks = ws->ModelCheckList();
  for (checks.Start(); checks.More(); checks.Next()) {
    const Handle(Interface_Check)& c = checks.Value();
    if (c.IsNull() || !c->HasFailed() || c->NbFails() < 1) continue;
    std::string where = checks.Number() > 0 ? "entity #" + std::to_string(checks.Number()) + ": " : "";
    std::string what = c->CFail(1);
    if (what.size() > 160) what.resize(160);
    return where + what;
  }
  return {};
}

// One part (an XCAF simple shape) and every place it is instanced.
struct Part {
  std::string name;          // product name
  TopoDS_Shape shape;
  std::vector<StepPiece> pieces;
  struct Instance {
    gp_Trsf placement;       // part -> world, model units
    std::vector<uint32_t> objects;  // one sink handle per piece
  };
  std::vector<Instance> instances;
};

class AssemblyWalker {
 public:
  AssemblyWalker(const std::string& file, ImportSink& sink) : file_(file), sink_(sink) {}

  void walk(const Handle(XCAFDoc_ShapeTool)& tool) {
    TDF_LabelSequence roots;
    tool->GetFreeShapes(roots);
    std::map<std::string, int> seen;
    for (int i = 1; i <= roots.Length(); ++i) {
      const TDF_Label& root = roots.Value(i);
      TDF_Label ref = root;
      if (XCAFDoc_ShapeTool::IsReference(root)) XCAFDoc_ShapeTool::GetReferredShape(root, ref);
      std::string segment = unique_segment(seen, label_name(root), label_name(ref), "root");
      visit(ref, XCAFDoc_ShapeTool::GetLocation(root), segment, 0);
    }
  }

  std::vector<Part>& parts() { return parts_; }
  uint64_t piece_instances() const { return piece_instances_; }

 private:
  // "Bracket", or "Bracket:2" for the second sibling of that name: the path
  // names one instance.
  static std::string unique_segment(std::map<std::string, int>& seen, std::string instance, const std::string& product,
                                    const char* fallback) {
    // OCCT names unnamed components after their label entry ("=>[0:1:1:2]")
    // and many writers (OCCT's among them) put the bare NAUO number in the
    // instance name: neither says anything, the product name does.
    const bool numeric = !instance.empty() && std::all_of(instance.begin(), instance.end(), [](unsigned char c) {
      return std::isdigit(c);
    });
    if (instance.empty() || numeric || instance.rfind("=>", 0) == 0) instance = product;
    if (instance.empty()) instance = fallback;
    for (char& c : instance)
      if (c == '/') c = '|';  // '/' separates the path
    int n = ++seen[instance];
    return n == 1 ? instance : instance + ":" + std::to_string(n);
  }

  void visit(const TDF_Label& label, const TopLoc_Location& loc, const std::string& path, int depth) {
    if (depth > 64) fail(file_, "'" + path + "': assembly nesting deeper than 64 levels (a cycle?)");
    if (XCAFDoc_ShapeTool::IsAssembly(label)) {
      TDF_LabelSequence comps;
      XCAFDoc_ShapeTool::GetComponents(label, comps);
      std::map<std::string, int> seen;
      for (int i = 1; i <= comps.Length(); ++i) {
        const TDF_Label& comp = comps.Value(i);
        TDF_Label ref;
        if (!XCAFDoc_ShapeTool::GetReferredShape(comp, ref))
          fail(file_, "'" + path + "': component " + std::to_string(i) + " refers to no shape");
        std::string segment = unique_segment(seen, label_name(comp), label_name(ref), "component");
        visit(ref, loc * XCAFDoc_ShapeTool::GetLocation(comp), path + "/" + segment, depth + 1);
      }
      return;
    }
    add_instance(label, loc, path);
  }

  void add_instance(const TDF_Label& label, const TopLoc_Location& loc, const std::string& path) {
    TCollection_AsciiString entry;
    TDF_Tool::Entry(label, entry);
    auto [it, inserted] = part_of_label_.try_emplace(entry.ToCString(), parts_.size());
    if (inserted) {
      Part p;
      p.name = label_name(label);
      p.shape = XCAFDoc_ShapeTool::GetShape(label);
      p.pieces = step_pieces(p.shape);
      parts_.push_back(std::move(p));
    }
    Part& part = parts_[it->second];
    const std::string parent = path.substr(0, path.rfind('/') == std::string::npos ? 0 : path.rfind('/'));
    const std::string leaf = path.substr(path.rfind('/') == std::string::npos ? 0 : path.rfind('/') + 1);
    if (part.pieces.empty()) {
      const std::string what = "part '" + path + "'" + (part.name.empty() ? "" : " (product '" + part.name + "')") +
                               ": no geometry (no solid, shell or face)";
      if (!sink_.options->skip_empty) fail(file_, what + "; pass --skip-empty to leave such parts out");
      sink_.notes.push_back(what + ", left out");
      return;
    }
    Part::Instance inst;
    inst.placement = loc.Transformation();
    for (size_t k = 0; k < part.pieces.size(); ++k) {
      const StepPiece& piece = part.pieces[k];
      const std::string suffix = part.pieces.size() > 1 ? "#" + piece.kind_name + std::to_string(piece.ordinal) : "";
      vgr::ObjectSource src{path + suffix, part.name, "STEP " + piece.kind_name, parent};
      inst.objects.push_back(sink_.declare_object(leaf + (suffix.empty() ? "" : " " + suffix.substr(1)), src));
    }
    piece_instances_ += part.pieces.size();
    part.instances.push_back(std::move(inst));
  }

  const std::string& file_;
  ImportSink& sink_;
  std::vector<Part> parts_;
  std::map<std::string, size_t> part_of_label_;  // by label entry ("0:1:1:3")
  uint64_t piece_instances_ = 0;
};

}  // namespace

void parse_step(const std::string& file, const std::filesystem::path& path, ImportSink& sink) {
  const P21Header header = read_p21_header(file, path);
  const std::string protocol = step_protocol(header.schema);
  if (protocol.empty())
    fail(file, "unsupported schema '" + header.schema + "' (expected STEP AP203, AP214 or AP242" +
                   (header.schema.rfind("IFC", 0) == 0 ? "; IFC files need the .ifc extension)" : ")"));
  silence_occt();
  const ImportOptions& options = *sink.options;
  ProgressThrottle progress(sink);
  progress(file + ": reading " + protocol + " (OpenCASCADE)", true);
  try {
    XcafDocument doc;
    STEPCAFControl_Reader reader;
    reader.SetNameMode(true);
    reader.SetColorMode(false);
    reader.SetLayerMode(false);
    reader.SetPropsMode(false);
    reader.SetGDTMode(false);
    reader.SetMatMode(false);
    reader.SetViewMode(false);
    const IFSelect_ReturnStatus status = reader.ReadFile(path.c_str());
    if (status != IFSelect_RetDone) {
      std::string why = first_load_failure(reader.ChangeReader());
      fail(file, "OpenCASCADE could not read it" + (why.empty() ? std::string() : ": " + why));
    }
    // The file's own length unit, for the record ("MILLIMETRE" -> "millimetre").
    TColStd_SequenceOfAsciiString lengths, angles, solid_angles;
    reader.ChangeReader().FileUnits(lengths, angles, solid_angles);
    std::string units = lengths.IsEmpty() ? std::string("unknown") : lengths.First().ToCString();
    std::transform(units.begin(), units.end(), units.begin(), [](unsigned char c) { return char(std::tolower(c)); });

    progress(file + ": transferring the assembly tree", true);
    if (!reader.Transfer(doc.get())) {
      std::string why = first_load_failure(reader.ChangeReader());
      fail(file, "no shape could be transferred from it" + (why.empty() ? std::string() : ": " + why));
    }
    // Shapes are in OCCT's session unit now: millimetres per model unit.
    const double model_unit_m = UnitsMethods::GetCasCadeLengthUnit() * 1e-3;
    Handle(XCAFDoc_ShapeTool) tool = XCAFDoc_DocumentTool::ShapeTool(doc.get()->Main());
    AssemblyWalker walker(file, sink);
    walker.walk(tool);
    if (walker.parts().empty()) fail(file, "the file holds no part with geometry");

    StepMeshParams mp = step_mesh_params(options.writer.max_error_m, model_unit_m);
    mp.y_up = options.step_up == StepUpAxis::Y;
    uint64_t done = 0, triangles = 0;
    double worst_deflection_m = 0;
    for (Part& part : walker.parts()) {
      if (part.instances.empty()) continue;
      StepPartMesh mesh = tessellate_part(part.shape, part.pieces, mp);
      worst_deflection_m = std::max(worst_deflection_m, mesh.deflection_m);
      sink.source_faces += mesh.faces * part.instances.size();
      for (size_t k = 0; k < part.pieces.size(); ++k) {
        if (mesh.pieces[k].triangle_count() == 0) {
          const std::string what = "part '" + part.name + "' " + part.pieces[k].kind_name + " " +
                                   std::to_string(part.pieces[k].ordinal) + ": tessellation gave no triangles (" +
                                   std::to_string(mesh.faces_without_triangles) + " faces failed)";
          if (!options.skip_empty) fail(file, what + "; pass --skip-empty to leave it out");
          sink.notes.push_back(what + ", left out");
          continue;
        }
        if (mesh.faces_without_triangles)
          sink.notes.push_back("part '" + part.name + "': " + std::to_string(mesh.faces_without_triangles) +
                               " faces could not be tessellated and are missing");
      }
      for (const Part::Instance& inst : part.instances) {
        for (size_t k = 0; k < part.pieces.size(); ++k) {
          ParsedMesh world = place_piece(mesh.pieces[k], inst.placement, mp);
          triangles += world.triangle_count();
          if (world.triangle_count()) sink.add_mesh(inst.objects[k], world);
          ++done;
          if (progress.due()) progress(progress_bar(file, done, walker.piece_instances(), "objects", triangles));
        }
      }
      release_tessellation(part.shape);  // the next part's tessellation replaces this one
    }
    progress(progress_bar(file, done, walker.piece_instances(), "objects", triangles), true);
    // The recorded bound: the requested deflection, or what BRepMesh stored
    // on a face if that is larger (it relaxes it on tiny faces).
    const float tess = float(std::max(double(options.writer.max_error_m), worst_deflection_m));
    sink.set_source_model(protocol, units, mp.y_up ? vgr::UpAxisConversion::None : vgr::UpAxisConversion::ZUpToYUp,
                          tess);
  } catch (const Standard_Failure& e) {
    fail(file, std::string("OpenCASCADE: ") + e.DynamicType()->Name() + ": " + e.GetMessageString());
  }
}

}  // namespace data_tools::import_detail
