// common.cpp — see common.hpp.
#include "common.hpp"

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include <cctype>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace eval {

using nlohmann::json;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string slug(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}


std::string pct(double v) { return fmt("%.2f %%", 100.0 * v); }

double quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, size_t(p * double(v.size())));
  std::nth_element(v.begin(), v.begin() + long(k), v.end());
  return v[k];
}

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

void Report::emit(const std::string& s) {
  md += s;
  std::fputs(s.c_str(), stdout);
  std::fflush(stdout);
}

void open_report(Report& report, const Options& o) {
  // --paper-only writes paper.csv (and accuracy.md) only.
  if (!o.paper_only) {
    report.csv.open(fs::path(o.out) / "accuracy.csv");
    report.conv.open(fs::path(o.out) / "error_vs_samples.csv");
  }
  if (o.paper) {
    report.pcsv.open(fs::path(o.out) / "paper.csv");
    report.pcsv << "camera,radius_m,reference,kernel,samples,abuffer_ms,kernel_ms,pairs,pairs_truth_below_d,"
                   "a_mean_rel,b_mean_abs_over_d,c_mean_rel_all,d_median_rel,e_share_over_5pct,f_sum_abs_over_sum_t,"
                   "g_share_over_0_1pct,false_clear_share\n";
  }
  report.csv << "camera,table,kernel,samples,frames,visible_ms,abuffer_ms,kernel_ms,build_ms,total_ms,mean_rel,p95_rel,"
                "share_over_5pct,max_abs_mm,compared,finite_truth,within_2fp,under_truth,false_clears,"
                "false_clears_beyond_2fp,missed_alarms,missed_alarms_beyond_2fp,false_alarms,p99_excess_fp,"
                "max_excess_fp,vs_exact_mean_rel,vs_exact_p95_rel\n";
  report.conv << "camera,method,samples_per_pixel,frames,ms,mean_rel_vs_truth,mean_rel_vs_exact_image\n";
}

vgr::RenderResult CameraRun::render(const Row& row, bool truth, const std::vector<uint32_t>& query,
                                    const std::vector<uint32_t>& env) const {
  vgr::RenderRequest r = base;
  apply_row(r, row);
  r.params.query_set = query;
  r.params.environment_set = env;
  r.frames = truth ? 1 : row.frames;
  r.groundtruth = truth;
  return renderer.render(r);
}

CameraRun make_camera_run(const Options& o, const vgr::Manifest& man, vgr::SceneRenderer& renderer,
                          const ssdf::GroundTruthScene& gt, size_t index, const ssdf::Camera& cam) {
  CameraRun run{o, man, renderer, gt, index, "cam" + std::to_string(index), cam, ssdf::make_view(cam), {},
                o.radius, o.threshold_mm * 1e-3f, {}};
  run.base.camera = cam;
  run.base.params.radius_m = run.D;
  run.base.params.threshold_m = run.T;
  if (o.abuffer != "auto") run.base.abuffer = ssdf::abuffer_mode_from_string(o.abuffer);
  run.base.guard_px = o.guard_px;
  run.copt.radius_m = run.D;
  run.copt.threshold_m = run.T;
  return run;
}

namespace {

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

}  // namespace

Cameras load_cameras(const Options& o, const vgr::Manifest& man) {
  Cameras c;
  std::vector<std::string> files = o.cameras;
  if (files.empty()) {
    fs::path def = fs::path(o.scene) / "cameras" / "default.json";
    if (fs::exists(def)) files.push_back(def.string());
  }
  for (const std::string& f : files) {
    c.cams.push_back(ssdf::camera_from_json(read_text(f)));
    c.names.push_back(f);
  }
  if (c.cams.empty()) {
    c.cams.push_back(camera_from_bounds(man.bounds, o.res));
    std::ofstream(fs::path(o.out) / "camera.json") << ssdf::camera_to_json(c.cams.back()) << "\n";
    c.names.push_back("camera from the scene bounds (" + (fs::path(o.out) / "camera.json").string() + ")");
  }
  for (ssdf::Camera& cam : c.cams) {
    const float aspect = float(cam.width) / float(cam.height);
    cam.width = o.res;
    cam.height = std::max(16, int(std::lround(float(o.res) / aspect)));
  }
  return c;
}

}  // namespace eval
