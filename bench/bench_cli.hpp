// bench/bench_cli.hpp — command-line parsing shared by the bench programs:
// CLI11, with the exit codes of docs/architecture.md §9 (0 after --help,
// 2 on bad usage) instead of CLI11's own error numbers.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace bench {

// Parses argv into APP. Returns the exit code when the program should stop
// (help printed, or a usage error reported on stderr), nothing to go on.
inline std::optional<int> parse_args(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  return std::nullopt;
}

}  // namespace bench
