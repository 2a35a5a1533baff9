// ssdf-client: the command-line client of ssdfd (docs/architecture.md §9).
//   ssdf-client [--server HOST:PORT|unix:PATH] [--token-file F] info|stats|render|point|flythrough ...
// Exit codes: 0 success, 2 bad usage, 1 failed job with a one-line reason on
// stderr naming what failed ("cannot connect to 127.0.0.1:7450: connection
// refused", "path.json: keyframes[1].t: must increase ...").
// One file per subcommand (commands.hpp); this main parses, checks the local
// inputs, connects and runs the subcommand given.
#include "commands.hpp"

#include <client/client.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <vector>

using client::Error;
using namespace ssdf_client;

int main(int argc, char** argv) {
  CLI::App app{"ssdf-client — talk to an ssdfd server: scene info, distance images, point queries, fly-throughs"};
  app.require_subcommand(1);
  CommonOptions common;
  app.add_option("--server", common.server,
                 "HOST:PORT or unix:PATH; a comma-separated list: fail over to the next (and spread "
                 "flythrough --parallel over them)")
      ->capture_default_str();
  app.add_option("--reconnect", common.reconnect,
                 "After a lost connection (or a draining server), reconnect, replay the session's scene state and "
                 "retry, up to N times per request (0 = fail at once)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--token-file", common.token_file, "File holding the server's auth token");
  app.add_option("--timeout", common.timeout_s, "Seconds to wait for each answer")->check(CLI::Range(1, 86400))->capture_default_str();
  app.add_flag("-q,--quiet", common.quiet, "No progress on stderr");

  const std::vector<Command> commands = {
      add_info_command(app, common),       add_stats_command(app, common),  add_render_command(app, common),
      add_point_command(app, common),
      add_clearance_command(app, common),
      add_flythrough_command(app, common), add_move_command(app, common),   add_animate_command(app, common),
      add_viewer_command(app, common),
  };

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  const char* what = "ssdf-client";
  try {
    client::ConnectOptions co;
    const std::vector<std::string> servers = client::split_addresses(common.server);
    if (servers.empty()) throw UsageError("--server \"" + common.server + "\": no address");
    co.address = servers.front();
    co.fallback_addresses.assign(servers.begin() + 1, servers.end());
    co.reconnect_attempts = common.reconnect;
    if (!common.quiet)
      co.on_reconnect = [](const std::string& why, const std::string& to) {
        std::fprintf(stderr, "ssdf-client: %s; reconnected to %s, session state replayed\n", why.c_str(), to.c_str());
      };
    if (!common.token_file.empty()) co.token = client::read_token_file(common.token_file);
    const Command* cmd = nullptr;
    for (const Command& c : commands)
      if (c.app->parsed()) cmd = &c;
    if (!cmd) return 0;
    // Validate local inputs before connecting.
    if (cmd->check) cmd->check();

    client::Client c = client::Client::connect(co);
    Context ctx{c, client::CallOptions{}, common, what};
    ctx.call.timeout_ms = common.timeout_s * 1000;
    cmd->run(ctx);
    return 0;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "ssdf-client: %s\n", e.what());
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "ssdf-client: %s%s%s\n", e.kind() == Error::Kind::Connect || e.kind() == Error::Kind::Auth ? "" : what,
                 e.kind() == Error::Kind::Connect || e.kind() == Error::Kind::Auth ? "" : ": ", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ssdf-client: %s: %s\n", what, e.what());
    return 1;
  }
}
