// Message value checks shared by both ends (docs/architecture.md §7): known
// kernel and A-buffer names, camera validity. The wire side: encoders in
// messages_encode.cpp, verifying decoders in messages_decode.cpp.
#include "messages_internal.hpp"

namespace protocol {

using namespace messages_detail;

// ---- names -----------------------------------------------------------------
bool is_known_kernel(const std::string& k) {
  return k == "random" || k == "halton" || k == "exact-image" || k == "grid" || k == "directed" || k == "xray" ||
         k == "xray-back" || k == "groundtruth";
}
bool is_known_capture(const std::string& c) { return c.empty() || c == "raster" || c == "rays" || c == "auto"; }
bool is_known_abuffer(const std::string& a) { return a.empty() || a == "stencil" || a == "list" || a == "two-pass"; }

ProtocolError validate_camera(const CameraMsg& c, const Limits& limits) {
  if (!finite3(c.position)) return invalid("camera.position: must be finite");
  if (!finite3(c.target)) return invalid("camera.target: must be finite");
  if (!finite3(c.up)) return invalid("camera.up: must be finite");
  const Vec3 d{c.target[0] - c.position[0], c.target[1] - c.position[1], c.target[2] - c.position[2]};
  const double dl = std::sqrt(double(d[0]) * d[0] + double(d[1]) * d[1] + double(d[2]) * d[2]);
  if (!(dl > 1e-9)) return invalid("camera.target: must differ from camera.position");
  const double ul = std::sqrt(double(c.up[0]) * c.up[0] + double(c.up[1]) * c.up[1] + double(c.up[2]) * c.up[2]);
  if (!(ul > 1e-9) || !std::isfinite(ul)) return invalid("camera.up: must be a non-zero vector");
  const double cx = double(d[1]) * c.up[2] - double(d[2]) * c.up[1];
  const double cy = double(d[2]) * c.up[0] - double(d[0]) * c.up[2];
  const double cz = double(d[0]) * c.up[1] - double(d[1]) * c.up[0];
  if (std::sqrt(cx * cx + cy * cy + cz * cz) <= 1e-6 * dl * ul)
    return invalid("camera.up: must not be parallel to the view direction");
  if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) return invalid("camera.fov_y_deg: must be in (0, 180)");
  if (!(std::isfinite(c.near) && c.near > 0.0f)) return invalid("camera.near: must be a positive number");
  if (!(std::isfinite(c.far) && c.far > c.near)) return invalid("camera.far: must be finite and > near");
  if (c.width < 1 || c.width > limits.max_width)
    return invalid("camera.width: " + std::to_string(c.width) + " is outside [1, " +
                   std::to_string(limits.max_width) + "]");
  if (c.height < 1 || c.height > limits.max_height)
    return invalid("camera.height: " + std::to_string(c.height) + " is outside [1, " +
                   std::to_string(limits.max_height) + "]");
  return {};
}

}  // namespace protocol
