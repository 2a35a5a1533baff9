// bench_clearance: the model-wide clearance analysis (vgr/clearance.hpp) on
// existing packages, all vs all: time, pairs, peak RSS, and where the time
// goes (broad phase, waiting for decodes, BVH builds, narrow phase). One row
// per package, a Markdown table; each package in its own process
// (--isolate, the default) so that every row's peak RSS is its own.
//
//   build/bin/ssdf-data generate-factory --out /tmp/f16m --triangles 16000000 --seed 1
//   build/bin/bench_clearance --scene /tmp/f1m --scene /tmp/f4m --scene /tmp/f16m --threshold-mm 50 --cache-mb 256
#include "bench_cli.hpp"

#include <vgr/clearance.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace {

double peak_rss_mb() {
  std::ifstream f("/proc/self/status");
  std::string key;
  while (f >> key) {
    if (key == "VmHWM:") {
      double kb = 0;
      f >> kb;
      return kb / 1024.0;
    }
    std::string rest;
    std::getline(f, rest);
  }
  return 0.0;
}

int run_one(const std::string& scene, const vgr::ClearanceOptions& o, bool compare_unlimited) {
  const vgr::Package pkg = vgr::Package::open(scene);
  const vgr::ClearanceReport r = vgr::find_clearances(pkg, o);
  const vgr::ClearanceStats& s = r.stats;
  const double rss = peak_rss_mb();
  auto share = [&](double ms) { return s.total_ms > 0 ? 100.0 * ms / s.total_ms : 0.0; };
  size_t hard = 0, touching = 0;
  for (const auto& p : r.pairs) hard += p.kind == vgr::ClearanceKind::Hard, touching += p.kind == vgr::ClearanceKind::Touching;
  std::printf("| %s | %.2f M | %zu | %.2f s | %zu (%zu hard, %zu touching) | %llu | %llu | %.0f MB | %.0f MB | "
              "%.0f %% | %.0f %% | %.0f %% | %.0f %% |\n",
              scene.c_str(), double(pkg.manifest().triangles) / 1e6, pkg.manifest().chunks.size(), s.total_ms / 1000.0,
              r.pairs.size(), hard, touching, (unsigned long long)s.candidate_chunk_pairs,
              (unsigned long long)s.chunks_decoded, double(s.cache_peak_bytes) / 1048576.0, rss, share(s.broad_ms),
              share(s.decode_wait_ms), share(s.bvh_ms), share(s.narrow_ms));
  std::fflush(stdout);
  if (compare_unlimited) {
    vgr::ClearanceOptions u = o;
    u.cache_budget_bytes = 1ull << 42;
    const vgr::ClearanceReport ru = vgr::find_clearances(pkg, u);
    bool same = ru.pairs.size() == r.pairs.size();
    for (size_t i = 0; same && i < r.pairs.size(); ++i)
      same = ru.pairs[i].a == r.pairs[i].a && ru.pairs[i].b == r.pairs[i].b &&
             ru.pairs[i].distance_m == r.pairs[i].distance_m && ru.pairs[i].witness_a == r.pairs[i].witness_a &&
             ru.pairs[i].witness_b == r.pairs[i].witness_b;
    std::printf("|   unlimited cache | | | %.2f s | %zu | | %llu | %.0f MB | | | | | | %s |\n", ru.stats.total_ms / 1000.0,
                ru.pairs.size(), (unsigned long long)ru.stats.chunks_decoded,
                double(ru.stats.cache_peak_bytes) / 1048576.0, same ? "identical report" : "REPORT DIFFERS");
    if (!same) return 1;
  }
  std::fflush(stdout);  // the child leaves with _exit
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Model-wide clearance analysis on packages, all vs all: a Markdown table"};
  std::vector<std::string> scenes;
  double threshold_mm = 50.0, cache_mb = 256.0;
  unsigned threads = 0;
  bool compare = false, in_process = false;
  app.add_option("--scene", scenes, "scene package (repeatable)")->required();
  app.add_option("--threshold-mm", threshold_mm, "clearance, millimetres")->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--cache-mb", cache_mb, "cache budget for decoded chunks' BVHs, MiB")->check(CLI::Range(1.0, 1e7))->capture_default_str();
  app.add_option("--threads", threads, "narrow-phase threads (0 = all cores)")->capture_default_str();
  app.add_flag("--compare-unlimited", compare, "also run with an unlimited cache and compare the reports");
  app.add_flag("--in-process", in_process, "run every scene in this process (peak RSS is then cumulative)");
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;

  vgr::ClearanceOptions o;
  o.threshold_m = float(threshold_mm / 1000.0);
  o.cache_budget_bytes = uint64_t(cache_mb * 1048576.0);
  o.threads = threads;
  std::printf("clearance all vs all at %.6g mm, cache budget %.0f MiB, %u hardware threads\n\n", threshold_mm, cache_mb,
              std::max(1u, std::thread::hardware_concurrency()));
  std::printf("| scene | triangles | chunks | time | pairs | chunk pairs | decodes | cache peak | peak RSS | broad | "
              "decode wait | BVH | narrow |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::fflush(stdout);
  int rc = 0;
  for (const std::string& scene : scenes) {
    try {
      if (in_process) {
        rc |= run_one(scene, o, compare);
        continue;
      }
      const pid_t pid = ::fork();
      if (pid == 0) {
        try {
          _exit(run_one(scene, o, compare));
        } catch (const std::exception& e) {
          std::fprintf(stderr, "bench_clearance: %s: %s\n", scene.c_str(), e.what());
          _exit(1);
        }
      }
      int status = 0;
      ::waitpid(pid, &status, 0);
      if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::fprintf(stderr, "bench_clearance: %s failed\n", scene.c_str());
        rc = 1;
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench_clearance: %s: %s\n", scene.c_str(), e.what());
      rc = 1;
    }
  }
  return rc;
}
