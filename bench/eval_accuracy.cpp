// eval_accuracy: the paper's Table 1 with real ground truth beside the
// image-space one (issue 4).
//
// For a scene and a set of cameras, runs every kernel and the Embree
// geometric truth of the same quantity on the same view and reports per
// kernel: mean and 95th-percentile relative error, share of pixels over 5 %
// error, max absolute error (mm), the share within the pixel-footprint bound
// (ssdf/accuracy.hpp), false clears (truth < D, kernel clear), missed and
// false alarms at the threshold T, and ms per stage, beside the same error
// against `exact-image` (the paper's image-space truth). Optionally a query
// object table with the OpenVDB baseline column (the environment grid
// sampled at the query object's visible points). Writes OUT/accuracy.md (also
// on stdout), OUT/accuracy.csv, OUT/error_vs_samples.csv, per-pixel
// relative-error PNGs on one shared colour scale and error-vs-samples plots.
// Every number comes from this run.
//
// Pixels compared: both the kernel and the truth see a surface of the same
// object (rasterised and ray-traced silhouettes differ by up to a pixel).
// Relative error |k - t| / t over pixels whose truth is finite (t < D); a
// kernel value of +inf there counts as D (saturated) and as a false clear.
//
// usage: eval_accuracy --scene DIR [--camera CAM.json]... [--radius D]
//        [--threshold-mm T] [--res N] [--out DIR] [--abuffer list|two-pass|stencil]
//        [--query-object ID [--vdb FILE] [--vdb-log FILE]] [--label NAME] [--quick]
//        [--paper | --paper-only [--paper-radius-px R] [--paper-text FILE]]
//
// --paper adds the comparison with the paper's Table 1 (section "--paper"
// below; OUT/paper.csv), --paper-only writes only that (accuracy.md + paper.csv).
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/reference/accuracy.hpp>
#include <ssdf/colormap.hpp>
#include <ssdf/reference/distance_grid.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/row_order.hpp>
#include <vgr/format/png.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include "eval/plot.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// printf into a std::string of any length (the paper section's notes are long).
std::string fmt(const char* f, auto... args) {
  const int n = std::snprintf(nullptr, 0, f, args...);
  std::string s(size_t(std::max(n, 0)), '\0');
  std::snprintf(s.data(), s.size() + 1, f, args...);
  return s;
}

std::string slug(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

// A camera that frames the scene bounds from a fixed oblique direction
// (for packages without cameras/default.json, e.g. an imported model).
ssdf::Camera camera_from_bounds(const vgr::Aabb& b, int res) {
  const glm::vec3 lo(b.min[0], b.min[1], b.min[2]), hi(b.max[0], b.max[1], b.max[2]);
  const glm::vec3 c = 0.5f * (lo + hi);
  const float r = 0.5f * glm::length(hi - lo);
  ssdf::Camera cam;
  cam.fov_y_deg = 45.0f;
  const float dist = r / std::sin(glm::radians(cam.fov_y_deg) * 0.5f) * 1.05f;
  cam.target = c;
  cam.position = c + dist * glm::normalize(glm::vec3(0.8f, 0.55f, 1.0f));
  cam.near = std::max(1e-3f, (dist - r) * 0.5f);
  cam.far = (dist + r) * 2.0f;
  cam.width = cam.height = res;
  return cam;
}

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

Timing timing_of(const vgr::RenderResult& r) {
  json st = json::parse(r.stats_json);
  Timing t;
  const json& tm = st["timings_ms"];
  t.visible = tm.value("visible", 0.0);
  t.abuffer = tm.value("abuffer", 0.0);
  t.kernel = tm.value("kernel", 0.0);
  t.build = tm.value("build", 0.0);
  t.total = tm.value("total", 0.0);
  if (st["abuffer"].is_object()) {
    const json& ab = st["abuffer"];
    t.fragments = ab.value("fragments", uint64_t(0));
    t.triangles = ab.value("triangles", uint64_t(0));
    t.triangle_table_bytes = ab.value("triangle_table_bytes", uint64_t(0));
    t.triangle_ref_bytes = ab.value("triangle_ref_bytes", uint64_t(0));
    t.ref_bytes_per_fragment = ab.value("ref_bytes_per_fragment", 0u);
    t.node_bytes = ab.value("node_bytes", 0u);
    t.triangle_table_ms = ab.value("triangle_table_ms", 0.0);
  }
  t.exact_capture = st.value("exact_capture", true);
  if (st.contains("subpixel") && st["subpixel"].is_object()) {
    const json& sp = st["subpixel"];
    t.subpixel_ran = sp.value("enabled", false);
    t.subpixel_ms = sp.value("ms", 0.0);
    t.subpixel_examined = sp.value("examined_pixels", uint64_t(0));
    t.subpixel_refined = sp.value("refined_pixels", uint64_t(0));
    t.subpixel_over_budget = sp.value("over_budget_pixels", uint64_t(0));
    t.subpixel_triangles = sp.value("triangles", false);
    t.triangle_tests = sp.value("triangle_tests", uint64_t(0));
  }
  return t;
}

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

// The row's kernel and its options on a request.
void apply_row(vgr::RenderRequest& r, const Row& row) {
  r.params.kernel = row.kernel;
  r.params.samples = row.samples;
  r.params.grid_naive = row.naive;
  r.params.directed_cone = row.cone;
  r.params.subpixel = row.subpixel;
  r.params.subpixel_source = row.source;
  r.params.subpixel_radius_px = row.sub_radius;
}

Row triangles_row(std::string name, ssdf::KernelType k, int r) {
  Row row{std::move(name), k};
  row.source = ssdf::KernelParams::SubpixelSource::Triangles;
  row.sub_radius = r;
  return row;
}

std::string pct(double v) { return fmt("%.2f %%", 100.0 * v); }

// ---------------------------------------------------------------------------
// [SECTION] --paper: comparison with the paper's Table 1
// ---------------------------------------------------------------------------
// The paper (/work/shared/paper/ssdf-paper.txt, §4) measured its "error rate"
// "against the image space ground truth" (all fragments of the A-buffer per
// pixel) and "All scenes are compared with a 800x800 ground truth"; it does
// not define the metric. So this section computes several precisely named
// metrics against three references — the image-space truth on an A-buffer of
// twice the kernel resolution (the paper's setting for 400²), the same-
// resolution image-space truth, and the Embree geometric truth — and prints
// the paper's own figures beside them as quotations parsed from the paper's
// text (line numbers given), never typed in.

// One kernel-vs-reference comparison: pairs (k, t) of a kernel pixel and a
// reference pixel that see the same object (both values not NaN).
struct PaperMetrics {
  uint64_t pairs = 0;        // object pixels compared
  uint64_t finite = 0;       // of those, t < D
  double mean_rel = 0;       // (a) mean |k' - t| / max(t, D/1000) over t < D, k' = min(k, D)
  double mean_abs_d = 0;     // (b) mean |k' - t'| / D over pairs with t < D or k < D (t' = min(t, D))
  double mean_rel_all = 0;   // (c) mean |k' - t'| / max(t', D/1000) over all pairs (both clear: 0)
  double median_rel = 0;     // (d) median of (a)'s terms
  double over_5pct = 0;      // (e) share of t < D pairs with (a)'s term > 5 %
  double ratio_sums = 0;     // (f) sum |k' - t| / sum t over t < D
  double mismatch = 0;       // (g) share of t < D pairs with (a)'s term > 0.1 % (not equal within half-float depth
                             //     precision, ~1/2048, the paper's 16-bit A-buffer)
  double false_clear = 0;    // share of t < D pairs where the kernel is clear
};

struct PaperAccumulator {
  float D = 1.0f;
  std::vector<double> rel;  // (a) terms
  double sum_abs_d = 0, sum_rel_all = 0, sum_abs = 0, sum_t = 0;
  uint64_t pairs = 0, n_abs_d = 0, clears = 0;
  void add(float k, float t) {
    if (std::isnan(k) || std::isnan(t)) return;
    ++pairs;
    const double kc = std::isfinite(k) ? std::min(double(k), double(D)) : double(D);
    const double tc = std::isfinite(t) ? std::min(double(t), double(D)) : double(D);
    const double floor = double(D) / 1000.0;
    if (std::isfinite(t) && t < D) {
      const double r = std::fabs(kc - tc) / std::max(tc, floor);
      rel.push_back(r);
      sum_abs += std::fabs(kc - tc);
      sum_t += tc;
      clears += !std::isfinite(k);
    }
    if (tc < D || kc < D) {
      sum_abs_d += std::fabs(kc - tc) / double(D);
      ++n_abs_d;
    }
    sum_rel_all += std::fabs(kc - tc) / std::max(tc, floor);
  }
  PaperMetrics result() {
    PaperMetrics m;
    m.pairs = pairs;
    m.finite = rel.size();
    if (!rel.empty()) {
      double s = 0;
      uint64_t o5 = 0, o01 = 0;
      for (double r : rel) {
        s += r;
        o5 += r > 0.05;
        o01 += r > 0.001;
      }
      m.mean_rel = s / double(rel.size());
      m.over_5pct = double(o5) / double(rel.size());
      m.mismatch = double(o01) / double(rel.size());
      m.false_clear = double(clears) / double(rel.size());
      std::vector<double> v = rel;
      std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
      m.median_rel = v[v.size() / 2];
      m.ratio_sums = sum_t > 0 ? sum_abs / sum_t : 0.0;
    }
    m.mean_abs_d = n_abs_d ? sum_abs_d / double(n_abs_d) : 0.0;
    m.mean_rel_all = pairs ? sum_rel_all / double(pairs) : 0.0;
    return m;
  }
};

// The paper's Table 1 rows "Random|Halton, N samples" with their six
// "ms & error%" cells (Sibenik 200², 400², 800², Factory 200², 400², 800²),
// parsed from the paper's text with the line number of each row.
struct PaperRow {
  std::string method;  // "random" / "halton"
  int samples = 0;
  int line = 0;
  std::vector<std::pair<double, double>> cells;  // (ms, error %)
};

std::vector<PaperRow> parse_paper_table(const fs::path& text) {
  std::vector<PaperRow> rows;
  std::ifstream in(text);
  if (!in) return rows;
  const std::regex row_re(R"(^(Random|Halton), (\d+) samples (.*)$)");
  const std::regex cell_re(R"(([0-9.]+) ms &\s*([0-9.]+)%)");
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    std::smatch m;
    if (!std::regex_match(line, m, row_re)) continue;
    PaperRow r;
    r.method = m[1] == "Random" ? "random" : "halton";
    r.samples = std::stoi(m[2]);
    r.line = n;
    const std::string rest = m[3];
    for (auto it = std::sregex_iterator(rest.begin(), rest.end(), cell_re); it != std::sregex_iterator(); ++it)
      r.cells.push_back({std::stod((*it)[1]), std::stod((*it)[2])});
    if (r.cells.size() == 6) rows.push_back(r);
  }
  return rows;
}

