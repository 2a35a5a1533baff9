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
    parse_cad_stream(file, [&](uint8_t* buf, size_t n) { return helper.read(buf, n); }, sink);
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
