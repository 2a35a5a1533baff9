// IFC import (docs/architecture.md §6, §9; data_tools/import.hpp): the
// geometry comes from IfcOpenShell's iterator, run by the Python helper
// data_tools/python/ifc_export.py (embedded into this library at build time)
// in the project's virtual environment; this side starts it, reads its
// record stream product by product and hands each to the writer.
//
// Why a subprocess: IfcOpenShell's supported distribution is the PyPI wheel
// (Debian 12 ships no IfcOpenShell); its C++ library is not packaged.
//
// Objects: one per product with geometry, named "<Name> [<GlobalId>]",
// with source id = GlobalId, name = Name, class = the IFC class, path = the
// spatial structure (site/building/storey). Units: the iterator converts the
// file's length unit to metres; the unit is recorded. IFC is +Z up: turned
// +Y up. Tessellation: IfcOpenShell's linear deflection = --max-error-mm.
// Memory: the helper holds the IFC model (IfcOpenShell parses the whole
// file) and one shape; this process one product; both peaks are reported.
#include "import_internal.hpp"

#include <data_tools_import_embedded.hpp>  // generated (cmake/Embed.cmake): data_tools::embedded::ifc_export_py

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>
#include <unordered_map>

extern char** environ;

namespace data_tools::import_detail {

namespace fs = std::filesystem;

namespace {

constexpr uint32_t kMaxHeaderBytes = 1u << 20;    // one product's JSON header
constexpr uint64_t kMaxElements = 1ull << 28;     // vertices or triangles of one product

struct Reader {
  const std::string& file;
  const ReadFn& read;
  uint64_t offset = 0;
  // Reads exactly n bytes; false at a clean end (nothing read), ImportError
  // for an end in the middle.
  bool exact(uint8_t* buf, size_t n, const char* what) {
    size_t got = 0;
    while (got < n) {
      size_t r = read(buf + got, n - got);
      if (r == 0) {
        if (got == 0 && std::strcmp(what, "record length") == 0) return false;
        fail(file, "IFC helper stream ends inside " + std::string(what) + " at byte " + std::to_string(offset + got));
      }
      got += r;
    }
    offset += n;
    return true;
  }
};

std::string text_field(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

// "#1234 IfcWall 'Wall 12' (2O2Fr$t4X7Zf8NOew3FLOH)"
std::string entity_label(const nlohmann::json& j) {
  std::string s;
  if (auto it = j.find("step_id"); it != j.end() && it->is_number_integer()) s = "#" + std::to_string(it->get<int64_t>()) + " ";
  s += text_field(j, "class");
  if (!text_field(j, "name").empty()) s += " '" + quote_token(text_field(j, "name")).substr(1);
  if (!text_field(j, "guid").empty()) s += " (" + text_field(j, "guid") + ")";
  return s;
}

}  // namespace

uint64_t parse_ifc_stream(const std::string& file, const ReadFn& read, ImportSink& sink) {
  Reader in{file, read};
  ProgressThrottle progress(sink);
  const bool skip_empty = sink.options && sink.options->skip_empty;
  uint64_t total = 0, done = 0, triangles = 0, added = 0;
  bool have_header = false, ended = false;
  // Declared products by STEP id: object handle, whether geometry came,
  // the label for messages. Object ids follow the declarations (file order).
  struct Declared {
    uint32_t handle;
    bool has_mesh = false;
    std::string label;
  };
  std::unordered_map<int64_t, Declared> declared;
  std::vector<int64_t> order;
  auto declare = [&](const nlohmann::json& j) -> Declared& {
    const int64_t id = j.value("step_id", int64_t(-1));
    if (id < 0) fail(file, "IFC helper stream: record without a step id at byte " + std::to_string(in.offset));
    if (auto it = declared.find(id); it != declared.end()) return it->second;
    const std::string guid = text_field(j, "guid"), name = text_field(j, "name"), cls = text_field(j, "class");
    const std::string object_name = (name.empty() ? cls : name) + (guid.empty() ? "" : " [" + guid + "]");
    order.push_back(id);
    return declared.emplace(id, Declared{sink.declare_object(object_name, {guid, name, cls, text_field(j, "path")}),
                                         false, entity_label(j)})
        .first->second;
  };
  std::string json_text;
  while (!ended) {
    uint8_t len_bytes[4];
    if (!in.exact(len_bytes, 4, "record length")) break;
    const uint32_t len = uint32_t(len_bytes[0]) | uint32_t(len_bytes[1]) << 8 | uint32_t(len_bytes[2]) << 16 |
                         uint32_t(len_bytes[3]) << 24;
    if (len == 0 || len > kMaxHeaderBytes)
      fail(file, "IFC helper stream: record header of " + std::to_string(len) + " bytes at byte " +
                     std::to_string(in.offset - 4));
    json_text.resize(len);
    in.exact(reinterpret_cast<uint8_t*>(json_text.data()), len, "a record header");
    nlohmann::json j = nlohmann::json::parse(json_text, nullptr, false);
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
      fail(file, "IFC helper stream: malformed record header at byte " + std::to_string(in.offset - len));
    const std::string type = j["type"].get<std::string>();
    if (type == "header") {
      if (have_header) fail(file, "IFC helper stream: a second header");
      have_header = true;
      if (j.contains("products") && j["products"].is_number_unsigned()) total = j["products"].get<uint64_t>();
      const std::string schema = text_field(j, "schema");
      sink.set_source_model(schema.empty() ? "IFC" : schema, text_field(j, "units"), vgr::UpAxisConversion::ZUpToYUp,
                            sink.options ? sink.options->writer.max_error_m : 0.0f);
      progress(progress_bar(file, 0, total, "products", 0), true);
      continue;
    }
    if (!have_header) fail(file, "IFC helper stream: " + quote_token(type) + " record before the header");
    if (type == "end") {
      ended = true;
    } else if (type == "declare") {
      declare(j);
    } else if (type == "product") {
      const int64_t nv = j.value("verts", int64_t(-1)), nt = j.value("tris", int64_t(-1));
      Declared& d = declare(j);
      if (nv < 0 || nt < 0 || uint64_t(nv) > kMaxElements || uint64_t(nt) > kMaxElements)
        fail(file, "IFC helper stream: product " + d.label + ": bad vertex/triangle counts");
      ParsedMesh mesh;
      mesh.positions.resize(size_t(nv) * 3);
      mesh.indices.resize(size_t(nt) * 3);
      in.exact(reinterpret_cast<uint8_t*>(mesh.positions.data()), mesh.positions.size() * 4, "vertex data");
      in.exact(reinterpret_cast<uint8_t*>(mesh.indices.data()), mesh.indices.size() * 4, "triangle data");
      for (size_t i = 0; i < mesh.positions.size(); ++i)
        if (!std::isfinite(mesh.positions[i]))
          fail(file, "product " + d.label + ": vertex " + std::to_string(i / 3) + " is not finite");
      for (uint32_t idx : mesh.indices)
        if (idx >= uint64_t(nv))
          fail(file, "product " + d.label + ": triangle index " + std::to_string(idx) + " out of range");
      z_up_to_y_up(mesh.positions);
      triangles += mesh.triangle_count();
      if (mesh.triangle_count()) {
        sink.add_mesh(d.handle, mesh);
        if (!d.has_mesh) ++added;
        d.has_mesh = true;
      }
      ++done;
      ++sink.source_faces;
    } else {
      fail(file, "IFC helper stream: unknown record type " + quote_token(type));
    }
    if (progress.due()) progress(progress_bar(file, done, total, "products", triangles));
  }
  if (!have_header) fail(file, "IFC helper produced no output");
  if (!ended) fail(file, "IFC helper stream ended without its end record (the helper died?)");
  // Declared products the iterator gave nothing for: no geometry.
  for (int64_t id : order) {
    const Declared& d = declared.at(id);
    if (d.has_mesh) continue;
    const std::string what = "product " + d.label + ": no geometry";
    if (!skip_empty) fail(file, what + "; pass --skip-empty to leave such products out");
    sink.notes.push_back(what + ", left out");
  }
  progress(progress_bar(file, done, total, "products", triangles), true);
  return added;
}

namespace {

// The helper process: stdout a pipe we read, stderr a temporary file (read
// for the reason when it fails). The destructor kills and reaps a child
// still running (an exception while reading), so no helper outlives the import.
class HelperProcess {
 public:
  HelperProcess(const std::string& file, const std::vector<std::string>& argv) : file_(file) {
    char tmpl[] = "/tmp/ssdf_ifc_stderr_XXXXXX";
    err_fd_ = ::mkstemp(tmpl);
    if (err_fd_ < 0) fail(file, std::string("cannot create a temporary file: ") + std::strerror(errno));
    err_path_ = tmpl;
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) fail(file, std::string("pipe: ") + std::strerror(errno));
    out_fd_ = fds[0];
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_adddup2(&fa, err_fd_, 2);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int rc = ::posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(fds[1]);
    if (rc != 0) {
      pid_ = -1;
      fail(file, "cannot start the IFC helper " + argv[0] + ": " + std::strerror(rc));
    }
  }
  ~HelperProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    if (out_fd_ >= 0) ::close(out_fd_);
    if (err_fd_ >= 0) ::close(err_fd_);
    if (!err_path_.empty()) ::unlink(err_path_.c_str());
  }
  HelperProcess(const HelperProcess&) = delete;
  HelperProcess& operator=(const HelperProcess&) = delete;

