// ssdf-client's render options; see render_options.hpp.
#include "render_options.hpp"

#include "commands.hpp"

#include <client/camera.hpp>

namespace ssdf_client {

void add_render_options(CLI::App* app, RenderOptions& o, bool with_camera) {
  vgr::add_render_options(*app, o, vgr::RenderOptionLimits{}, with_camera,
                          {.camera_default = "SCENE/cameras/default.json of the server's scene when that folder is "
                                             "readable here, else the server's default camera (the package's or one framing the scene)",
                           .abuffer_auto = "the server's choice for its driver",
                           .threshold_also = "also writes the clearance report",
                           .capture_default = "the server's (ssdfd --capture)"});
  app->add_flag("--no-clearance", o.no_clearance, "Skip the clearance report even with --threshold");
}

protocol::RenderRequest make_request(const RenderOptions& o, protocol::CameraMsg camera) {
  if (o.width) camera.width = o.width;
  if (o.height) camera.height = o.height;
  protocol::RenderRequest r;
  r.camera = camera;
  r.kernel = o.kernel;
  r.samples = o.samples;
  r.radius_m = o.radius_m;
  r.query_set = o.query;
  r.environment_set = o.environment;
  r.abuffer = o.abuffer == "auto" ? "" : o.abuffer;  // "": the server's choice for its driver
  r.capture = o.capture;  // "": the server's default
  r.frames = o.frames;
  r.guard_px = o.guard_px;
  r.threshold_m = o.threshold_mm * 1e-3f;
  r.directed_cone = o.cone_deg > 0.0f;
  if (o.cone_deg > 0.0f) r.cone_half_angle_deg = o.cone_deg;
  r.progressive = o.progressive;
  r.deadline_ms = uint32_t(o.deadline_ms);  // <= 1e9 (the binder's check)
  r.subpixel = !o.no_subpixel;
  return r;
}

protocol::CameraMsg resolve_camera(const RenderOptions& o, const protocol::SceneInfo& info) {
  if (!o.camera_path.empty()) return client::load_camera(o.camera_path);
  const fs::path local = fs::path(info.scene_dir) / "cameras" / "default.json";
  if (!info.scene_dir.empty() && fs::is_regular_file(local)) return client::load_camera(local);
  // The server's default camera (docs/architecture.md §7): the package's own
  // or one framing the bounds; older servers send none.
  if (!info.default_camera_source.empty()) return info.default_camera;
  throw UsageError("--camera is required: the server sends no default camera and its scene folder (" +
                   info.scene_dir + ") is not readable here");
}

}  // namespace ssdf_client
