// paper_table.cpp — eval_accuracy --paper: the comparison with the paper's
// Table 1 (tables.hpp; the metrics and the quotation in paper_metrics.hpp).
#include "paper_metrics.hpp"
#include "tables.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace eval {

void paper_comparison(const CameraRun& run, Report& report) {
  const Options& o = run.opt;
  const ssdf::Camera& cam = run.cam;
  const ssdf::ViewParams& view = run.view;
  const float D = run.D;
  const size_t ci = run.index;
  std::ofstream& pcsv = report.pcsv;
  auto emit = [&](const std::string& s) { report.emit(s); };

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
      if (!run.gt.trace_visible(view, x, cam.height - 1 - row, z, id, hit, normal)) continue;
      ppm[size_t(row) * size_t(cam.width) + size_t(x)] = view.pixels_per_metre(z);
      ppm_surface.push_back(view.pixels_per_metre(z));
    }
  // D: --radius, or the D whose median r(x) over the surface pixels is
  // --paper-radius-px (r is linear in D).
  const float Dp = o.paper_radius_px > 0 && !ppm_surface.empty()
                       ? float(o.paper_radius_px / quantile(ppm_surface, 0.5))
                       : D;
  auto prender = [&](const Row& row, bool truth, int scale, uint32_t frame = 0) {
    vgr::RenderRequest r = run.base;
    r.camera.width = cam.width * scale;
    r.camera.height = cam.height * scale;
    r.guard_px = o.guard_px * scale;
    r.params.radius_m = Dp;
    r.params.threshold_m = 0;
    apply_row(r, row);
    r.params.frame = frame;
    r.groundtruth = truth;
    return run.renderer.render(r);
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
           o.paper_radius_px > 0 ? fmt(" (chosen so that the median r(x) over the surface pixels is %.0f px)",
                                     double(o.paper_radius_px)).c_str()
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
  for (int s : o.quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256})
    prows.push_back({"random " + std::to_string(s), ssdf::KernelType::Random, s});
  for (int s : o.quick ? std::vector<int>{64} : std::vector<int>{64, 128, 256})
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
  const std::vector<PaperRow> quoted = parse_paper_table(o.paper_text);
  const int col = W == 200 ? 0 : W == 400 ? 1 : W == 800 ? 2 : -1;
  if (quoted.empty() || col < 0) {
    const std::string why = !quoted.empty()         ? "the paper has no column for this resolution"
                            : o.paper_text.empty() ? "not quoted (no --paper-text FILE given)"
                                                   : "not found in " + o.paper_text;
    emit("Paper figures: " + why + ".\n\n");
  } else {
    emit(fmt("#### Beside the paper's Table 1 (%dx%d; quotations from `%s`, line of each row given)\n\n", W, H,
             o.paper_text.c_str()));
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
}

}  // namespace eval
