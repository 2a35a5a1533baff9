// The frame loop that ssdf-client flythrough and animate share.
#pragma once

#include "commands.hpp"
#include "render_options.hpp"

#include <client/camera.hpp>

#include <vector>

namespace ssdf_client {

// Renders `path` into run.out: DIR/frame_NNNNN/ (the files of `render` +
// frame.json) and DIR/frames.csv, with --threshold also the whole run's
// clearance report; prints the worst frame. With `resume`, frames already
// complete on disk are kept. Poses the session's scene per frame (animation
// time, object transforms: only changes are sent).
void render_frame_sequence(Context& ctx, const protocol::SceneInfo& si, const RenderOptions& run,
                           const std::vector<client::PathFrame>& path, bool resume);

}  // namespace ssdf_client
