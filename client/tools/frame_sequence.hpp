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
// time, object transforms: only changes are sent). `parallel` > 1 renders
// over that many connections (ctx.client and parallel - 1 more, the i-th to
// the i-th server of ctx.client's address list); the files are the same.
// Each frame is written to DIR/frame_NNNNN.part/ and renamed into place.
void render_frame_sequence(Context& ctx, const protocol::SceneInfo& si, const RenderOptions& run,
                           const std::vector<client::PathFrame>& path, bool resume, int parallel = 1);

}  // namespace ssdf_client
