// ssdf-client flythrough: render a camera path (explicit frames or keyframes
// with spline + slerp, client/camera.hpp) into DIR/frame_NNNNN/ + DIR/frames.csv.
#include "commands.hpp"
#include "frame_sequence.hpp"
#include "render_options.hpp"

#include <client/camera.hpp>

#include <memory>

namespace ssdf_client {

namespace {
struct FlythroughOptions {
  RenderOptions render;
  std::string path_file;
  bool resume = false;
  std::vector<client::PathFrame> path;  // loaded before connecting
};
}  // namespace

Command add_flythrough_command(CLI::App& app, CommonOptions&) {
  auto fo = std::make_shared<FlythroughOptions>();
  Command cmd;
  CLI::App* fly_cmd = cmd.app =
      app.add_subcommand("flythrough", "Render a camera path: DIR/frame_NNNNN/ + DIR/frames.csv");
  fly_cmd->add_option("--path", fo->path_file, "Path JSON: {\"frames\":[...]} or {\"fps\":F,\"keyframes\":[...]}")->required();
  add_render_options(fly_cmd, fo->render, false);
  fly_cmd->add_flag("--resume", fo->resume, "Skip frames already complete on disk");
  cmd.check = [fo] { fo->path = client::load_path(fo->path_file); };
  cmd.run = [fo](Context& ctx) {
    ctx.what = "flythrough";
    const protocol::SceneInfo si = ctx.client.scene_info(ctx.call);
    render_frame_sequence(ctx, si, fo->render, fo->path, fo->resume);
  };
  return cmd;
}

}  // namespace ssdf_client