// p-quantile (0..1) of v (copied).
double quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, size_t(p * double(v.size())));
  std::nth_element(v.begin(), v.begin() + long(k), v.end());
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"eval_accuracy — kernels vs Embree geometric ground truth (issue 4, the paper's Table 1)"};
  std::string scene, out = "eval", abuffer = "auto", vdb_file, vdb_log, label;
  std::vector<std::string> cameras;
  float radius = 1.0f, threshold_mm = 0.0f, error_scale = 0.10f;
  int res = 400;
  uint32_t query_object = 0;
  bool quick = false, skip_naive = false, no_exact = false;
  int guard_px = 0;
  bool paper = false, paper_only = false;
  float paper_radius_px = 0;
  std::string paper_text = "/work/shared/paper/ssdf-paper.txt";
  app.add_option("--scene", scene, "Scene package directory")->required();
  app.add_option("--camera", cameras, "Camera JSON (repeatable); default SCENE/cameras/default.json, else a camera "
                                      "framing the scene bounds (written to OUT/camera.json)");
  app.add_option("--radius", radius, "Domain radius D (m)")->check(CLI::Range(1e-4f, 1e4f))->capture_default_str();
  app.add_option("--threshold-mm", threshold_mm, "Safety threshold T (mm) for missed / false alarms")
      ->check(CLI::Range(0.0f, 1e7f));
  app.add_option("--res", res, "Image width (height follows the camera's aspect)")->check(CLI::Range(16, 4096))
      ->capture_default_str();
  app.add_option("--out", out, "Output directory")->capture_default_str();
  app.add_option("--abuffer", abuffer, "A-buffer mode (auto = preferred for the driver)")->check(CLI::IsMember({"auto", "stencil", "list", "two-pass"}))
      ->capture_default_str();
  app.add_option("--query-object", query_object, "Query object id: adds the query table with the VDB column");
  app.add_option("--vdb", vdb_file, "Environment grid baked without the query object (default SCENE/distance.vdb)");
  app.add_option("--vdb-log", vdb_log, "Output of the `ssdf-data bake-vdb` run that made the grid (quoted)");
  app.add_option("--label", label, "Scene label for the tables");
  app.add_option("--error-scale", error_scale, "Relative error at the top of the error-map colour scale")
      ->capture_default_str();
  app.add_flag("--quick", quick, "Fewer rows and curve points (smoke runs)");
  app.add_option("--guard-px", guard_px, "Guard band in pixels for every GL kernel (docs/architecture.md §4: objects just outside "
                                         "the view still count)")
      ->check(CLI::Range(0, 256))->capture_default_str();
  app.add_flag("--paper", paper, "Add the comparison with the paper's Table 1 (image-space truth at 2x the "
                                 "resolution, several metrics, the paper's figures quoted); writes OUT/paper.csv");
  app.add_flag("--paper-only", paper_only, "Only the --paper section (implies --paper)");
  app.add_option("--paper-radius-px", paper_radius_px, "--paper: choose D so that the median projected radius r(x) "
                                                       "over the surface pixels is this many pixels (else --radius)")
      ->check(CLI::Range(0.0f, 4096.0f));
  app.add_option("--paper-text", paper_text, "The paper's text (its Table 1 is quoted from it)")->capture_default_str();
  app.add_flag("--skip-naive", skip_naive, "Leave out the naive grid row");
  app.add_flag("--no-exact", no_exact, "Leave out exact-image (grid becomes the image-space reference)");
  CLI11_PARSE(app, argc, argv);
  paper = paper || paper_only;

  try {
    const float D = radius, T = threshold_mm * 1e-3f;
    fs::create_directories(out);
    if (label.empty()) label = fs::path(scene).filename().string();

    ssdf::GlContext context;
    vgr::Package pkg = vgr::Package::open(scene);
    const vgr::Manifest& man = pkg.manifest();
    auto t_load = Clock::now();
    vgr::SceneRenderer renderer(pkg, context);
    const double load_ms = ms_since(t_load);
    // A second Embree scene of the same chunks for the visible points and
    // closest points (the renderer's truth returns only the images).
    auto t_gt = Clock::now();
    ssdf::GroundTruthScene gt;
    for (const vgr::ChunkInfo& c : man.chunks) {
      vgr::ChunkMesh mesh = pkg.load_chunk(c.index);
      gt.add_mesh(c.object_id, mesh.positions, mesh.indices, man.objects[c.object_id - 1].transform);
    }
    gt.commit();
    const double gt_build_ms = ms_since(t_gt);

    std::vector<ssdf::Camera> cams;
    std::vector<std::string> cam_names;
    if (cameras.empty()) {
      fs::path def = fs::path(scene) / "cameras" / "default.json";
      if (fs::exists(def)) cameras.push_back(def.string());
    }
    for (const std::string& c : cameras) {
      cams.push_back(ssdf::camera_from_json(read_text(c)));
      cam_names.push_back(c);
    }
    if (cams.empty()) {
      cams.push_back(camera_from_bounds(man.bounds, res));
      std::ofstream(fs::path(out) / "camera.json") << ssdf::camera_to_json(cams.back()) << "\n";
      cam_names.push_back("camera from the scene bounds (" + (fs::path(out) / "camera.json").string() + ")");
    }
    for (ssdf::Camera& c : cams) {
      const float aspect = float(c.width) / float(c.height);
      c.width = res;
      c.height = std::max(16, int(std::lround(float(res) / aspect)));
    }

    std::string md;
    auto emit = [&](const std::string& s) {
      md += s;
      std::fputs(s.c_str(), stdout);
      std::fflush(stdout);
    };
    // --paper-only writes paper.csv (and accuracy.md) only.
    std::ofstream csv, conv, pcsv;
    if (!paper_only) {
      csv.open(fs::path(out) / "accuracy.csv");
      conv.open(fs::path(out) / "error_vs_samples.csv");
    }
    if (paper) {
      pcsv.open(fs::path(out) / "paper.csv");
      pcsv << "camera,radius_m,reference,kernel,samples,abuffer_ms,kernel_ms,pairs,pairs_truth_below_d,"
              "a_mean_rel,b_mean_abs_over_d,c_mean_rel_all,d_median_rel,e_share_over_5pct,f_sum_abs_over_sum_t,"
              "g_share_over_0_1pct,false_clear_share\n";
    }
    csv << "camera,table,kernel,samples,frames,visible_ms,abuffer_ms,kernel_ms,build_ms,total_ms,mean_rel,p95_rel,"
           "share_over_5pct,max_abs_mm,compared,finite_truth,within_2fp,under_truth,false_clears,"
           "false_clears_beyond_2fp,missed_alarms,missed_alarms_beyond_2fp,false_alarms,p99_excess_fp,"
           "max_excess_fp,vs_exact_mean_rel,vs_exact_p95_rel\n";
    conv << "camera,method,samples_per_pixel,frames,ms,mean_rel_vs_truth,mean_rel_vs_exact_image\n";

    emit(fmt("# Accuracy vs Embree ground truth — %s\n\n", label.c_str()));
    emit(fmt("Scene `%s`: %zu objects, %llu triangles, %zu chunks. D = %g m, threshold T = %g mm, A-buffer `%s`, "
             "renderer `%s` (%s). Load + upload %.0f ms; Embree BVH of the harness' own truth scene %.0f ms.\n\n",
             scene.c_str(), man.objects.size(), (unsigned long long)man.triangles, man.chunks.size(), D,
             threshold_mm, abuffer.c_str(), context.renderer().c_str(), context.platform().c_str(), load_ms,
             gt_build_ms));

    for (size_t ci = 0; ci < cams.size(); ++ci) {
      const ssdf::Camera& cam = cams[ci];
      const ssdf::ViewParams view = ssdf::make_view(cam);
      vgr::RenderRequest base;
      base.camera = cam;
      base.params.radius_m = D;
      base.params.threshold_m = T;
      if (abuffer != "auto") base.abuffer = ssdf::abuffer_mode_from_string(abuffer);
      base.guard_px = guard_px;
      auto render = [&](const Row& row, bool truth, const std::vector<uint32_t>& query = {},
                        const std::vector<uint32_t>& env = {}) {
        vgr::RenderRequest r = base;
        apply_row(r, row);
        r.params.query_set = query;
        r.params.environment_set = env;
        r.frames = truth ? 1 : row.frames;
        r.groundtruth = truth;
        return renderer.render(r);
      };
      const std::string cs = "cam" + std::to_string(ci);
      emit(fmt("## Camera %zu: %s — %dx%d, fov %.0f°\n\n", ci, cam_names[ci].c_str(), cam.width, cam.height,
               double(cam.fov_y_deg)));

      // ---- --paper: comparison with the paper's Table 1 ---------------------
      if (paper) {
        // The visible depth of every pixel (primary rays, file row order):
        // r(x) = D * pixels_per_metre(z(x)) is the projected domain radius the
        // sampling kernels draw from (kernel_sample.comp).
        std::vector<float> ppm(size_t(cam.width) * size_t(cam.height), std::numeric_limits<float>::quiet_NaN());
        std::vector<double> ppm_surface;
        for (int row = 0; row < cam.height; ++row)
          for (int x = 0; x < cam.width; ++x) {
            float z = 0;
            uint32_t id = 0;
            glm::vec3 hit, normal;
            if (!gt.trace_visible(view, x, cam.height - 1 - row, z, id, hit, normal)) continue;
            ppm[size_t(row) * size_t(cam.width) + size_t(x)] = view.pixels_per_metre(z);
            ppm_surface.push_back(view.pixels_per_metre(z));
          }
        // D: --radius, or the D whose median r(x) over the surface pixels is
        // --paper-radius-px (r is linear in D).
        const float Dp = paper_radius_px > 0 && !ppm_surface.empty()
                             ? float(paper_radius_px / quantile(ppm_surface, 0.5))
                             : D;
        auto prender = [&](const Row& row, bool truth, int scale, uint32_t frame = 0) {
          vgr::RenderRequest r = base;
          r.camera.width = cam.width * scale;
          r.camera.height = cam.height * scale;
          r.guard_px = guard_px * scale;
          r.params.radius_m = Dp;
          r.params.threshold_m = 0;
          apply_row(r, row);
          r.params.frame = frame;
          r.groundtruth = truth;
          return renderer.render(r);
        };
        const Row img_row{"grid, no sub-pixel (= exact-image)", ssdf::KernelType::Grid, 1, 1, false, false, false};
        vgr::RenderResult geo = prender(img_row, true, 1);
        vgr::RenderResult img2 = prender(img_row, false, 2);
        const Timing t2 = timing_of(img2);
        const int W = cam.width, H = cam.height, W2 = img2.width;
        if (img2.width != 2 * W || img2.height != 2 * H)
          throw std::runtime_error("paper: the 2x reference came out " + std::to_string(img2.width) + "x" +
                                   std::to_string(img2.height));
        std::vector<double> r_surf, r_near;
        for (size_t i = 0; i < ppm.size(); ++i) {
          if (std::isnan(ppm[i])) continue;
          r_surf.push_back(double(Dp) * ppm[i]);
          if (geo.visible_id[i] != 0 && std::isfinite(geo.distance[i])) r_near.push_back(double(Dp) * ppm[i]);
        }
        emit(fmt("### Comparison with the paper's Table 1 (`--paper`), %dx%d, D = %.4g m%s\n\n", W, H, double(Dp),
                 paper_radius_px > 0 ? fmt(" (chosen so that the median r(x) over the surface pixels is %.0f px)",
                                           double(paper_radius_px)).c_str()
                                     : ""));
        emit(fmt("Projected domain radius r(x) = D · pixels_per_metre(z(x)) at %dx%d (the disk the sampling kernels "
                 "draw from), in pixels: over the %zu surface pixels p10 %.1f / median %.1f / p90 %.1f; over the %zu "
                 "pixels with geometric truth < D p10 %.1f / median %.1f / p90 %.1f (at the %dx%d reference every "
                 "radius is twice that). Disk area at the median over the t < D pixels: %.0f px, i.e. %.0f px per "
                 "sample at 64 samples.\n\n",
                 W, H, r_surf.size(), quantile(r_surf, 0.1), quantile(r_surf, 0.5), quantile(r_surf, 0.9),
                 r_near.size(), quantile(r_near, 0.1), quantile(r_near, 0.5), quantile(r_near, 0.9), 2 * W, 2 * H,
                 3.14159265 * std::pow(quantile(r_near, 0.5), 2), 3.14159265 * std::pow(quantile(r_near, 0.5), 2) / 64));
        emit(fmt("References: **image-space %dx%d** = `grid` with the sub-pixel refinement off on an A-buffer of "
                 "twice the resolution (the same camera at %dx%d; %.0f + %.0f ms) — the pure image-space minimum of "
                 "docs/architecture.md §2, equal to `exact-image` bit for bit (tests/ssdf/test_subpixel.cpp, test_kernels.cpp; "
                 "bench_table1 counts differing pixels wherever it runs both) and far faster than exact-image at that size. Each %dx%d kernel "
                 "pixel x is compared with each of the 4 reference pixels of its 2x2 block that see the same object "
                 "as x, each such pair counting once — i.e. the kernel image upsampled (nearest) to %dx%d and "
                 "compared per pixel there, the paper's \"results are upsampled\" (§4) and \"compared with a "
                 "800x800 ground truth\". Their pixel centres lie ±¼ px from x's, so the reference values differ "
                 "from x's own image-space truth by up to ~0.35 footprints: the `grid, no sub-pixel` row shows that "
                 "floor. **image-space %dx%d**: the same grid at the kernels' resolution (same A-buffer). "
                 "**geometric**: the Embree truth at %dx%d (pixels where the ray and the raster see the same "
                 "object).\n\n",
                 2 * W, 2 * H, 2 * W, 2 * H, t2.abuffer, t2.kernel, W, H, 2 * W, 2 * H, W, H, W, H));
        emit(fmt("Metrics, with k' = min(k, D) (a kernel \"clear\" counts as D), t' = min(t, D), floor D/1000 = %.3g "
                 "m:\n\n"
                 "- (a) **mean rel.** — mean |k' − t| / max(t, D/1000) over pairs with t < D (this harness' main "
                 "metric);\n"
                 "- (b) **mean |Δ|/D** — mean |k' − t'| / D over pairs with t < D or k < D (error relative to the "
                 "domain radius);\n"
                 "- (c) **mean rel. all** — mean |k' − t'| / max(t', D/1000) over *all* pairs of object pixels "
                 "(both clear: 0);\n"
                 "- (d) **median rel.** — median of (a)'s terms;\n"
                 "- (e) **> 5 %%** — share of the t < D pairs with (a)'s term above 5 %%;\n"
                 "- (f) **Σ|Δ|/Σt** — sum of |k' − t| over sum of t, t < D (aggregate relative error);\n"
                 "- (g) **≠ (0.1 %%)** — share of the t < D pairs with (a)'s term above 0.1 %% (not equal within the "
                 "~1/2048 relative precision of the paper's 16-bit depths);\n"
                 "- **clear** — share of the t < D pairs where the kernel is clear (false clears).\n\n",
                 double(Dp) / 1000.0));

        std::vector<Row> prows = {img_row, {"grid (default: true triangles 3x3)", ssdf::KernelType::Grid}};
        for (int s : quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256})
          prows.push_back({"random " + std::to_string(s), ssdf::KernelType::Random, s});
        for (int s : quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256})
          prows.push_back({"halton " + std::to_string(s), ssdf::KernelType::Halton, s});
        const char* ref_names[3] = {"image-space 2x", "image-space 1x", "geometric"};
        std::vector<std::array<PaperMetrics, 3>> pm;
        std::vector<double> pms;
        vgr::RenderResult img1;
        // Kernel image vs the three references (pairs as described above).
        auto compare3 = [&](const vgr::RenderResult& r) {
          std::array<PaperAccumulator, 3> acc;
          for (auto& a : acc) a.D = Dp;
          for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
              const size_t i = size_t(y) * size_t(W) + size_t(x);
              if (r.visible_id[i] == 0) continue;
              for (int j = 0; j < 4; ++j) {
                const size_t c = size_t(2 * y + j / 2) * size_t(W2) + size_t(2 * x + j % 2);
                if (img2.visible_id[c] == r.visible_id[i]) acc[0].add(r.distance[i], img2.distance[c]);
              }
              if (img1.visible_id[i] == r.visible_id[i]) acc[1].add(r.distance[i], img1.distance[i]);
              if (geo.visible_id[i] == r.visible_id[i]) acc[2].add(r.distance[i], geo.distance[i]);
            }
          return std::array<PaperMetrics, 3>{acc[0].result(), acc[1].result(), acc[2].result()};
        };
        for (const Row& row : prows) {
          vgr::RenderResult r = prender(row, false, 1);
          const Timing t = timing_of(r);
          if (&row == &prows[0]) img1 = r;
          const std::array<PaperMetrics, 3> m = compare3(r);
          pm.push_back(m);
          pms.push_back(t.abuffer + t.kernel);
          for (int k = 0; k < 3; ++k)
            pcsv << ci << "," << Dp << "," << ref_names[k] << "," << '"' << row.name << '"' << "," << row.samples
                 << "," << t.abuffer << "," << t.kernel << "," << m[k].pairs << "," << m[k].finite << ","
                 << m[k].mean_rel << "," << m[k].mean_abs_d << "," << m[k].mean_rel_all << "," << m[k].median_rel
                 << "," << m[k].over_5pct << "," << m[k].ratio_sums << "," << m[k].mismatch << ","
                 << m[k].false_clear << "\n";
        }
        for (int k = 0; k < 3; ++k) {
          emit(fmt("#### vs %s%s\n\n", ref_names[k],
                   k == 0 ? " (the paper's reference)" : k == 1 ? " (same A-buffer)" : " (Embree)"));
          emit("| kernel | A-buffer + kernel ms | pairs / t < D | (a) mean rel. | (b) mean \\|Δ\\|/D | (c) mean rel. all | "
               "(d) median rel. | (e) > 5 % | (f) Σ\\|Δ\\|/Σt | (g) ≠ (0.1 %) | clear |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|\n");
          for (size_t r = 0; r < prows.size(); ++r) {
            const PaperMetrics& m = pm[r][k];
            emit(fmt("| %s | %.0f | %llu / %llu | %s | %s | %s | %s | %s | %s | %s | %s |\n", prows[r].name.c_str(),
                     pms[r], (unsigned long long)m.pairs, (unsigned long long)m.finite, pct(m.mean_rel).c_str(),
                     pct(m.mean_abs_d).c_str(), pct(m.mean_rel_all).c_str(), pct(m.median_rel).c_str(),
                     pct(m.over_5pct).c_str(), pct(m.ratio_sums).c_str(), pct(m.mismatch).c_str(),
                     pct(m.false_clear).c_str()));
          }
          emit("\n");
        }
        // How much of a 64-sample figure is the draw: the same kernel at other
        // frame indices (other samples of the sequence / RNG, one frame each).
        {
          std::string spread;
          for (ssdf::KernelType k : {ssdf::KernelType::Random, ssdf::KernelType::Halton}) {
            const Row row{k == ssdf::KernelType::Random ? "random 64" : "halton 64", k, 64};
            double lo[2] = {1e9, 1e9}, hi[2] = {0, 0};
            for (uint32_t f = 0; f < 5; ++f) {
              const std::array<PaperMetrics, 3> m = compare3(prender(row, false, 1, f));
              const double v[2] = {m[0].mean_rel, m[0].mean_abs_d};
              for (int j = 0; j < 2; ++j) {
                lo[j] = std::min(lo[j], v[j]);
                hi[j] = std::max(hi[j], v[j]);
              }
              pcsv << ci << "," << Dp << "," << ref_names[0] << ",\"" << row.name << " frame " << f << "\",64,,,"
                   << m[0].pairs << "," << m[0].finite << "," << m[0].mean_rel << "," << m[0].mean_abs_d << ","
                   << m[0].mean_rel_all << "," << m[0].median_rel << "," << m[0].over_5pct << "," << m[0].ratio_sums
                   << "," << m[0].mismatch << "," << m[0].false_clear << "\n";
            }
            spread += fmt("%s%s: (a) %.2f–%.2f %%, (b) %.2f–%.2f %%", spread.empty() ? "" : "; ", row.name.c_str(),
                          100 * lo[0], 100 * hi[0], 100 * lo[1], 100 * hi[1]);
          }
          emit("Spread over the draw: the same kernels at frame indices 0–4 (other Halton indices / RNG seeds, one "
               "frame each), vs image-space 2x — " + spread + ".\n\n");
        }
        // The paper's own figures, quoted from its text.
        const std::vector<PaperRow> quoted = parse_paper_table(paper_text);
        const int col = W == 200 ? 0 : W == 400 ? 1 : W == 800 ? 2 : -1;
        if (quoted.empty() || col < 0) {
          emit(fmt("Paper figures: %s.\n\n", quoted.empty() ? ("not found in " + paper_text).c_str()
                                                             : "the paper has no column for this resolution"));
        } else {
          emit(fmt("#### Beside the paper's Table 1 (%dx%d; quotations from `%s`, line of each row given)\n\n", W, H,
                   paper_text.c_str()));
          emit("| kernel | paper line | **paper** Sibenik (D = 2 m): ms & error | **paper** Factory (D = 3 m): ms & "
               "error | ours vs image-space 2x: (a) mean rel. | (b) mean \\|Δ\\|/D | (c) mean rel. all | (d) median | "
               "(e) > 5 % | (f) Σ\\|Δ\\|/Σt | (g) ≠ | ours ms (llvmpipe) |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
          for (size_t r = 0; r < prows.size(); ++r) {
            const Row& row = prows[r];
            if (row.kernel != ssdf::KernelType::Random && row.kernel != ssdf::KernelType::Halton) continue;
            const std::string method = row.kernel == ssdf::KernelType::Random ? "random" : "halton";
            const PaperRow* q = nullptr;
            for (const PaperRow& p : quoted)
              if (p.method == method && p.samples == row.samples) q = &p;
            const PaperMetrics& m = pm[r][0];
            emit(fmt("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %.0f |\n", row.name.c_str(),
                     q ? std::to_string(q->line).c_str() : "—",
                     q ? fmt("%g ms & %g %%", q->cells[size_t(col)].first, q->cells[size_t(col)].second).c_str() : "—",
                     q ? fmt("%g ms & %g %%", q->cells[size_t(col) + 3].first, q->cells[size_t(col) + 3].second).c_str()
                       : "—",
                     pct(m.mean_rel).c_str(), pct(m.mean_abs_d).c_str(), pct(m.mean_rel_all).c_str(),
                     pct(m.median_rel).c_str(), pct(m.over_5pct).c_str(), pct(m.ratio_sums).c_str(),
                     pct(m.mismatch).c_str(), pms[r]));
          }
          emit("\nThe paper's columns are quotations (GTX 285, its own scenes and cameras); ours are this run "
               "(llvmpipe on a shared CPU, this scene and camera).\n\n");
        }
        if (paper_only) continue;
      }

      // Geometric truth of the distance and its geometry.
      const Row dist_row{"distance", ssdf::KernelType::Grid};
      vgr::RenderResult truth = render(dist_row, true);
      const Timing tt = timing_of(truth);
      ssdf::TruthGeometry geom = ssdf::analyse_truth(gt, view, D);
      vgr::write_png(fs::path(out) / ("truth_" + cs + ".png"), truth.color, truth.width, truth.color_height);
      {
        std::vector<float> fp_vis, fp_q;
        uint64_t finite = 0, out_view = 0;
        for (size_t i = 0; i < geom.footprint_m.size(); ++i) {
          if (geom.visible_id[i] == 0) continue;
          fp_vis.push_back(ssdf::pixel_footprint(view, geom.visible_depth[i]));
          if (std::isfinite(geom.closest_distance[i])) {
            ++finite;
            fp_q.push_back(geom.footprint_m[i]);
            if (!geom.closest_in_view[i]) ++out_view;
          }
        }
        auto median = [](std::vector<float> v) {
          if (v.empty()) return 0.0f;
          std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
          return v[v.size() / 2];
        };
        auto mx = [](const std::vector<float>& v) { return v.empty() ? 0.0f : *std::max_element(v.begin(), v.end()); };
        std::map<uint32_t, uint64_t> hist;
        for (uint32_t id : geom.visible_id)
          if (id) ++hist[id];
        std::vector<std::pair<uint64_t, uint32_t>> top;
        for (auto [id, c] : hist) top.push_back({c, id});
        std::sort(top.rbegin(), top.rend());
        std::string vis;
        for (size_t k = 0; k < std::min<size_t>(6, top.size()); ++k) {
          const vgr::ObjectInfo* o = man.find_object(top[k].second);
          vis += fmt("%s%u `%s` %llu px", k ? ", " : "", top[k].second, o ? o->name.c_str() : "?",
                     (unsigned long long)top[k].first);
        }
        emit("Most visible objects: " + vis + ".\n\n");
        emit(fmt("Truth: %zu pixels with a surface, %llu with another object within D (%llu of them with the true "
                 "closest point q* outside the view frustum, which no screen-space method can see). Pixel "
                 "footprint fp = 2 z tan(fov/2) / H: median %.2f mm at the visible points, median %.2f mm / max "
                 "%.2f mm at q*. T / median fp(q*) = %.1f. Visible points reconstructed through the camera agree "
                 "with the ray hits to %.3g mm. Embree truth %.0f ms (+ BVH %.0f ms once); truth geometry "
                 "(primary rays + closest points) %.0f ms.\n\n",
                 fp_vis.size(), (unsigned long long)finite, (unsigned long long)out_view,
                 1e3 * double(median(fp_vis)), 1e3 * double(median(fp_q)), 1e3 * double(mx(fp_q)),
                 median(fp_q) > 0 ? double(T / median(fp_q)) : 0.0, 1e3 * double(geom.max_reconstruction_error_m),
                 tt.kernel, tt.build, geom.ms));
      }

      ssdf::CompareOptions copt;
      copt.radius_m = D;
      copt.threshold_m = T;

      // ---- Table 1: the distance kernels -----------------------------------
      // rows[0], rows[1]: the pure image-space minimum (docs/architecture.md §2), the
      // reference; then the same kernels with the sub-pixel refinement.
      std::vector<Row> rows = {{"exact-image, no sub-pixel", ssdf::KernelType::ExactImage, 1, 1, false, false, false},
                               {"grid, no sub-pixel", ssdf::KernelType::Grid, 1, 1, false, false, false},
                               {"exact-image", ssdf::KernelType::ExactImage},
                               {"grid", ssdf::KernelType::Grid},
                               triangles_row("grid, true triangles 3x3", ssdf::KernelType::Grid, 1),
                               triangles_row("grid, true triangles 5x5", ssdf::KernelType::Grid, 2)};
      if (!skip_naive) rows.push_back({"grid (naive, 27 cells of D)", ssdf::KernelType::Grid, 1, 1, true, false, false});
      for (int s : quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256}) {
        rows.push_back({"random " + std::to_string(s), ssdf::KernelType::Random, s});
        rows.push_back({"halton " + std::to_string(s), ssdf::KernelType::Halton, s});
      }
      rows.push_back({"halton 64 x 8 frames (refined)", ssdf::KernelType::Halton, 64, 8});

      // The image-space reference: exact-image, or — where it cannot run
      // (--no-exact, or the driver's loop cap stops it) — grid, which is
      // exact over the same A-buffer by construction (docs/architecture.md §4).
      vgr::RenderResult exact;
      std::string reference = rows[0].name, exact_failure = no_exact ? "left out (--no-exact)" : "";
      if (!no_exact) {
        try {
          exact = render(rows[0], false);
        } catch (const std::exception& e) {
          exact_failure = std::string("failed: ") + e.what();
        }
      }
      if (!exact_failure.empty()) {
        reference = rows[1].name;
        exact = render(rows[1], false);
        emit("exact-image " + exact_failure + "; the image-space reference below is grid.\n\n");
      }
      double grid_ms = 0, grid_err = 0, exact_err = 0, tri_ms = 0, tri_err = 0;
      std::string subpixel_notes;
      // Where the mean error of the exact kernels comes from: the
      // contribution of each band of d / fp(z_q*) to the mean relative error
      // (same pixels and denominator as the table: same visible object,
      // truth < D, |k - t| / max(t, D/1000), clear counted as D).
      const float band_edges[] = {0.5f, 1.0f, 3.0f, 10.0f, 30.0f, INFINITY};
      constexpr int kBands = 6;
      std::string band_rows;
      auto bands = [&](const std::string& name, const vgr::RenderResult& r) {
        double sum[kBands] = {0};
        uint64_t n[kBands] = {0}, total = 0;
        for (size_t i = 0; i < r.distance.size(); ++i) {
          const float t = truth.distance[i];
          if (r.visible_id[i] == 0 || r.visible_id[i] != truth.visible_id[i] || !std::isfinite(t) ||
              std::isnan(r.distance[i]))
            continue;
          const float k = std::isfinite(r.distance[i]) ? r.distance[i] : D;
          const float f = t / geom.footprint_m[i];
          int b = 0;
          while (b < kBands - 1 && !(f < band_edges[b])) ++b;
          sum[b] += std::fabs(k - t) / std::max(t, D / 1000.0f);
          ++n[b];
          ++total;
        }
        std::string row = "| " + name + " |";
        for (int b = 0; b < kBands; ++b)
          row += fmt(" %llu px: %s |", (unsigned long long)n[b], pct(total ? sum[b] / double(total) : 0.0).c_str());
        band_rows += row + "\n";
      };
      emit("### Distance kernels vs geometric truth (and vs " + reference + ", the image-space truth of the paper)\n\n");
      emit("| kernel | A-buffer ms | kernel ms | truth ms / (A-buffer + kernel) | mean rel. err | p95 rel. err | "
           "> 5 % | max abs (mm) | within 2 fp | below truth | false clears (all / beyond 2 fp) | "
           "missed alarms T (all / beyond 2 fp) | false alarms T | vs " + reference + ": mean / p95 | "
           "q* in view only: mean rel. / within 2 fp / false clears beyond 2 fp |\n"
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
      for (const Row& row : rows) {
        if (row.kernel == ssdf::KernelType::ExactImage && !exact_failure.empty()) {
          emit("| " + row.name + " | — | — | — | " + exact_failure + " | | | | | | | | | | |\n");
          continue;
        }
        vgr::RenderResult r;
        try {
          r = row.name == reference ? exact : render(row, false);
        } catch (const std::exception& e) {
          emit("| " + row.name + " | — | — | — | failed: " + e.what() + " | | | | | | | | | | |\n");
          continue;
        }
        const Timing t = timing_of(r);
        if (row.subpixel && t.subpixel_ran)
          subpixel_notes += fmt("- %s: sub-pixel pass (%s) %.0f ms of the kernel's %.0f ms, %llu of %llu pixels lowered "
                                "(%llu over the loop budget%s).\n",
                                row.name.c_str(), t.subpixel_triangles ? "true triangles" : "fragment mesh",
                                t.subpixel_ms, t.kernel, (unsigned long long)t.subpixel_refined,
                                (unsigned long long)t.subpixel_examined, (unsigned long long)t.subpixel_over_budget,
                                t.subpixel_triangles ? ", kept the triangles seen so far" : ", left unrefined");
        if (row.triangles() && t.subpixel_triangles)
          subpixel_notes += fmt("  - A-buffer with triangle references: %llu fragments x %u B = %.2f MB of references, "
                                "triangle table %llu triangles = %.2f MB built in %.0f ms (part of the A-buffer "
                                "ms), staging nodes %u B; %llu point-triangle distances (%.1f per examined pixel).\n",
                                (unsigned long long)t.fragments, t.ref_bytes_per_fragment,
                                double(t.triangle_ref_bytes) / 1e6, (unsigned long long)t.triangles,
                                double(t.triangle_table_bytes) / 1e6, t.triangle_table_ms, t.node_bytes,
                                (unsigned long long)t.triangle_tests,
                                double(t.triangle_tests) / double(std::max<uint64_t>(1, t.subpixel_examined)));
        std::vector<float> rel_map;
        ssdf::CompareMetrics m =
            ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, copt, &rel_map);
        ssdf::CompareOptions vopt = copt;
        vopt.exclude_out_of_view = true;
        ssdf::CompareMetrics mv =
            ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, vopt);
        ssdf::CompareOptions eopt = copt;
        ssdf::CompareMetrics ve = ssdf::compare(r.distance, r.visible_id, exact.distance, exact.visible_id, nullptr, eopt);
        if ((row.kernel == ssdf::KernelType::Grid || row.kernel == ssdf::KernelType::ExactImage) && !row.naive)
          bands(row.name, r);
        if (row.kernel == ssdf::KernelType::Grid && !row.naive && row.subpixel && !row.triangles()) {
          grid_ms = t.abuffer + t.kernel;
          grid_err = m.mean_rel;
        }
        if (row.triangles() && row.sub_radius == 1 && row.kernel == ssdf::KernelType::Grid) {
          tri_ms = t.abuffer + t.kernel;
          tri_err = m.mean_rel;
        }
        if (row.name == reference) exact_err = m.mean_rel;
        const double ratio = tt.kernel / std::max(1e-9, t.abuffer + t.kernel);
        emit(fmt("| %s%s | %.0f | %.0f | %.2f | %s | %s | %s | %.1f | %s | %llu | %llu / %llu | %llu / %llu | %llu | %s / %s | %s / %s / %llu |\n",
                 row.name.c_str(), t.exact_capture ? "" : " (capture not exact!)", t.abuffer, t.kernel, ratio,
                 pct(m.mean_rel).c_str(), pct(m.p95_rel).c_str(), pct(m.share_over_5pct).c_str(), 1e3 * m.max_abs_m,
                 pct(m.finite_truth ? double(m.within_bound) / double(m.finite_truth) : 0.0).c_str(),
                 (unsigned long long)m.under_truth, (unsigned long long)m.false_clears,
                 (unsigned long long)m.false_clears_beyond_margin, (unsigned long long)m.missed_alarms,
                 (unsigned long long)m.missed_alarms_beyond_margin, (unsigned long long)m.false_alarms,
                 pct(ve.mean_rel).c_str(), pct(ve.p95_rel).c_str(), pct(mv.mean_rel).c_str(),
                 pct(mv.finite_truth ? double(mv.within_bound) / double(mv.finite_truth) : 0.0).c_str(),
                 (unsigned long long)mv.false_clears_beyond_margin));
        csv << ci << ",distance," << '"' << row.name << '"' << "," << row.samples << "," << row.frames << ","
            << t.visible << "," << t.abuffer << "," << t.kernel << "," << t.build << "," << t.total << ","
            << m.mean_rel << "," << m.p95_rel << "," << m.share_over_5pct << "," << 1e3 * m.max_abs_m << ","
            << m.compared << "," << m.finite_truth << "," << m.within_bound << "," << m.under_truth << ","
            << m.false_clears << "," << m.false_clears_beyond_margin << "," << m.missed_alarms << ","
            << m.missed_alarms_beyond_margin << "," << m.false_alarms << "," << m.p99_excess_fp << ","
            << m.max_excess_fp << "," << ve.mean_rel << "," << ve.p95_rel << "\n";
        int eh = 0;
        std::vector<uint8_t> png = eval::colorize_error(rel_map, r.width, r.height, error_scale, eh);
        vgr::write_png(fs::path(out) / ("error_" + cs + "_" + slug(row.name) + ".png"), png, r.width, eh);
        if (row.kernel == ssdf::KernelType::Grid && !row.naive && row.subpixel && !row.triangles())
          vgr::write_png(fs::path(out) / ("grid_" + cs + ".png"), r.color, r.width, r.color_height);
      }
      emit(fmt("| Embree ground truth | — | %.0f (BVH %.0f once) | 1 | 0 | 0 | 0 | 0 | — | — | — | — | — | — | — |\n\n",
               tt.kernel, tt.build));
      emit(fmt("Grid (sub-pixel refinement on): %.2f %% mean relative error vs geometric truth in %.0f ms (A-buffer + "
               "kernel); the Embree truth took %.0f ms, %.1fx the grid's time. %s: %.2f %%. Error maps (shared scale "
               "0 .. %.0f %%): `error_%s_*.png`.\n\n",
               100 * grid_err, grid_ms, tt.kernel, tt.kernel / std::max(1e-9, grid_ms), reference.c_str(),
               100 * exact_err, 100 * error_scale, cs.c_str()));
      if (tri_ms > 0)
        emit(fmt("Grid with the sub-pixel refinement on the true triangles (3x3): %.2f %% mean relative error vs "
                 "geometric truth in %.0f ms (A-buffer + kernel).\n\n",
                 100 * tri_err, tri_ms));
      if (!subpixel_notes.empty()) emit(subpixel_notes + "\n");
      if (!band_rows.empty())
        emit("Contribution of each band of d / fp(q*) to the mean relative error (pixels in the band: share of the "
             "mean; the shares add up to the table's mean):\n\n| kernel | d < 0.5 fp | 0.5–1 fp | 1–3 fp | 3–10 fp | "
             "10–30 fp | ≥ 30 fp |\n|---|---|---|---|---|---|---|\n" + band_rows + "\n");

      // ---- Other quantities: directed and X-ray vs their own truth ---------
      emit("### Directed and X-ray kernels vs the Embree truth of the same quantity\n\n"
           "| kernel | A-buffer ms | kernel ms | truth ms | mean rel. err | p95 rel. err | > 5 % | max abs (mm) | "
           "false clears | compared / finite truth |\n|---|---|---|---|---|---|---|---|---|---|\n");
      std::vector<Row> others = {{"directed (1 vector, normal)", ssdf::KernelType::Directed, 1},
                                 {"directed (cone 16, 30°)", ssdf::KernelType::Directed, 16, 1, false, true},
                                 {"xray", ssdf::KernelType::XRay},
                                 {"xray-back", ssdf::KernelType::XRayBack}};
      for (const Row& row : others) {
        vgr::RenderResult tr = render(row, true);
        vgr::RenderResult r = render(row, false);
        const Timing t = timing_of(r), ttr = timing_of(tr);
        ssdf::CompareMetrics m = ssdf::compare(r.distance, r.visible_id, tr.distance, tr.visible_id, nullptr, copt);
        emit(fmt("| %s | %.0f | %.0f | %.0f | %s | %s | %s | %.1f | %llu | %llu / %llu |\n", row.name.c_str(),
                 t.abuffer, t.kernel, ttr.kernel, pct(m.mean_rel).c_str(), pct(m.p95_rel).c_str(),
                 pct(m.share_over_5pct).c_str(), 1e3 * m.max_abs_m, (unsigned long long)m.false_clears,
                 (unsigned long long)m.compared, (unsigned long long)m.finite_truth));
        csv << ci << ",other," << '"' << row.name << '"' << "," << row.samples << "," << row.frames << ","
            << t.visible << "," << t.abuffer << "," << t.kernel << "," << t.build << "," << t.total << ","
            << m.mean_rel << "," << m.p95_rel << "," << m.share_over_5pct << "," << 1e3 * m.max_abs_m << ","
            << m.compared << "," << m.finite_truth << ",,," << m.false_clears << ",,,,,,,,\n";
      }
      emit("\n");

      // ---- Query object with the VDB baseline -------------------------------
      if (query_object != 0) {
        const vgr::ObjectInfo* q = man.find_object(query_object);
        if (!q) throw std::invalid_argument("--query-object " + std::to_string(query_object) + ": no such object");
        // Environment = the static objects other than the query object: what
        // the grid holds (vdb_bake.hpp bakes static objects only).
        std::vector<uint32_t> env;
        for (const vgr::ObjectInfo& o : man.objects)
          if (o.kind == vgr::ObjectKind::Static && o.id != query_object) env.push_back(o.id);
        const std::vector<uint32_t> qs = {query_object};
        vgr::RenderResult qtruth = render(dist_row, true, qs, env);
        ssdf::TruthGeometry qgeom = ssdf::analyse_truth(gt, view, D, qs, env);
        uint64_t qpix = 0;
        for (uint32_t id : qtruth.visible_id) qpix += id == query_object;
        emit(fmt("### Query object %u `%s` (%s) against the %zu static objects: with the OpenVDB baseline\n\n",
                 query_object, q->name.c_str(), vgr::to_string(q->kind), env.size()));
        emit(fmt("%llu pixels show the query object. Kernels run with query_set = {%u} and environment_set = the "
                 "static objects; the truth likewise; the VDB column samples the grid (trilinear) at the world-space "
                 "visible points of those pixels, reconstructed from the truth's visible depth through the "
                 "camera.\n\n",
                 (unsigned long long)qpix, query_object));
        emit("| method | prep | ms | mean rel. err | p95 rel. err | > 5 % | max abs (mm) | within 2 fp | "
             "below truth | false clears (all / beyond 2 fp) | missed alarms T (all / beyond 2 fp) | false alarms T |\n"
             "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        auto qline = [&](const std::string& name, const std::string& prep, double ms, const ssdf::CompareMetrics& m) {
          emit(fmt("| %s | %s | %.0f | %s | %s | %s | %.1f | %s | %llu | %llu / %llu | %llu / %llu | %llu |\n",
                   name.c_str(), prep.c_str(), ms, pct(m.mean_rel).c_str(), pct(m.p95_rel).c_str(),
                   pct(m.share_over_5pct).c_str(), 1e3 * m.max_abs_m,
                   pct(m.finite_truth ? double(m.within_bound) / double(m.finite_truth) : 0.0).c_str(),
                   (unsigned long long)m.under_truth, (unsigned long long)m.false_clears,
                   (unsigned long long)m.false_clears_beyond_margin, (unsigned long long)m.missed_alarms,
                   (unsigned long long)m.missed_alarms_beyond_margin, (unsigned long long)m.false_alarms));
          csv << ci << ",query," << '"' << name << '"' << ",,,,," << ms << ",,," << m.mean_rel << "," << m.p95_rel
              << "," << m.share_over_5pct << "," << 1e3 * m.max_abs_m << "," << m.compared << "," << m.finite_truth
              << "," << m.within_bound << "," << m.under_truth << "," << m.false_clears << ","
              << m.false_clears_beyond_margin << "," << m.missed_alarms << "," << m.missed_alarms_beyond_margin << ","
              << m.false_alarms << "," << m.p99_excess_fp << "," << m.max_excess_fp << ",,\n";
        };
        const std::vector<Row> qrows = {{"exact-image", ssdf::KernelType::ExactImage},
                                        {"grid, no sub-pixel", ssdf::KernelType::Grid, 1, 1, false, false, false},
                                        {"grid", ssdf::KernelType::Grid},
                                        triangles_row("grid, true triangles 3x3", ssdf::KernelType::Grid, 1),
                                        {"random 64", ssdf::KernelType::Random, 64},
                                        {"halton 64", ssdf::KernelType::Halton, 64},
                                        {"halton 64 x 8 frames (refined)", ssdf::KernelType::Halton, 64, 8}};
        for (const Row& row : qrows) {
          if (row.kernel == ssdf::KernelType::ExactImage && no_exact) continue;
          vgr::RenderResult r;
          try {
            r = render(row, false, qs, env);
          } catch (const std::exception& e) {
            emit("| " + row.name + " | — | — | failed: " + e.what() + " | | | | | | | | |\n");
            continue;
          }
          const Timing t = timing_of(r);
          std::vector<float> rel_map;
          ssdf::CompareMetrics m =
              ssdf::compare(r.distance, r.visible_id, qtruth.distance, qtruth.visible_id, &qgeom, copt, &rel_map);
          qline(row.name, fmt("A-buffer %.0f ms", t.abuffer), t.abuffer + t.kernel, m);
          int eh = 0;
          std::vector<uint8_t> png = eval::colorize_error(rel_map, r.width, r.height, error_scale, eh);
          vgr::write_png(fs::path(out) / ("error_" + cs + "_query_" + slug(row.name) + ".png"), png, r.width, eh);
        }
        const fs::path grid_path = vdb_file.empty() ? fs::path(scene) / "distance.vdb" : fs::path(vdb_file);
        if (fs::exists(grid_path)) {
          ssdf::DistanceGrid grid = ssdf::DistanceGrid::open(grid_path);
          const ssdf::DistanceGridInfo& gi = grid.info();
          const bool excluded = std::find(gi.excluded_objects.begin(), gi.excluded_objects.end(), query_object) !=
                                gi.excluded_objects.end();
          std::vector<glm::vec3> pts;
          std::vector<size_t> idx;
          for (size_t i = 0; i < qtruth.visible_id.size(); ++i)
            if (qtruth.visible_id[i] == query_object && qgeom.visible_id[i] == query_object) {
              pts.push_back(qgeom.visible_world[i]);
              idx.push_back(i);
            }
          auto ts = Clock::now();
          std::vector<float> s = grid.sample(pts);
          const double sample_ms = ms_since(ts);
          std::vector<float> vdb(qtruth.distance.size(), std::numeric_limits<float>::quiet_NaN());
          std::vector<uint32_t> vdb_vis(qtruth.distance.size(), 0);
          for (size_t k = 0; k < idx.size(); ++k) {
            vdb[idx[k]] = s[k] >= D ? std::numeric_limits<float>::infinity() : s[k];
            vdb_vis[idx[k]] = query_object;
          }
          std::vector<float> rel_map;
          ssdf::CompareMetrics m =
              ssdf::compare(vdb, vdb_vis, qtruth.distance, qtruth.visible_id, &qgeom, copt, &rel_map);
          qline(fmt("OpenVDB grid (voxel %.0f mm, band %.3g m)", 1e3 * double(gi.voxel_m), double(gi.band_m)),
                fmt("bake (see below), %.1f MB in memory", double(gi.memory_bytes) / 1e6), sample_ms, m);
          int eh = 0;
          std::vector<uint8_t> png = eval::colorize_error(rel_map, qtruth.width, qtruth.height, error_scale, eh);
          vgr::write_png(fs::path(out) / ("error_" + cs + "_query_vdb.png"), png, qtruth.width, eh);
          emit(fmt("\nGrid `%s`: voxel %.1f mm, band %.3g m, %llu active voxels, %.1f MB in memory, excluded objects "
                   "{%s}%s. The VDB's error bound is one voxel (distance_grid.hpp): %.1f mm, i.e. %.1f median "
                   "footprints here.\n",
                   grid_path.string().c_str(), 1e3 * double(gi.voxel_m), double(gi.band_m),
                   (unsigned long long)gi.active_voxels, double(gi.memory_bytes) / 1e6,
                   [&] {
                     std::string e;
                     for (uint32_t id : gi.excluded_objects) e += (e.empty() ? "" : ",") + std::to_string(id);
                     return e;
                   }()
                       .c_str(),
                   excluded ? "" : " — WARNING: the query object is NOT excluded, so the grid reads ~0 on it",
                   1e3 * double(gi.voxel_m), [&] {
                     std::vector<float> f;
                     for (size_t i : idx)
                       if (std::isfinite(qgeom.footprint_m[i])) f.push_back(qgeom.footprint_m[i]);
                     if (f.empty()) return 0.0;
                     std::nth_element(f.begin(), f.begin() + long(f.size() / 2), f.end());
                     return double(gi.voxel_m / f[f.size() / 2]);
                   }()));
          if (!vdb_log.empty() && fs::exists(vdb_log)) {
            emit("\nThe bake (`ssdf-data bake-vdb` output of this run):\n\n```\n");
            emit(read_text(vdb_log));
            emit("```\n");
          }
        } else {
          emit(fmt("\nNo grid at %s: VDB column skipped.\n", grid_path.string().c_str()));
        }
        emit("\n");
      }

      // ---- Error vs samples --------------------------------------------------
      emit("### Error vs samples per pixel (mean relative error)\n\n"
           "| samples | random vs truth | halton vs truth | halton refined (8/frame) vs truth | random vs " + reference +
           " | halton vs " + reference + " | refined vs " + reference + " |\n|---|---|---|---|---|---|---|\n");
      std::vector<eval::PlotSeries> series(6);
      const ssdf::Rgba8 col[3] = {{200, 40, 40, 255}, {30, 90, 200, 255}, {20, 150, 60, 255}};
      const char* names[3] = {"random", "halton", "halton refined 8/frame"};
      for (int c = 0; c < 3; ++c) {
        series[c].label = std::string(names[c]) + " vs truth";
        series[c].color = col[c];
        series[c + 3].label = std::string(names[c]) + " vs " + reference;
        series[c + 3].color = col[c];
        series[c + 3].dashed = true;
      }
      const std::vector<int> counts = quick ? std::vector<int>{8, 32, 128} : std::vector<int>{8, 16, 32, 64, 128, 256, 512};
      for (int s : counts) {
        double e[3], ei[3];
        for (int c = 0; c < 3; ++c) {
          Row row{names[c], c == 0 ? ssdf::KernelType::Random : ssdf::KernelType::Halton, c == 2 ? 8 : s,
                  c == 2 ? std::max(1, s / 8) : 1};
          vgr::RenderResult r = render(row, false);
          const Timing t = timing_of(r);
          e[c] = ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, copt).mean_rel;
          ei[c] = ssdf::compare(r.distance, r.visible_id, exact.distance, exact.visible_id, nullptr, copt).mean_rel;
          series[c].x.push_back(s);
          series[c].y.push_back(e[c]);
          series[c + 3].x.push_back(s);
          series[c + 3].y.push_back(ei[c]);
          conv << ci << "," << names[c] << "," << s << "," << row.frames << "," << t.kernel << "," << e[c] << ","
               << ei[c] << "\n";
        }
        emit(fmt("| %d | %s | %s | %s | %s | %s | %s |\n", s, pct(e[0]).c_str(), pct(e[1]).c_str(), pct(e[2]).c_str(),
                 pct(ei[0]).c_str(), pct(ei[1]).c_str(), pct(ei[2]).c_str()));
      }
      // The floor: exact-image (= grid) vs the geometric truth.
      eval::PlotSeries floor;
      floor.label = reference + " vs truth";
      floor.color = {0, 0, 0, 255};
      floor.dashed = true;
      floor.markers = false;
      floor.x = {double(counts.front()), double(counts.back())};
      floor.y = {exact_err, exact_err};
      series.push_back(floor);
      eval::PlotOptions po;
      po.width = 720;
      po.height = 440;
      po.title = label + ": mean relative error vs samples per pixel (" + std::to_string(cam.width) + "x" +
                 std::to_string(cam.height) + ", D = " + fmt("%g", D) + " m)";
      po.x_label = "samples per pixel (refined: 8 per frame x frames)";
      po.y_label = "mean relative error";
      po.log_x = true;
      po.log_y = true;
      po.y_percent = true;
      std::vector<uint8_t> plot = eval::plot_curves(series, po);
      vgr::write_png(fs::path(out) / ("error_vs_samples_" + cs + ".png"), plot, po.width, po.height);
      emit(fmt("\nPlot: `error_vs_samples_%s.png`; CSV: `error_vs_samples.csv`.\n\n", cs.c_str()));
    }
    std::ofstream(fs::path(out) / "accuracy.md") << md;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_accuracy: %s\n", e.what());
    return 1;
  }
}
