// ssdf/camera.hpp — the camera of docs/architecture.md §2 and the view it induces.
//
// OpenGL view space: the camera looks down -Z, +Y up, right-handed; linear
// view depth z = -view.z (metres, > 0 in front). Pixels: (x, y) with x to the
// right and y *up* from the bottom row inside GL; images written to disk flip
// to row 0 = top.
#pragma once

#include <glm/glm.hpp>

#include <stdexcept>
#include <string>

namespace ssdf {

struct Camera {
  glm::vec3 position{0.0f, 0.0f, 5.0f};
  glm::vec3 target{0.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float fov_y_deg = 60.0f;   // vertical field of view
  float near = 0.05f;        // metres
  float far = 1000.0f;       // metres
  int width = 400;           // pixels
  int height = 400;

  glm::mat4 view() const;
};

// Parses the JSON form of docs/architecture.md §2. Throws std::invalid_argument naming the
// field ("camera.fov_y_deg: must be in (0, 180)").
Camera camera_from_json(const std::string& text);
std::string camera_to_json(const Camera& camera);

// The rasterised view: the camera's pixel grid grown by `guard_px` on every
// side (docs/architecture.md §4 guard band). Buffer pixel (i, j) has its centre at
// ndc = ((i + 0.5 - guard) / width * 2 - 1, (j + 0.5 - guard) / height * 2 - 1)
// in the camera's own NDC, so |ndc| > 1 inside the guard band.
struct ViewParams {
  glm::mat4 view{1.0f};        // world -> view
  glm::mat4 projection{1.0f};  // view -> clip, covering the guarded buffer
  int width = 0, height = 0;   // camera pixels (output images)
  int guard_px = 0;
  int buffer_width() const { return width + 2 * guard_px; }
  int buffer_height() const { return height + 2 * guard_px; }
  float near = 0.05f, far = 1000.0f;
  float tan_half_fov_y = 0.0f;   // camera's (not the guarded) half-angle tangent
  float aspect = 1.0f;           // width / height

  // View-space point of buffer pixel (i, j) at linear depth z (the kernels'
  // reconstruction; its GLSL twin is view_position() in common.glsl).
  glm::vec3 view_position(float i, float j, float z) const;
  // Pixels per metre at linear depth z (projected size of 1 m seen face-on).
  float pixels_per_metre(float z) const { return 0.5f * float(height) / (z * tan_half_fov_y); }
};

ViewParams make_view(const Camera& camera, int guard_px = 0);

}  // namespace ssdf
