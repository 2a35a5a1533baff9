// accuracy.cpp — truth geometry and image comparison (ssdf/reference/accuracy.hpp).
#include <ssdf/reference/accuracy.hpp>
#include <ssdf/stopwatch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

namespace ssdf {

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

bool contains(std::span<const uint32_t> set, uint32_t id) { return std::find(set.begin(), set.end(), id) != set.end(); }
}  // namespace

TruthGeometry analyse_truth(const GroundTruthScene& scene, const ViewParams& view, float radius_m,
                            std::span<const uint32_t> query_set, std::span<const uint32_t> environment) {
  const auto t0 = Clock::now();
  if (view.guard_px != 0) throw std::invalid_argument("analyse_truth: the view must have no guard band");
  const int W = view.width, H = view.height;
  const size_t n = size_t(W) * H;
  TruthGeometry g;
  g.width = W;
  g.height = H;
  g.visible_id.assign(n, 0);
  g.visible_depth.assign(n, kInf);
  g.visible_world.assign(n, glm::vec3(kNaN));
  g.closest_distance.assign(n, kNaN);
  g.closest_id.assign(n, 0);
  g.closest_depth.assign(n, kNaN);
  g.closest_in_view.assign(n, 0);
  g.footprint_m.assign(n, kNaN);
  const glm::mat4 to_world = glm::inverse(view.view);

  // Visible points, grouped by object for the point queries (one query per
  // object so that the object itself is the one skipped).
  std::map<uint32_t, std::vector<size_t>> by_object;
  for (int row = 0; row < H; ++row)
    for (int x = 0; x < W; ++x) {
      const int y_gl = H - 1 - row;  // trace_visible works in GL row order
      float z = 0;
      uint32_t id = 0;
      glm::vec3 hit, normal;
      if (!scene.trace_visible(view, x, y_gl, z, id, hit, normal)) continue;
      const size_t i = size_t(row) * W + x;
      g.visible_id[i] = id;
      g.visible_depth[i] = z;
      // The kernels' reconstruction (common.glsl view_position), taken to world.
      const glm::vec3 p = glm::vec3(to_world * glm::vec4(view.view_position(float(x), float(y_gl), z), 1.0f));
      g.visible_world[i] = p;
      g.max_reconstruction_error_m = std::max(g.max_reconstruction_error_m, glm::length(p - hit));
      g.footprint_m[i] = pixel_footprint(view, z);
      if (!query_set.empty() && !contains(query_set, id)) continue;
      by_object[id].push_back(i);
    }

  std::vector<glm::vec3> pts;
  for (const auto& [id, pixels] : by_object) {
    pts.clear();
    for (size_t i : pixels) pts.push_back(g.visible_world[i]);
    std::vector<PointQueryResult> q = scene.query_points(pts, radius_m, id, environment);
    for (size_t k = 0; k < pixels.size(); ++k) {
      const size_t i = pixels[k];
      if (!(q[k].distance < radius_m)) {
        g.closest_distance[i] = kInf;
        continue;
      }
      g.closest_distance[i] = q[k].distance;
      g.closest_id[i] = q[k].object_id;
      const glm::vec4 v = view.view * glm::vec4(q[k].closest, 1.0f);
      const float zq = -v.z;
      g.closest_depth[i] = zq;
      g.footprint_m[i] = pixel_footprint(view, std::max(zq, view.near));
      const glm::vec4 clip = view.projection * v;
      const bool in = zq >= view.near && zq <= view.far && clip.w > 0 && std::fabs(clip.x / clip.w) <= 1.0f &&
                      std::fabs(clip.y / clip.w) <= 1.0f;
      g.closest_in_view[i] = in ? 1 : 0;
    }
  }
  g.ms = ms_since(t0);
  return g;
}

CompareMetrics compare(std::span<const float> k, std::span<const uint32_t> k_vis, std::span<const float> t,
                       std::span<const uint32_t> t_vis, const TruthGeometry* geom, const CompareOptions& o,
                       std::vector<float>* rel_map) {
  const size_t n = t.size();
  if (k.size() != n || k_vis.size() != n || t_vis.size() != n || (geom && geom->footprint_m.size() != n))
    throw std::invalid_argument("accuracy::compare: images differ in size");
  CompareMetrics m;
  std::vector<double> rel, excess;
  rel.reserve(n);
  if (rel_map) rel_map->assign(n, kNaN);
  const float D = o.radius_m, T = o.threshold_m;
  double sum_rel = 0, sum_excess = 0;
  for (size_t i = 0; i < n; ++i) {
    if (t_vis[i] == 0 || k_vis[i] != t_vis[i] || std::isnan(t[i]) || std::isnan(k[i])) continue;
    const bool out = geom && std::isfinite(geom->closest_distance[i]) && !geom->closest_in_view[i];
    if (out) {
      ++m.out_of_view;
      if (o.exclude_out_of_view) continue;
    }
    ++m.compared;
    const float fp = geom ? geom->footprint_m[i] : 0.0f;
    const float zp = geom ? geom->visible_depth[i] : 0.0f;
    const bool k_clear = std::isinf(k[i]);
    const double kv = k_clear ? double(D) : double(k[i]);
    if (T > 0) {
      if (kv < T && !(t[i] < T)) ++m.false_alarms;
      if (t[i] < T && !(kv < T)) {
        ++m.missed_alarms;
        if (t[i] < T - o.margin_footprints * fp) ++m.missed_alarms_beyond_margin;
      }
    }
    if (std::isinf(t[i])) continue;
    ++m.finite_truth;
    if (k_clear) {
      ++m.false_clears;
      if (t[i] < D - o.margin_footprints * fp) ++m.false_clears_beyond_margin;
    }
    const double diff = kv - double(t[i]);
    // The denominator is floored at D / 1000 so that touching surfaces (t ~ 0)
    // do not turn one pixel into an arbitrarily large mean.
    const double r = std::fabs(diff) / std::max(double(t[i]), 1e-3 * double(D));
    rel.push_back(r);
    sum_rel += r;
    m.max_rel = std::max(m.max_rel, r);
    m.max_abs_m = std::max(m.max_abs_m, std::fabs(diff));
    if (diff < -(1e-4 + 1e-5 * double(std::isfinite(zp) ? zp : 0.0f))) ++m.under_truth;
    if (geom && fp > 0) {
      const double e = diff / double(fp);
      excess.push_back(e);
      sum_excess += e;
      if (diff <= o.bound_footprints * double(fp)) ++m.within_bound;
    }
    if (rel_map) (*rel_map)[i] = k_clear ? kInf : float(r);
  }
  if (!rel.empty()) {
    m.mean_rel = sum_rel / double(rel.size());
    const size_t p95 = std::min(rel.size() - 1, size_t(std::ceil(0.95 * double(rel.size()))) - 1);
    std::nth_element(rel.begin(), rel.begin() + long(p95), rel.end());
    m.p95_rel = rel[p95];
    m.share_over_5pct = double(std::count_if(rel.begin(), rel.end(), [](double r) { return r > 0.05; })) /
                        double(rel.size());
  }
  if (!excess.empty()) {
    m.mean_excess_fp = sum_excess / double(excess.size());
    const size_t p99 = std::min(excess.size() - 1, size_t(std::ceil(0.99 * double(excess.size()))) - 1);
    std::nth_element(excess.begin(), excess.begin() + long(p99), excess.end());
    m.p99_excess_fp = excess[p99];
    m.max_excess_fp = *std::max_element(excess.begin(), excess.end());
  }
  return m;
}

}  // namespace ssdf
