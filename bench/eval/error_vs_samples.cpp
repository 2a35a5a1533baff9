// error_vs_samples.cpp — mean relative error against samples per pixel: the
// table, error_vs_samples.csv and the plot (tables.hpp).
#include "plot.hpp"
#include "tables.hpp"

#include <vgr/format/png.hpp>

namespace eval {

void error_vs_samples(const CameraRun& run, const Truth& geometric, const Reference& ref, Report& report) {
  const Options& o = run.opt;
  const ssdf::Camera& cam = run.cam;
  const float D = run.D;
  const vgr::RenderResult& truth = geometric.image;
  const ssdf::TruthGeometry& geom = geometric.geom;
  const vgr::RenderResult& exact = ref.image;
  const std::string& reference = ref.name;
  const double exact_err = ref.mean_rel_vs_truth;
  auto emit = [&](const std::string& s) { report.emit(s); };

  emit("### Error vs samples per pixel (mean relative error)\n\n"
       "| samples | random vs truth | halton vs truth | halton refined (8/frame) vs truth | random vs " + reference +
       " | halton vs " + reference + " | refined vs " + reference + " |\n|---|---|---|---|---|---|---|\n");
  std::vector<PlotSeries> series(6);
  const ssdf::Rgba8 col[3] = {{200, 40, 40, 255}, {30, 90, 200, 255}, {20, 150, 60, 255}};
  const char* names[3] = {"random", "halton", "halton refined 8/frame"};
  for (int c = 0; c < 3; ++c) {
    series[c].label = std::string(names[c]) + " vs truth";
    series[c].color = col[c];
    series[c + 3].label = std::string(names[c]) + " vs " + reference;
    series[c + 3].color = col[c];
    series[c + 3].dashed = true;
  }
  const std::vector<int> counts = o.quick ? std::vector<int>{8, 32, 128} : std::vector<int>{8, 16, 32, 64, 128, 256, 512};
  for (int s : counts) {
    double e[3], ei[3];
    for (int c = 0; c < 3; ++c) {
      Row row{names[c], c == 0 ? ssdf::KernelType::Random : ssdf::KernelType::Halton, c == 2 ? 8 : s,
              c == 2 ? std::max(1, s / 8) : 1};
      vgr::RenderResult r = run.render(row, false);
      const Timing t = timing_of(r);
      e[c] = ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, run.copt).mean_rel;
      ei[c] = ssdf::compare(r.distance, r.visible_id, exact.distance, exact.visible_id, nullptr, run.copt).mean_rel;
      series[c].x.push_back(s);
      series[c].y.push_back(e[c]);
      series[c + 3].x.push_back(s);
      series[c + 3].y.push_back(ei[c]);
      report.conv << run.index << "," << names[c] << "," << s << "," << row.frames << "," << t.kernel << "," << e[c] << ","
           << ei[c] << "\n";
    }
    emit(fmt("| %d | %s | %s | %s | %s | %s | %s |\n", s, pct(e[0]).c_str(), pct(e[1]).c_str(), pct(e[2]).c_str(),
             pct(ei[0]).c_str(), pct(ei[1]).c_str(), pct(ei[2]).c_str()));
  }
  // The floor: exact-image (= grid) vs the geometric truth.
  PlotSeries floor;
  floor.label = reference + " vs truth";
  floor.color = {0, 0, 0, 255};
  floor.dashed = true;
  floor.markers = false;
  floor.x = {double(counts.front()), double(counts.back())};
  floor.y = {exact_err, exact_err};
  series.push_back(floor);
  PlotOptions po;
  po.width = 720;
  po.height = 440;
  po.title = o.label + ": mean relative error vs samples per pixel (" + std::to_string(cam.width) + "x" +
             std::to_string(cam.height) + ", D = " + fmt("%g", D) + " m)";
  po.x_label = "samples per pixel (refined: 8 per frame x frames)";
  po.y_label = "mean relative error";
  po.log_x = true;
  po.log_y = true;
  po.y_percent = true;
  std::vector<uint8_t> plot = plot_curves(series, po);
  vgr::write_png(fs::path(o.out) / ("error_vs_samples_" + run.cs + ".png"), plot, po.width, po.height);
  emit(fmt("\nPlot: `error_vs_samples_%s.png`; CSV: `error_vs_samples.csv`.\n\n", run.cs.c_str()));
}

}  // namespace eval
