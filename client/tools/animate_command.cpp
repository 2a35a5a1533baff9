// ssdf-client animate: the scene's animation (moving and deforming objects)
// from a fixed camera over a time range, written like flythrough.
#include "commands.hpp"
#include "frame_sequence.hpp"
#include "render_options.hpp"

#include <client/camera.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

namespace ssdf_client {

namespace {
struct AnimateOptions {
  RenderOptions render;
  double from = 0.0, to = 0.0, fps = 10.0;
  bool resume = false;
};
}  // namespace

Command add_animate_command(CLI::App& app, CommonOptions&) {
  auto ao = std::make_shared<AnimateOptions>();
  Command cmd;
  CLI::App* anim_cmd = cmd.app = app.add_subcommand(
      "animate", "Render the scene's animation (moving and deforming objects) from a fixed camera over a time range: "
                 "DIR/frame_NNNNN/ + DIR/frames.csv, like flythrough");
  anim_cmd->add_option("--from", ao->from, "First time, seconds")->capture_default_str();
  anim_cmd->add_option("--to", ao->to, "Last time, seconds")->required();
  anim_cmd->add_option("--fps", ao->fps, "Frames per second of animation time")->check(CLI::Range(1e-3, 1000.0))->capture_default_str();
  anim_cmd->add_flag("--resume", ao->resume, "Skip frames already complete on disk");
  add_render_options(anim_cmd, ao->render, true);
  cmd.check = [ao] {
    if (!(std::isfinite(ao->from) && std::isfinite(ao->to) && ao->to >= ao->from))
      throw UsageError("animate: need finite --from <= --to");
    if ((ao->to - ao->from) * ao->fps > 1e6) throw UsageError("animate: more than 10^6 frames");
  };
  cmd.run = [ao](Context& ctx) {
    ctx.what = "animate";
    const protocol::SceneInfo si = ctx.client.scene_info(ctx.call);
    const protocol::CameraMsg cam = resolve_camera(ao->render, si);
    std::vector<client::PathFrame> path;
    const long n = long(std::floor((ao->to - ao->from) * ao->fps + 1e-9)) + 1;
    for (long k = 0; k < n; ++k) {
      client::PathFrame f;
      f.camera = cam;
      f.time = std::min(ao->from + double(k) / ao->fps, ao->to);
      f.has_time = true;
      path.push_back(f);
    }
    render_frame_sequence(ctx, si, ao->render, path, ao->resume);
  };
  return cmd;
}

}  // namespace ssdf_client
