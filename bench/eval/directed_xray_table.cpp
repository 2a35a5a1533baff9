// directed_xray_table.cpp — the directed and X-ray kernels against the
// Embree truth of the same quantity (tables.hpp).
#include "tables.hpp"

namespace eval {

void directed_xray_table(const CameraRun& run, Report& report) {
  auto emit = [&](const std::string& s) { report.emit(s); };

  emit("### Directed and X-ray kernels vs the Embree truth of the same quantity\n\n"
       "| kernel | A-buffer ms | kernel ms | truth ms | mean rel. err | p95 rel. err | > 5 % | max abs (mm) | "
       "false clears | compared / finite truth |\n|---|---|---|---|---|---|---|---|---|---|\n");
  std::vector<Row> others = {{"directed (1 vector, normal)", ssdf::KernelType::Directed, 1},
                             {"directed (cone 16, 30°)", ssdf::KernelType::Directed, 16, 1, false, true},
                             {"xray", ssdf::KernelType::XRay},
                             {"xray-back", ssdf::KernelType::XRayBack}};
  for (const Row& row : others) {
    vgr::RenderResult tr = run.render(row, true);
    vgr::RenderResult r = run.render(row, false);
    const Timing t = timing_of(r), ttr = timing_of(tr);
    ssdf::CompareMetrics m = ssdf::compare(r.distance, r.visible_id, tr.distance, tr.visible_id, nullptr, run.copt);
    emit(fmt("| %s | %.0f | %.0f | %.0f | %s | %s | %s | %.1f | %llu | %llu / %llu |\n", row.name.c_str(),
             t.abuffer, t.kernel, ttr.kernel, pct(m.mean_rel).c_str(), pct(m.p95_rel).c_str(),
             pct(m.share_over_5pct).c_str(), 1e3 * m.max_abs_m, (unsigned long long)m.false_clears,
             (unsigned long long)m.compared, (unsigned long long)m.finite_truth));
    report.csv << run.index << ",other," << '"' << row.name << '"' << "," << row.samples << "," << row.frames << ","
        << t.visible << "," << t.abuffer << "," << t.kernel << "," << t.build << "," << t.total << ","
        << m.mean_rel << "," << m.p95_rel << "," << m.share_over_5pct << "," << 1e3 * m.max_abs_m << ","
        << m.compared << "," << m.finite_truth << ",,," << m.false_clears << ",,,,,,,,\n";
  }
  emit("\n");
}

}  // namespace eval
