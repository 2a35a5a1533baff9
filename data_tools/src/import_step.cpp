// STEP (AP203 / AP214 / AP242) import through OpenCASCADE's STEPCAF reader
// (docs/architecture.md §6, §9; data_tools/import.hpp).
//
// What is kept: the assembly tree (XCAF labels: assemblies, components with
// their locations, parts), product and instance names, instance transforms.
// Every solid of a part instance is an object; the part's shells and faces
// outside solids form one more object (OCCT's healing splits shells into
// connected components on read: import_step_mesh.cpp). Ids follow the
// assembly tree depth first.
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

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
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

namespace {

// Runs in the forked reader process (parse_step below): reads, walks,
// tessellates and hands everything to `sink`, which writes records.
void read_step(const std::string& file, const std::filesystem::path& path, const std::string& protocol,
               ImportSink& sink, bool parallel) {
  silence_occt();
  const ImportOptions& options = *sink.options;
  const vgr::UpAxisConversion up =
      options.step_up == StepUpAxis::Y ? vgr::UpAxisConversion::None : vgr::UpAxisConversion::ZUpToYUp;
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
    sink.set_source_model(protocol, units, up, options.writer.max_error_m);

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
    if (sink.begin_objects) sink.begin_objects(walker.piece_instances());

    StepMeshParams mp = step_mesh_params(options.writer.max_error_m, model_unit_m);
    mp.parallel = parallel;
    mp.y_up = true;  // the importer turns the axes (the stream's header says "up")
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
          sink.add_mesh(inst.objects[k], world);
        }
      }
      release_tessellation(part.shape);  // the next part's tessellation replaces this one
    }
    // The recorded bound: the requested deflection, or what BRepMesh stored
    // on a face if that is larger (it relaxes it on tiny faces).
    const float tess = float(std::max(double(options.writer.max_error_m), worst_deflection_m));
    sink.set_source_model(protocol, units, up, tess);
  } catch (const Standard_Failure& e) {
    fail(file, std::string("OpenCASCADE: ") + e.DynamicType()->Name() + ": " + e.GetMessageString());
  }
}

// The forked child: the sink writes declare / product records; the header
// goes out once the walk knows how many objects come. Ends with _exit: no
// destructor or atexit handler of the parent's state runs twice.
[[noreturn]] void run_step_reader(const std::string& file, const std::filesystem::path& path,
                                  const std::string& protocol, const ImportOptions& options, int out_fd, int in_fd,
                                  bool parallel) {
  ::close(in_fd);
  ::signal(SIGPIPE, SIG_DFL);
  // A crash in OCCT ends this process by its signal, which the parent
  // reports; handlers inherited from the parent (a sanitizer's, a fuzzer's
  // that would write the parent's input as a crash artefact) must not run.
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL}) ::signal(sig, SIG_DFL);
  int rc = 0;
  {
    CadStreamWriter out(out_fd);
    ImportSink sink;
    sink.options = &options;
    std::string units;
    vgr::UpAxisConversion up = vgr::UpAxisConversion::None;
    float tessellation = 0;
    std::vector<nlohmann::json> pending;  // declarations before the header
    bool header_sent = false;
    uint32_t next = 0;
    sink.set_source_model = [&](const std::string&, const std::string& u, vgr::UpAxisConversion a, float t) {
      units = u;
      up = a;
      tessellation = t;
    };
    sink.declare_object = [&](const std::string& name, const vgr::ObjectSource& src) {
      pending.push_back({{"type", "declare"}, {"step_id", ++next}, {"object_name", name}, {"source_id", src.id},
                         {"name", src.name}, {"class", src.cls}, {"path", src.path}});
      return next;
    };
    sink.begin_objects = [&](uint64_t total) {
      header_sent = true;
      out.record({{"type", "header"}, {"schema", protocol}, {"units", units}, {"products", total},
                  {"up", up == vgr::UpAxisConversion::ZUpToYUp ? "z" : "y"}, {"counting", "objects"},
                  {"check_missing", false}, {"tessellation_error_m", tessellation}});
      for (const nlohmann::json& d : pending) out.record(d);
      pending.clear();
    };
    sink.add_mesh = [&](uint32_t handle, ParsedMesh& mesh) {
      out.record({{"type", "product"}, {"step_id", handle}, {"verts", mesh.vertex_count()},
                  {"tris", mesh.triangle_count()}},
                 mesh.positions, mesh.indices);
    };
    try {
      read_step(file, path, protocol, sink, parallel);
      for (const std::string& note : sink.notes) out.record({{"type", "note"}, {"text", note}});
      out.record({{"type", "end"}, {"tessellation_error_m", tessellation}, {"source_faces", sink.source_faces}});
    } catch (const std::exception& e) {
      std::string msg = e.what();
      if (msg.rfind(file + ": ", 0) == 0) msg = msg.substr(file.size() + 2);  // the parent names the file
      if (!header_sent) out.record({{"type", "header"}, {"schema", protocol}});  // the stream starts with one
      out.record({{"type", "error"}, {"message", msg}});
      rc = 1;
    } catch (...) {
      rc = 1;
    }
    out.flush();
  }
  ::_exit(rc);
}

