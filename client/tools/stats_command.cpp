// ssdf-client stats: the server's counters as JSON, and a table of its
// memory budgets (docs/architecture.md §13): each budget, what it holds now
// and where its value came from, with the process' RSS and the memory limit
// the defaults were derived from.
#include "commands.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>

namespace ssdf_client {

namespace {
double mib(uint64_t b) { return double(b) / 1048576.0; }
}  // namespace

Command add_stats_command(CLI::App& app, CommonOptions& common) {
  Command cmd;
  cmd.app = app.add_subcommand("stats", "Server counters as JSON on stdout; memory budgets and their use on stderr");
  cmd.run = [&common](Context& ctx) {
    ctx.what = "stats";
    const protocol::Stats st = ctx.client.stats(ctx.call);
    // The server's JSON holds everything in the table (and more); a server
    // from before the budgets gets them added from the table if it sent any.
    nlohmann::json j = nlohmann::json::parse(st.json, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) j = nlohmann::json::object();
    if (!j.contains("memory")) {
      nlohmann::json budgets = nlohmann::json::object();
      for (const protocol::MemoryBudget& b : st.budgets)
        budgets[b.name] = {{"budget_bytes", b.budget_bytes}, {"used_bytes", b.used_bytes}, {"source", b.source}};
      j["memory"] = {{"rss_bytes", st.resident_bytes}, {"limit_bytes", st.memory_limit_bytes},
                     {"limit_source", st.memory_limit_source}, {"budgets", budgets}};
    }
    std::cout << j.dump(2) << "\n";
    if (common.quiet) return;
    std::fprintf(stderr, "RSS %.1f MiB; memory limit %.0f MiB (%s)\n", mib(st.resident_bytes),
                 mib(st.memory_limit_bytes), st.memory_limit_source.empty() ? "unknown" : st.memory_limit_source.c_str());
    if (st.budgets.empty()) std::fprintf(stderr, "the server reports no memory budgets\n");
    for (const protocol::MemoryBudget& b : st.budgets)
      std::fprintf(stderr, "  %-16s %9.1f / %9.1f MiB  (%s)\n", b.name.c_str(), mib(b.used_bytes), mib(b.budget_bytes),
                   b.source.c_str());
  };
  return cmd;
}

}  // namespace ssdf_client
