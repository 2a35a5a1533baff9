// eval_accuracy: the paper's Table 1 with real ground truth beside the
// image-space one.
//
// For a scene and a set of cameras, runs every kernel and the Embree
// geometric truth of the same quantity on the same view and reports per
// kernel: mean and 95th-percentile relative error, share of pixels over 5 %
// error, max absolute error (mm), the share within the pixel-footprint bound
// (ssdf/reference/accuracy.hpp), false clears (truth < D, kernel clear), missed and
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
// --paper adds the comparison with the paper's Table 1 (eval/paper_metrics.hpp;
// OUT/paper.csv), --paper-only writes only that (accuracy.md + paper.csv).
// This file is the command line and the scene setup; each section of the
// report is a function of eval/tables.hpp.
#include "eval/common.hpp"
#include "eval/tables.hpp"

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/gl_context.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"

#include <cstdio>
#include <fstream>

namespace fs = std::filesystem;
using eval::Clock;
using eval::fmt;
using eval::ms_since;

int main(int argc, char** argv) {
  CLI::App app{"eval_accuracy — kernels vs Embree geometric ground truth (the paper's Table 1)"};
  eval::Options o;
  app.add_option("--scene", o.scene, "Scene package directory")->required();
  app.add_option("--camera", o.cameras, "Camera JSON (repeatable); default SCENE/cameras/default.json, else a camera "
                                      "framing the scene bounds (written to OUT/camera.json)");
  app.add_option("--radius", o.radius, "Domain radius D (m)")->check(CLI::Range(1e-4f, 1e4f))->capture_default_str();
  app.add_option("--threshold-mm", o.threshold_mm, "Safety threshold T (mm) for missed / false alarms")
      ->check(CLI::Range(0.0f, 1e7f));
  app.add_option("--res", o.res, "Image width (height follows the camera's aspect)")->check(CLI::Range(16, 4096))
      ->capture_default_str();
  app.add_option("--out", o.out, "Output directory")->capture_default_str();
  app.add_option("--abuffer", o.abuffer, "A-buffer mode (auto = preferred for the driver)")->check(CLI::IsMember({"auto", "stencil", "list", "two-pass"}))
      ->capture_default_str();
  app.add_option("--query-object", o.query_object, "Query object id: adds the query table with the VDB column");
  app.add_option("--vdb", o.vdb_file, "Environment grid baked without the query object (default SCENE/distance.vdb)");
  app.add_option("--vdb-log", o.vdb_log, "Output of the `ssdf-data bake-vdb` run that made the grid (quoted)");
  app.add_option("--label", o.label, "Scene label for the tables");
  app.add_option("--error-scale", o.error_scale, "Relative error at the top of the error-map colour scale")
      ->capture_default_str();
  app.add_flag("--quick", o.quick, "Fewer rows and curve points (smoke runs)");
  app.add_option("--guard-px", o.guard_px, "Guard band in pixels for every GL kernel (docs/architecture.md §4: objects just outside "
                                         "the view still count)")
      ->check(CLI::Range(0, 256))->capture_default_str();
  app.add_flag("--paper", o.paper, "Add the comparison with the paper's Table 1 (image-space truth at 2x the "
                                 "resolution, several metrics, the paper's figures quoted); writes OUT/paper.csv");
  app.add_flag("--paper-only", o.paper_only, "Only the --paper section (implies --paper)");
  app.add_option("--paper-radius-px", o.paper_radius_px, "--paper: choose D so that the median projected radius r(x) "
                                                       "over the surface pixels is this many pixels (else --radius)")
      ->check(CLI::Range(0.0f, 4096.0f));
  app.add_option("--paper-text", o.paper_text, "--paper: the paper's text, its Table 1 quoted beside ours (e.g. "
                                               "shared/paper/ssdf-paper.txt beside the repository; no default: "
                                               "without it the paper's figures are not quoted)");
  app.add_flag("--skip-naive", o.skip_naive, "Leave out the naive grid row");
  app.add_flag("--no-exact", o.no_exact, "Leave out exact-image (grid becomes the image-space reference)");
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  o.paper = o.paper || o.paper_only;

  try {
    fs::create_directories(o.out);
    if (o.label.empty()) o.label = fs::path(o.scene).filename().string();

    ssdf::GlContext context;
    vgr::Package pkg = vgr::Package::open(o.scene);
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

    const eval::Cameras cameras = eval::load_cameras(o, man);
    eval::Report report;
    eval::open_report(report, o);
    report.emit(fmt("# Accuracy vs Embree ground truth — %s\n\n", o.label.c_str()));
    report.emit(fmt("Scene `%s`: %zu objects, %llu triangles, %zu chunks. D = %g m, threshold T = %g mm, A-buffer "
                    "`%s`, renderer `%s` (%s). Load + upload %.0f ms; Embree BVH of the harness' own truth scene "
                    "%.0f ms.\n\n",
                    o.scene.c_str(), man.objects.size(), (unsigned long long)man.triangles, man.chunks.size(),
                    o.radius, o.threshold_mm, o.abuffer.c_str(), context.renderer().c_str(),
                    context.platform().c_str(), load_ms, gt_build_ms));

    for (size_t ci = 0; ci < cameras.cams.size(); ++ci) {
      const eval::CameraRun run = eval::make_camera_run(o, man, renderer, gt, ci, cameras.cams[ci]);
      const ssdf::Camera& cam = run.cam;
      report.emit(fmt("## Camera %zu: %s — %dx%d, fov %.0f°\n\n", ci, cameras.names[ci].c_str(), cam.width,
                      cam.height, double(cam.fov_y_deg)));
      if (o.paper) {
        eval::paper_comparison(run, report);
        if (o.paper_only) continue;
      }
      const eval::Truth truth = eval::geometric_truth(run, report);
      const eval::Reference reference = eval::distance_table(run, truth, report);
      eval::directed_xray_table(run, report);
      eval::query_table(run, report);
      eval::error_vs_samples(run, truth, reference, report);
    }
    std::ofstream(fs::path(o.out) / "accuracy.md") << report.md;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_accuracy: %s\n", e.what());
    return 1;
  }
}
