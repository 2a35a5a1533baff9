// query_table.cpp — eval_accuracy --query-object: the query object against
// the static environment, with the OpenVDB grid as a baseline (tables.hpp).
#include "plot.hpp"
#include "tables.hpp"

#include <ssdf/reference/distance_grid.hpp>
#include <vgr/format/png.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace eval {

void query_table(const CameraRun& run, Report& report) {
  const Options& o = run.opt;
  if (o.query_object == 0) return;
  const vgr::Manifest& man = run.man;
  const ssdf::ViewParams& view = run.view;
  const float D = run.D;
  auto emit = [&](const std::string& s) { report.emit(s); };

  const vgr::ObjectInfo* q = man.find_object(o.query_object);
  if (!q) throw std::invalid_argument("--query-object " + std::to_string(o.query_object) + ": no such object");
  // Environment = the static objects other than the query object: what
  // the grid holds (vdb_bake.hpp bakes static objects only).
  std::vector<uint32_t> env;
  for (const vgr::ObjectInfo& obj : man.objects)
    if (obj.kind == vgr::ObjectKind::Static && obj.id != o.query_object) env.push_back(obj.id);
  const std::vector<uint32_t> qs = {o.query_object};
  vgr::RenderResult qtruth = run.render(distance_truth_row(), true, qs, env);
  ssdf::TruthGeometry qgeom = ssdf::analyse_truth(run.gt, view, D, qs, env);
  uint64_t qpix = 0;
  for (uint32_t id : qtruth.visible_id) qpix += id == o.query_object;
  emit(fmt("### Query object %u `%s` (%s) against the %zu static objects: with the OpenVDB baseline\n\n",
           o.query_object, q->name.c_str(), vgr::to_string(q->kind), env.size()));
  emit(fmt("%llu pixels show the query object. Kernels run with query_set = {%u} and environment_set = the "
           "static objects; the truth likewise; the VDB column samples the grid (trilinear) at the world-space "
           "visible points of those pixels, reconstructed from the truth's visible depth through the "
           "camera.\n\n",
           (unsigned long long)qpix, o.query_object));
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
    report.csv << run.index << ",query," << '"' << name << '"' << ",,,,," << ms << ",,," << m.mean_rel << "," << m.p95_rel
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
    if (row.kernel == ssdf::KernelType::ExactImage && o.no_exact) continue;
    vgr::RenderResult r;
    try {
      r = run.render(row, false, qs, env);
    } catch (const std::exception& e) {
      emit("| " + row.name + " | — | — | failed: " + e.what() + " | | | | | | | | |\n");
      continue;
    }
    const Timing t = timing_of(r);
    std::vector<float> rel_map;
    ssdf::CompareMetrics m =
        ssdf::compare(r.distance, r.visible_id, qtruth.distance, qtruth.visible_id, &qgeom, run.copt, &rel_map);
    qline(row.name, fmt("A-buffer %.0f ms", t.abuffer), t.abuffer + t.kernel, m);
    int eh = 0;
    std::vector<uint8_t> png = colorize_error(rel_map, r.width, r.height, o.error_scale, eh);
    vgr::write_png(fs::path(o.out) / ("error_" + run.cs + "_query_" + slug(row.name) + ".png"), png, r.width, eh);
  }
  const fs::path grid_path = o.vdb_file.empty() ? fs::path(o.scene) / "distance.vdb" : fs::path(o.vdb_file);
  if (fs::exists(grid_path)) {
    ssdf::DistanceGrid grid = ssdf::DistanceGrid::open(grid_path);
    const ssdf::DistanceGridInfo& gi = grid.info();
    const bool excluded = std::find(gi.excluded_objects.begin(), gi.excluded_objects.end(), o.query_object) !=
                          gi.excluded_objects.end();
    std::vector<glm::vec3> pts;
    std::vector<size_t> idx;
    for (size_t i = 0; i < qtruth.visible_id.size(); ++i)
      if (qtruth.visible_id[i] == o.query_object && qgeom.visible_id[i] == o.query_object) {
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
      vdb_vis[idx[k]] = o.query_object;
    }
    std::vector<float> rel_map;
    ssdf::CompareMetrics m =
        ssdf::compare(vdb, vdb_vis, qtruth.distance, qtruth.visible_id, &qgeom, run.copt, &rel_map);
    qline(fmt("OpenVDB grid (voxel %.0f mm, band %.3g m)", 1e3 * double(gi.voxel_m), double(gi.band_m)),
          fmt("bake (see below), %.1f MB in memory", double(gi.memory_bytes) / 1e6), sample_ms, m);
    int eh = 0;
    std::vector<uint8_t> png = colorize_error(rel_map, qtruth.width, qtruth.height, o.error_scale, eh);
    vgr::write_png(fs::path(o.out) / ("error_" + run.cs + "_query_vdb.png"), png, qtruth.width, eh);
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
    if (!o.vdb_log.empty() && fs::exists(o.vdb_log)) {
      emit("\nThe bake (`ssdf-data bake-vdb` output of this run):\n\n```\n");
      emit(read_text(o.vdb_log));
      emit("```\n");
    }
  } else {
    emit(fmt("\nNo grid at %s: VDB column skipped.\n", grid_path.string().c_str()));
  }
  emit("\n");
}

}  // namespace eval
