// ssdf-client viewer: the interactive window (client/viewer.hpp).
#include "commands.hpp"
#include "render_options.hpp"

#include <client/viewer.hpp>

#include <memory>

namespace ssdf_client {

namespace {
struct ViewerCommandOptions {
  RenderOptions render;
  client::ViewerOptions viewer;
};
}  // namespace

Command add_viewer_command(CLI::App& app, CommonOptions&) {
  auto vo = std::make_shared<ViewerCommandOptions>();
  client::ViewerOptions& view_opt = vo->viewer;
  Command cmd;
  CLI::App* view_cmd = cmd.app = app.add_subcommand(
      "viewer", "Interactive window: WASD/QE + mouse drag fly, K kernel, [ ] samples, R/F radius, T/G threshold, P "
                "screenshot, Esc quit; the title shows distance + nearest object under the cursor");
  add_render_options(view_cmd, vo->render, true);
  view_cmd->add_option("--show-frames", view_opt.frames, "Scripted: quit after this many images were shown (0 = interactive)")
      ->check(CLI::Range(0, 100000));
  view_cmd->add_option("--screenshot", view_opt.screenshot, "Scripted: write the last frame to this PNG before quitting");
  view_cmd->add_flag("--flat{false},--shaded{true}", view_opt.shade,
                     "The flat colour map instead of the colours shaded by the visible surface (default: shaded)");
  view_cmd->add_option("--refine-rounds", view_opt.refine_rounds, "Refinement requests while the camera rests")
      ->check(CLI::Range(0, 64))->capture_default_str();
  cmd.run = [vo](Context& ctx) {
    ctx.what = "viewer";
    client::Client& c = ctx.client;
    const protocol::SceneInfo si = c.scene_info(ctx.call);
    vo->viewer.request = make_request(vo->render, resolve_camera(vo->render, si));
    vo->viewer.objects = si.objects;
    client::run_viewer(c, vo->viewer);
  };
  return cmd;
}

}  // namespace ssdf_client
