// ssdf-client's subcommands (docs/architecture.md §9): one file each, a thin
// main (ssdf_client_main.cpp) that parses, connects and runs the one given.
// Internal to the ssdf-client tool.
#pragma once

#include <client/stopwatch.hpp>

#include <client/client.hpp>

#include <CLI/CLI.hpp>

#include <array>
#include <chrono>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace ssdf_client {

namespace fs = std::filesystem;
using client::Clock;  // client/stopwatch.hpp
using client::ms_since;

// The options before the subcommand.
struct CommonOptions {
  std::string server = "127.0.0.1:7450", token_file;
  int timeout_s = 600;
  int reconnect = 5;   // attempts per request after a lost connection (client::ConnectOptions)
  bool quiet = false;
};

// Bad usage found after parsing (exit 2).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// What a subcommand runs with once connected.
struct Context {
  client::Client& client;
  client::CallOptions call;
  const CommonOptions& common;
  // The step under way, named in a failure's one-line reason ("render",
  // "clearance report"); main prints it.
  const char*& what;
};

// One subcommand: `check` validates local inputs before connecting (may be
// empty), `run` does the work (a failure throws; success exits 0).
struct Command {
  CLI::App* app = nullptr;
  std::function<void()> check;
  std::function<void(Context&)> run;
};

// In the order of `ssdf-client --help`.
Command add_info_command(CLI::App& app, CommonOptions& common);
Command add_stats_command(CLI::App& app, CommonOptions& common);
Command add_render_command(CLI::App& app, CommonOptions& common);
Command add_point_command(CLI::App& app, CommonOptions& common);
Command add_clearance_command(CLI::App& app, CommonOptions& common);
Command add_flythrough_command(CLI::App& app, CommonOptions& common);
Command add_move_command(CLI::App& app, CommonOptions& common);
Command add_animate_command(CLI::App& app, CommonOptions& common);
Command add_viewer_command(CLI::App& app, CommonOptions& common);

// Helpers shared by the subcommands (command_util.cpp).
std::string read_text(const fs::path& p);               // throws client::Error(Usage) naming the file
void write_text_atomic(const fs::path& p, const std::string& text);  // via p.part + rename
std::string name_of(const protocol::SceneInfo& info, uint32_t id);   // object name, "#ID" or "none"
// The scene's object `id`; throws UsageError naming `what` if it is not in the scene.
const protocol::ObjectEntry& object_of(const protocol::SceneInfo& si, uint32_t id, const std::string& what);
// Adds the per-pixel truth outputs (visible id, depth, witness) to a render
// whose clearance report is wanted, when the server speaks protocol version 2
// (the report then needs no point queries).
void ask_for_truth(protocol::RenderRequest& request, const client::Client& client);
// "A,B,C" -> three finite numbers (flag named in errors).
protocol::Vec3 parse_triple(const std::string& flag, const std::string& s);

}  // namespace ssdf_client