bool single_threaded() {
  std::error_code ec;
  size_t n = 0;
  for (auto it = std::filesystem::directory_iterator("/proc/self/task", ec); !ec && it != std::filesystem::directory_iterator();
       it.increment(ec))
    ++n;
  return !ec && n == 1;
}

// The parent's handle on the reader: reads its records, kills and reaps it
// if the import stops early, reports its peak memory.
struct ChildGuard {
  pid_t pid;
  int fd;
  ~ChildGuard() {
    if (fd >= 0) ::close(fd);
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
  size_t read(uint8_t* buf, size_t n) {
    for (;;) {
      ssize_t r = ::read(fd, buf, n);
      if (r >= 0) return size_t(r);
      if (errno != EINTR) return 0;
    }
  }
  void stop_reading() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  uint64_t wait(int& status) {
    struct rusage usage {};
    while (::wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
    }
    pid = -1;
    return uint64_t(usage.ru_maxrss) * 1024;
  }
};

}  // namespace

// The reader runs in a forked child and streams records back (see
// import_cad_stream.cpp for why): OCCT crashing on a malformed entity ends
// the child, not the import. The child tessellates on OCCT's thread pool
// only when the parent had no other thread (see below).
void parse_step(const std::string& file, const std::filesystem::path& path, ImportSink& sink) {
  const P21Header header = read_p21_header(file, path);
  const std::string protocol = step_protocol(header.schema);
  if (protocol.empty())
    fail(file, "unsupported schema '" + header.schema + "' (expected STEP AP203, AP214 or AP242" +
                   (header.schema.rfind("IFC", 0) == 0 ? "; IFC files need the .ifc extension)" : ")"));
  if (sink.progress) sink.progress(file + ": reading " + protocol + " (OpenCASCADE)");
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) fail(file, std::string("pipe: ") + std::strerror(errno));
  std::fflush(nullptr);  // nothing buffered twice
  // OCCT's thread pool (TBB) may run in the child only if the parent had no
  // other thread at the fork (the ssdf-data program: yes; a test process with
  // Embree's pool: no), since a fork copies locks but not the threads.
  const bool parallel = single_threaded();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    fail(file, std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) run_step_reader(file, path, protocol, *sink.options, fds[1], fds[0], parallel);  // never returns
  ::close(fds[1]);
  ChildGuard child{pid, fds[0]};
  std::string stream_error;
  try {
    parse_cad_stream(file, [&](uint8_t* buf, size_t n) { return child.read(buf, n); }, sink);
  } catch (const ImportError& e) {
    stream_error = e.what();
    child.stop_reading();
  }
  int status = 0;
  sink.helper_peak_rss_bytes = std::max(sink.helper_peak_rss_bytes, child.wait(status));
  if (WIFSIGNALED(status) && WTERMSIG(status) != SIGPIPE)
    fail(file, "OpenCASCADE crashed reading it (signal " + std::to_string(WTERMSIG(status)) + " " +
                   strsignal(WTERMSIG(status)) + "): the file is corrupt or uses an entity OCCT 7.6 cannot translate");
  if (!stream_error.empty()) throw ImportError(stream_error);
}

}  // namespace data_tools::import_detail
