// truth_summary.cpp — the geometric truth of one camera and its summary
// paragraph (tables.hpp).
#include "tables.hpp"

#include <vgr/format/png.hpp>

#include <algorithm>
#include <cmath>
#include <map>

namespace eval {

Truth geometric_truth(const CameraRun& run, Report& report) {
  const ssdf::ViewParams& view = run.view;
  const vgr::Manifest& man = run.man;
  const float D = run.D, T = run.T;
  auto emit = [&](const std::string& s) { report.emit(s); };

  vgr::RenderResult truth = run.render(distance_truth_row(), true);
  const Timing tt = timing_of(truth);
  ssdf::TruthGeometry geom = ssdf::analyse_truth(run.gt, view, D);
  vgr::write_png(fs::path(run.opt.out) / ("truth_" + run.cs + ".png"), truth.color, truth.width, truth.color_height);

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
  return {std::move(truth), tt, std::move(geom)};
}

}  // namespace eval
