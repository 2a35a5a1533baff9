// client/shade.hpp — the shaded colour view (docs/architecture.md §11): the
// server's distance colours (the colour PNG, legend rows below the image)
// multiplied by Lambert shading from the visible surface's normals, which
// are reconstructed from the linear view depth (output bit 16). The page
// (client/web/src/shade.js) does the same arithmetic, so both clients show
// the same picture.
#pragma once

#include <protocol/messages.hpp>

#include <cstdint>
#include <span>

namespace client {

struct ShadeOptions {
  float ambient = 0.35f;  // the darkest a lit-away surface gets: colours stay readable
  // Light direction in view space (towards the viewer, from the upper left):
  // a headlight that still separates faces facing the camera head-on.
  float light[3] = {-0.35f, 0.45f, 1.0f};
};

// Shades the first camera.height rows of `rgba` (camera.width x rows, RGBA8,
// row 0 = top) in place; pixels whose depth is not finite (background) and
// the legend rows below are left as they are. `depth` is camera.width x
// camera.height, metres along the view axis (+inf: no surface). Throws
// std::invalid_argument if the sizes do not fit.
void shade_lambert(std::span<uint8_t> rgba, int rows, std::span<const float> depth, const protocol::CameraMsg& camera,
                   const ShadeOptions& options = {});

}  // namespace client
