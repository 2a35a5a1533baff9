// paper_metrics.cpp — see paper_metrics.hpp.
#include "paper_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <regex>

namespace eval {

void PaperAccumulator::add(float k, float t) {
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

PaperMetrics PaperAccumulator::result() const {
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

std::vector<PaperRow> parse_paper_table(const std::filesystem::path& text) {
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

}  // namespace eval
