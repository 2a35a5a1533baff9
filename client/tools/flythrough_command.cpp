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
  int parallel = 1;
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
  fly_cmd->add_option("--parallel", fo->parallel,
                      "Render over N connections (to the servers of --server a,b,c in turn, or N to one server or "
                      "proxy); the frames are the same as a sequential run's")
      ->check(CLI::Range(1, 256));
  cmd.check = [fo] { fo->path = client::load_path(fo->path_file); };
  cmd.run = [fo](Context& ctx) {
    ctx.what = "flythrough";
    const protocol::SceneInfo si = ctx.client.scene_info(ctx.call);
    render_frame_sequence(ctx, si, fo->render, fo->path, fo->resume, fo->parallel);
  };
  return cmd;
}

}  // namespace ssdf_client
