// ssdf-client clearance: the model-wide clearance analysis (every pair of
// objects closer than a clearance, exact, both witness points), grouped, with
// statuses against a previous run: DIR/clearance.json and DIR/clearance.csv
// (docs/architecture.md §10).
#include "commands.hpp"

#include <client/bcf.hpp>
#include <client/clearance_findings.hpp>

#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

namespace ssdf_client {

using client::Error;

namespace {

struct ClearanceCliOptions {
  double threshold_mm = 50.0, touching_mm = 0.0, group_radius_m = 1.0;
  std::string out, previous;
  std::vector<std::string> set_a, set_b;
  uint32_t max_pairs = 100000;
  bool no_touching = false;
  std::string bcf, bcf_version = "2.1";
  bool bcf_per_pair = false;
  size_t bcf_max_topics = 200;
  std::string previous_text;  // read before connecting
};

// "3,5,pillar_0_1" -> ids: numbers are ids, anything else an object name.
std::vector<uint32_t> resolve_ids(const std::vector<std::string>& items, const protocol::SceneInfo& si,
                                  const char* flag) {
  std::vector<uint32_t> ids;
  for (const std::string& item : items) {
    std::stringstream ss(item);
    std::string tok;
    while (std::getline(ss, tok, ',')) {
      if (tok.empty()) continue;
      char* end = nullptr;
      const unsigned long v = std::strtoul(tok.c_str(), &end, 10);
      if (end && *end == '\0') {
        object_of(si, uint32_t(v), flag);
        ids.push_back(uint32_t(v));
        continue;
      }
      bool found = false;
      for (const auto& o : si.objects)
        if (o.name == tok) ids.push_back(o.id), found = true;
      if (!found) throw UsageError(std::string(flag) + ": no object named \"" + tok + "\" in the scene");
    }
  }
  return ids;
}

// One line on stderr, redrawn: bar, share, chunk pairs, pairs found, ETA.
void draw_progress(const protocol::ClearanceProgress& p) {
  const double share = p.chunk_pairs_total ? double(p.chunk_pairs_done) / double(p.chunk_pairs_total) : 0.0;
  constexpr int kWidth = 28;
  const int filled = int(share * kWidth + 0.5);
  std::string bar(size_t(filled), '#');
  bar.resize(kWidth, '.');
  std::string eta = "--";
  if (p.chunk_pairs_done > 0 && share < 1.0) {
    const double left_s = p.elapsed_ms / 1000.0 * (1.0 - share) / share;
    eta = left_s < 90 ? std::to_string(int(std::ceil(left_s))) + " s" : std::to_string(int(left_s / 60 + 0.5)) + " min";
  }
  std::fprintf(stderr, "\rclearance [%s] %3d%%  %llu/%llu chunk pairs  %llu pairs  %.1f s  ETA %s   ", bar.c_str(),
               int(share * 100.0), (unsigned long long)p.chunk_pairs_done, (unsigned long long)p.chunk_pairs_total,
               (unsigned long long)p.pairs_found, p.elapsed_ms / 1000.0, eta.c_str());
  std::fflush(stderr);
}

}  // namespace

Command add_clearance_command(CLI::App& app, CommonOptions& common) {
  auto o = std::make_shared<ClearanceCliOptions>();
  Command cmd;
  CLI::App* c = cmd.app = app.add_subcommand(
      "clearance", "Every pair of objects closer than a clearance, model-wide and exact, grouped (clearance.json/.csv)");
  c->add_option("--threshold", o->threshold_mm, "Clearance in millimetres: pairs at or below it are reported")
      ->required()
      ->check(CLI::Range(0.0, 1e9));
  c->add_option("--out", o->out, "Output folder for clearance.json and clearance.csv")->required();
  c->add_option("--a", o->set_a, "Objects of set A (ids or names, comma separated); alone: A against everything");
  c->add_option("--b", o->set_b, "Objects of set B; with --a: only A against B");
  c->add_option("--touching-mm", o->touching_mm,
                "Pairs at or below this that do not penetrate are \"touching\" (millimetres)")
      ->check(CLI::Range(0.0, 1e9))
      ->capture_default_str();
  c->add_flag("--no-touching", o->no_touching, "Leave touching pairs out of the report");
  c->add_option("--group-radius", o->group_radius_m,
                "Findings whose witness midpoints lie within this many metres form one group")
      ->check(CLI::Range(0.0, 1e9))
      ->capture_default_str();
  c->add_option("--max-pairs", o->max_pairs, "Report at most this many pairs (the closest)")
      ->check(CLI::Range(1u, 1u << 20))
      ->capture_default_str();
  c->add_option("--previous", o->previous,
                "An earlier clearance.json: findings become new / active / resolved against it");
  c->add_option("--bcf", o->bcf, "Also write the findings as a BCF zip (.bcfzip): a topic per group");
  c->add_option("--bcf-version", o->bcf_version, "BCF-XML version")
      ->check(CLI::IsMember({"2.1", "3.0"}))
      ->capture_default_str();
  c->add_flag("--bcf-per-pair", o->bcf_per_pair, "One BCF topic per pair instead of per group");
  c->add_option("--bcf-max-topics", o->bcf_max_topics,
                "At most this many topics, the closest first (each costs a few server renders)")
      ->check(CLI::Range(size_t(1), size_t(100000)))
      ->capture_default_str();
  cmd.check = [o] {
    if (!o->previous.empty()) o->previous_text = read_text(o->previous);
  };
  cmd.run = [o, &common](Context& ctx) {
    ctx.what = "clearance";
    client::Client& cl = ctx.client;
    const protocol::SceneInfo si = cl.scene_info(ctx.call);
    protocol::ClearanceRequest req;
    req.threshold_m = float(o->threshold_mm / 1000.0);
    req.touching_m = float(o->touching_mm / 1000.0);
    req.include_touching = !o->no_touching;
    req.max_pairs = o->max_pairs;
    req.set_a = resolve_ids(o->set_a, si, "--a");
    req.set_b = resolve_ids(o->set_b, si, "--b");
    const auto t0 = Clock::now();
    bool drew = false;
    const protocol::ClearanceResult r = cl.clearance(
        req,
        [&](const protocol::ClearanceProgress& p) {
          if (common.quiet) return;
          draw_progress(p);
          drew = true;
        },
        ctx.call);
    if (drew) std::fprintf(stderr, "\n");
    client::Findings f = client::make_findings(r, si, float(o->group_radius_m));
    if (!o->previous.empty()) apply_previous(f, o->previous_text, o->previous);
    ctx.what = "writing the clearance report";
    client::write_findings(o->out, f);
    size_t topics = 0;
    if (!o->bcf.empty()) {
      ctx.what = "BCF export";
      client::BcfExportOptions bo;
      bo.version = o->bcf_version == "3.0" ? client::BcfVersion::V3_0 : client::BcfVersion::V2_1;
      bo.per_pair = o->bcf_per_pair;
      bo.max_topics = o->bcf_max_topics;
      topics = client::export_bcf(cl, si, f, o->bcf, bo, ctx.call).size();
    }
    if (!common.quiet) {
      size_t hard = 0, touching = 0;
      for (const auto& x : f.findings)
        if (x.status != "resolved") hard += x.kind == "hard", touching += x.kind == "touching";
      std::fprintf(stderr,
                   "clearance: %zu pairs at or below %.6g mm (%zu hard, %zu touching) in %zu groups, %s, %.1f s -> %s\n",
                   r.pairs.size(), o->threshold_mm, hard, touching, f.groups.size(),
                   r.complete ? "complete" : (r.cancelled ? "CANCELLED (partial)" : "INCOMPLETE (--max-pairs)"),
                   ms_since(t0) / 1000.0, (fs::path(o->out) / "clearance.json").string().c_str());
      if (!o->bcf.empty())
        std::fprintf(stderr, "clearance: %zu BCF %s topics -> %s\n", topics, o->bcf_version.c_str(), o->bcf.c_str());
    }
  };
  return cmd;
}

}  // namespace ssdf_client
