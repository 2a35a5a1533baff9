// ssdf-client's render options (--camera, --kernel, --samples, ...): one
// definition for every subcommand that renders (render, flythrough, move,
// animate, viewer), and the request and camera they make.
#pragma once

#include <protocol/messages.hpp>
#include <vgr/format/render_options.hpp>

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace ssdf_client {

// The render options every renderer takes (vgr/format/render_options.hpp,
// shared with ssdf-render) plus the client's own.
struct RenderOptions : vgr::RenderOptions {
  bool no_clearance = false;  // no clearance report even with --threshold
};

// Adds the options to `app` (--camera only `with_camera`: flythrough's
// cameras come from its path). Upper limits are the server's (ssdfd's flags):
// it refuses a value past them with InvalidValue naming the limit, which the
// CLI reports as a failed job (exit 1), like any refusal by the server.
void add_render_options(CLI::App* app, RenderOptions& o, bool with_camera);

protocol::RenderRequest make_request(const RenderOptions& o, protocol::CameraMsg camera);

// --camera, else SCENE/cameras/default.json of the server's scene when that
// folder is readable here; throws UsageError otherwise.
protocol::CameraMsg resolve_camera(const RenderOptions& o, const protocol::SceneInfo& info);

}  // namespace ssdf_client
