// distance_table.cpp — the paper's Table 1 with the geometric truth: the
// distance kernels against the Embree truth and the image-space reference
// (tables.hpp).
#include "plot.hpp"
#include "tables.hpp"

#include <vgr/format/png.hpp>

#include <cmath>

namespace eval {

Reference distance_table(const CameraRun& run, const Truth& geometric, Report& report) {
  const Options& o = run.opt;
  const float D = run.D;
  const vgr::RenderResult& truth = geometric.image;
  const Timing& tt = geometric.timing;
  const ssdf::TruthGeometry& geom = geometric.geom;
  auto emit = [&](const std::string& s) { report.emit(s); };

    // rows[0], rows[1]: the pure image-space minimum (docs/architecture.md §2), the
  // reference; then the same kernels with the sub-pixel refinement.
  std::vector<Row> rows = {{"exact-image, no sub-pixel", ssdf::KernelType::ExactImage, 1, 1, false, false, false},
                           {"grid, no sub-pixel", ssdf::KernelType::Grid, 1, 1, false, false, false},
                           {"exact-image", ssdf::KernelType::ExactImage},
                           {"grid", ssdf::KernelType::Grid},
                           triangles_row("grid, true triangles 3x3", ssdf::KernelType::Grid, 1),
                           triangles_row("grid, true triangles 5x5", ssdf::KernelType::Grid, 2)};
  if (!o.skip_naive) rows.push_back({"grid (naive, 27 cells of D)", ssdf::KernelType::Grid, 1, 1, true, false, false});
  for (int s : o.quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256}) {
    rows.push_back({"random " + std::to_string(s), ssdf::KernelType::Random, s});
    rows.push_back({"halton " + std::to_string(s), ssdf::KernelType::Halton, s});
  }
  rows.push_back({"halton 64 x 8 frames (refined)", ssdf::KernelType::Halton, 64, 8});

  // The image-space reference: exact-image, or — where it cannot run
  // (--no-exact, or the driver's loop cap stops it) — grid, which is
  // exact over the same A-buffer by construction (docs/architecture.md §4).
  vgr::RenderResult exact;
  std::string reference = rows[0].name, exact_failure = o.no_exact ? "left out (--no-exact)" : "";
  if (!o.no_exact) {
    try {
      exact = run.render(rows[0], false);
    } catch (const std::exception& e) {
      exact_failure = std::string("failed: ") + e.what();
    }
  }
  if (!exact_failure.empty()) {
    reference = rows[1].name;
    exact = run.render(rows[1], false);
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
      r = row.name == reference ? exact : run.render(row, false);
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
        ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, run.copt, &rel_map);
    ssdf::CompareOptions vopt = run.copt;
    vopt.exclude_out_of_view = true;
    ssdf::CompareMetrics mv =
        ssdf::compare(r.distance, r.visible_id, truth.distance, truth.visible_id, &geom, vopt);
    ssdf::CompareOptions eopt = run.copt;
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
    report.csv << run.index << ",distance," << '"' << row.name << '"' << "," << row.samples << "," << row.frames << ","
        << t.visible << "," << t.abuffer << "," << t.kernel << "," << t.build << "," << t.total << ","
        << m.mean_rel << "," << m.p95_rel << "," << m.share_over_5pct << "," << 1e3 * m.max_abs_m << ","
        << m.compared << "," << m.finite_truth << "," << m.within_bound << "," << m.under_truth << ","
        << m.false_clears << "," << m.false_clears_beyond_margin << "," << m.missed_alarms << ","
        << m.missed_alarms_beyond_margin << "," << m.false_alarms << "," << m.p99_excess_fp << ","
        << m.max_excess_fp << "," << ve.mean_rel << "," << ve.p95_rel << "\n";
    int eh = 0;
    std::vector<uint8_t> png = colorize_error(rel_map, r.width, r.height, o.error_scale, eh);
    vgr::write_png(fs::path(o.out) / ("error_" + run.cs + "_" + slug(row.name) + ".png"), png, r.width, eh);
    if (row.kernel == ssdf::KernelType::Grid && !row.naive && row.subpixel && !row.triangles())
      vgr::write_png(fs::path(o.out) / ("grid_" + run.cs + ".png"), r.color, r.width, r.color_height);
  }
  emit(fmt("| Embree ground truth | — | %.0f (BVH %.0f once) | 1 | 0 | 0 | 0 | 0 | — | — | — | — | — | — | — |\n\n",
           tt.kernel, tt.build));
  emit(fmt("Grid (sub-pixel refinement on): %.2f %% mean relative error vs geometric truth in %.0f ms (A-buffer + "
           "kernel); the Embree truth took %.0f ms, %.1fx the grid's time. %s: %.2f %%. Error maps (shared scale "
           "0 .. %.0f %%): `error_%s_*.png`.\n\n",
           100 * grid_err, grid_ms, tt.kernel, tt.kernel / std::max(1e-9, grid_ms), reference.c_str(),
           100 * exact_err, 100 * o.error_scale, run.cs.c_str()));
  if (tri_ms > 0)
    emit(fmt("Grid with the sub-pixel refinement on the true triangles (3x3): %.2f %% mean relative error vs "
             "geometric truth in %.0f ms (A-buffer + kernel).\n\n",
             100 * tri_err, tri_ms));
  if (!subpixel_notes.empty()) emit(subpixel_notes + "\n");
  if (!band_rows.empty())
    emit("Contribution of each band of d / fp(q*) to the mean relative error (pixels in the band: share of the "
         "mean; the shares add up to the table's mean):\n\n| kernel | d < 0.5 fp | 0.5–1 fp | 1–3 fp | 3–10 fp | "
         "10–30 fp | ≥ 30 fp |\n|---|---|---|---|---|---|---|\n" + band_rows + "\n");
  return {reference, std::move(exact), exact_err};
}

}  // namespace eval
