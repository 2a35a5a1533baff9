// common.hpp — what the tables of eval_accuracy share: the command-line
// options, the report being written (accuracy.md, also on stdout, and the
// CSV files), the kernel rows and their timings, and one camera's render
// setup. Every table is a function of tables.hpp over these.
#pragma once

#include <ssdf/stopwatch.hpp>

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/reference/accuracy.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace eval {

namespace fs = std::filesystem;

using ssdf::Clock;  // ssdf/stopwatch.hpp
using ssdf::ms_since;

// The whole file; throws std::runtime_error if it cannot be opened.
std::string read_text(const fs::path& p);

// printf into a std::string of any length (the paper section's notes are long).
std::string fmt(const char* f, auto... args) {
  const int n = std::snprintf(nullptr, 0, f, args...);
  std::string s(size_t(std::max(n, 0)), '\0');
  std::snprintf(s.data(), s.size() + 1, f, args...);
  return s;
}

// A file-name part: every character but letters and digits becomes '_'.
std::string slug(std::string s);

// "12.34 %".
std::string pct(double v);

// p-quantile (0..1) of v (copied); 0 for an empty v.
double quantile(std::vector<double> v, double p);

// The command line (eval_accuracy --help says what each one means).
struct Options {
  std::string scene, out = "eval", abuffer = "auto", vdb_file, vdb_log, label;
  std::vector<std::string> cameras;
  float radius = 1.0f, threshold_mm = 0.0f, error_scale = 0.10f;
  int res = 400;
  uint32_t query_object = 0;
  bool quick = false, skip_naive = false, no_exact = false;
  int guard_px = 0;
  bool paper = false, paper_only = false;
  float paper_radius_px = 0;
  std::string paper_text;  // empty: the paper's figures are not quoted
};

// What a render's stats.json says about its stages.
struct Timing {
  double visible = 0, abuffer = 0, kernel = 0, build = 0, total = 0;
  uint64_t fragments = 0;
  bool exact_capture = true;
  bool subpixel_ran = false;  // stats.json "subpixel" (ssdf/kernels.hpp KernelStats)
  double subpixel_ms = 0;
  uint64_t subpixel_examined = 0, subpixel_refined = 0, subpixel_over_budget = 0;
  bool subpixel_triangles = false;  // measured to the true triangles (KernelParams::subpixel_source)
  uint64_t triangle_tests = 0;
  // A-buffer with triangle references (ABufferOptions::triangle_refs):
  uint64_t triangles = 0, triangle_table_bytes = 0, triangle_ref_bytes = 0;
  uint32_t ref_bytes_per_fragment = 0, node_bytes = 0;
  double triangle_table_ms = 0;
};

Timing timing_of(const vgr::RenderResult& r);

// One row of a table: a kernel and its options.
struct Row {
  std::string name;
  ssdf::KernelType kernel;
  int samples = 1, frames = 1;
  bool naive = false;
  bool cone = false;
  bool subpixel = true;  // exact-image, grid: KernelParams::subpixel
  // What the refinement measures to: the fragment mesh (Auto on a capture
  // without references) or the true triangles (the renderer then captures
  // with ABufferOptions::triangle_refs), in (2 r + 1)^2 pixels.
  ssdf::KernelParams::SubpixelSource source = ssdf::KernelParams::SubpixelSource::Auto;
  int sub_radius = 1;
  bool triangles() const { return subpixel && source == ssdf::KernelParams::SubpixelSource::Triangles; }
};

// The row of the distance truth (a truth render ignores the kernel).
inline Row distance_truth_row() { return {"distance", ssdf::KernelType::Grid}; }

// The row's kernel and its options on a request.
void apply_row(vgr::RenderRequest& r, const Row& row);

// A row whose sub-pixel refinement measures to the true triangles in
// (2 r + 1)^2 pixels.
Row triangles_row(std::string name, ssdf::KernelType k, int r);

// OUT/accuracy.md is `md`, written at the end; emit() also prints to stdout as
// it goes. csv = accuracy.csv, conv = error_vs_samples.csv, pcsv = paper.csv;
// a stream not opened (--paper-only, or no --paper) swallows what it is given.
struct Report {
  std::string md;
  std::ofstream csv, conv, pcsv;
  void emit(const std::string& s);
};

// Opens the CSV files that `o` asks for and writes their header lines.
void open_report(Report& report, const Options& o);

// One camera of the run: its view, the request every render starts from and
// the comparison options. D = --radius, T = --threshold-mm in metres.
struct CameraRun {
  const Options& opt;
  const vgr::Manifest& man;
  vgr::SceneRenderer& renderer;
  const ssdf::GroundTruthScene& gt;  // the harness' own Embree scene (visible and closest points)
  size_t index = 0;                  // camera number in the tables and CSVs
  std::string cs;                    // "cam<index>", in file names
  ssdf::Camera cam;
  ssdf::ViewParams view;
  vgr::RenderRequest base;
  float D = 1.0f, T = 0.0f;
  ssdf::CompareOptions copt;

  // The row's kernel (truth: the renderer's Embree truth of the same
  // quantity, one frame) on the base request, with the query and environment
  // sets given.
  vgr::RenderResult render(const Row& row, bool truth, const std::vector<uint32_t>& query = {},
                           const std::vector<uint32_t>& env = {}) const;
};

// Builds the run of camera `index` (the camera as load_cameras() left it).
CameraRun make_camera_run(const Options& o, const vgr::Manifest& man, vgr::SceneRenderer& renderer,
                          const ssdf::GroundTruthScene& gt, size_t index, const ssdf::Camera& cam);

// The cameras of the run and their names in the tables: --camera files, else
// SCENE/cameras/default.json, else a camera framing the scene bounds (written
// to OUT/camera.json); all resized to --res wide, keeping their aspect.
struct Cameras {
  std::vector<ssdf::Camera> cams;
  std::vector<std::string> names;
};
Cameras load_cameras(const Options& o, const vgr::Manifest& man);

}  // namespace eval
