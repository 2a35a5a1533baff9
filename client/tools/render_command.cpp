// ssdf-client render: one distance image, the same options and files as
// ssdf-render (plus the clearance report with --threshold).
#include "commands.hpp"
#include "render_options.hpp"

#include <client/outputs.hpp>

#include <cstdio>
#include <memory>

namespace ssdf_client {

Command add_render_command(CLI::App& app, CommonOptions& common) {
  auto ro = std::make_shared<RenderOptions>();
  Command cmd;
  cmd.app = app.add_subcommand("render", "One distance image: the same options and files as ssdf-render");
  add_render_options(cmd.app, *ro, true);
  cmd.run = [ro, &common](Context& ctx) {
    ctx.what = "render";
    client::Client& c = ctx.client;
    const auto t0 = Clock::now();
    const protocol::SceneInfo si = c.scene_info(ctx.call);
    protocol::RenderRequest req = make_request(*ro, resolve_camera(*ro, si));
    if (req.threshold_m > 0.0f && !ro->no_clearance) ask_for_truth(req, c);
    const client::RenderOutput out = c.render(req, ctx.call);
    client::write_render_files(ro->out, out);
    if (req.threshold_m > 0.0f && !ro->no_clearance) {
      ctx.what = "clearance report";
      const client::ClearanceReport rep = client::clearance_report(c, req.camera, out, req.threshold_m, &si);
      client::write_clearance(ro->out, rep);
      if (!common.quiet)
        std::fprintf(stderr, "ssdf-client: clearance: %zu object pair(s) under %.1f mm (%llu pixels, %llu unresolved)\n",
                     rep.pairs.size(), ro->threshold_mm, static_cast<unsigned long long>(rep.pixels_under),
                     static_cast<unsigned long long>(rep.pixels_unresolved));
    }
    if (!out.complete)
      std::fprintf(stderr, "ssdf-client: warning: incomplete frame (stats.json \"complete\": false)\n");
    std::printf("wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, kernel %s, %.2f s)\n",
                ro->out.c_str(), out.distance.width, out.distance.height, ro->kernel.c_str(), ms_since(t0) / 1000.0);
  };
  return cmd;
}

}  // namespace ssdf_client