  size_t read(uint8_t* buf, size_t n) {
    for (;;) {
      ssize_t r = ::read(out_fd_, buf, n);
      if (r >= 0) return size_t(r);
      if (errno != EINTR) fail(file_, std::string("reading the IFC helper: ") + std::strerror(errno));
    }
  }
  // Stops reading: a helper still writing gets EPIPE and exits (the helper
  // catches BrokenPipeError) instead of blocking on a full pipe.
  void stop_reading() {
    if (out_fd_ >= 0) ::close(out_fd_);
    out_fd_ = -1;
  }
  // Waits for the exit; returns "" on success, else the helper's reason (its
  // last "ifc_export: ..." stderr line; `own_reason` says whether it gave one).
  std::string finish(uint64_t& peak_rss, bool& own_reason) {
    int status = 0;
    struct rusage usage {};
    while (::wait4(pid_, &status, 0, &usage) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    peak_rss = uint64_t(usage.ru_maxrss) * 1024;
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return {};
    std::ifstream err(err_path_);
    std::string line, last;
    while (std::getline(err, line))
      if (!line.empty()) last = line;
    own_reason = last.rfind("ifc_export: ", 0) == 0;
    if (own_reason) last = last.substr(12);
    if (last.rfind(file_ + ": ", 0) == 0) last = last.substr(file_.size() + 2);
    if (last.size() > 300) last = last.substr(0, 300) + "...";
    if (last.empty())
      last = WIFSIGNALED(status) ? "IFC helper killed by signal " + std::to_string(WTERMSIG(status))
                                 : "IFC helper exited with status " + std::to_string(WEXITSTATUS(status));
    return last;
  }

 private:
  std::string file_;
  pid_t pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  std::string err_path_;
};

std::string ifc_python(const ImportOptions& options) {
  if (!options.ifc_python.empty()) return options.ifc_python;
  if (const char* env = std::getenv("SSDF_IFC_PYTHON"); env && *env) return env;
  return SSDF_IFC_PYTHON_DEFAULT;  // the project's .venv (data_tools/CMakeLists.txt)
}

}  // namespace

void parse_ifc(const std::string& file, const fs::path& path, ImportSink& sink) {
  const P21Header header = read_p21_header(file, path);
  if (header.schema.rfind("IFC", 0) != 0)
    fail(file, "unsupported schema '" + header.schema + "' (expected IFC2X3, IFC4 or IFC4X3" +
                   (header.schema.find("DESIGN") != std::string::npos ? "; STEP files need .step or .stp)" : ")"));
  const ImportOptions& options = *sink.options;
  const std::string python = ifc_python(options);
  std::error_code ec;
  if (!fs::exists(python, ec))
    fail(file, "IFC import needs IfcOpenShell: " + python +
                   " not found (scripts/install-deps.sh makes the virtual environment; or pass --ifc-python)");
  char linear[32], angular[32];
  std::snprintf(linear, sizeof linear, "%.9g", double(options.writer.max_error_m));
  std::snprintf(angular, sizeof angular, "%.6g", cad_angular_deflection(options.writer.max_error_m));
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  ProgressThrottle progress(sink);
  progress(file + ": reading " + header.schema + " (IfcOpenShell, " + python + ")", true);
  HelperProcess helper(file, {python, "-c", std::string(embedded::ifc_export_py), fs::absolute(path).string(), linear,
                              angular, std::to_string(threads)});
  std::string stream_error;
  try {
    parse_ifc_stream(file, [&](uint8_t* buf, size_t n) { return helper.read(buf, n); }, sink);
  } catch (const ImportError& e) {
    stream_error = e.what();
    helper.stop_reading();
  }
  bool own_reason = false;
  const std::string helper_error = helper.finish(sink.helper_peak_rss_bytes, own_reason);
  // A helper that failed on its own says why (a parse error in the model);
  // otherwise the stream defect (a product without geometry, ...) is the reason.
  if (!helper_error.empty() && (own_reason || stream_error.empty())) fail(file, helper_error);
  if (!stream_error.empty()) throw ImportError(stream_error);
}

}  // namespace data_tools::import_detail
