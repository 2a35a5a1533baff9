#include <ssdf/camera.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include <cmath>

namespace ssdf {

glm::mat4 Camera::view() const { return glm::lookAt(position, target, up); }

namespace {

[[noreturn]] void bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("camera." + field + ": " + why);
}

glm::vec3 vec3_field(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) bad(key, "missing");
  const auto& v = j[key];
  if (!v.is_array() || v.size() != 3) bad(key, "expected [x,y,z]");
  glm::vec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) bad(key, "expected numbers");
    out[i] = v[i].get<float>();
    if (!std::isfinite(out[i])) bad(key, "not finite");
  }
  return out;
}

template <class T>
T number_field(const nlohmann::json& j, const char* key, T fallback) {
  if (!j.contains(key)) return fallback;
  const auto& v = j[key];
  if (!v.is_number()) bad(key, "expected a number");
  double d = v.get<double>();
  if (!std::isfinite(d)) bad(key, "not finite");
  if constexpr (std::is_integral_v<T>) {
    if (d != std::floor(d)) bad(key, "expected an integer");
    if (d < 1 || d > 16384) bad(key, "must be 1..16384");
  }
  return static_cast<T>(d);
}

}  // namespace

Camera camera_from_json(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::invalid_argument(std::string("camera: not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw std::invalid_argument("camera: expected a JSON object");
  if (j.contains("camera") && j["camera"].is_object()) j = j["camera"];
  Camera c;
  c.position = vec3_field(j, "position");
  c.target = vec3_field(j, "target");
  c.up = j.contains("up") ? vec3_field(j, "up") : glm::vec3(0, 1, 0);
  c.fov_y_deg = number_field<float>(j, "fov_y_deg", c.fov_y_deg);
  c.near = number_field<float>(j, "near", c.near);
  c.far = number_field<float>(j, "far", c.far);
  c.width = number_field<int>(j, "width", c.width);
  c.height = number_field<int>(j, "height", c.height);
  if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) bad("fov_y_deg", "must be in (0, 180)");
  if (!(c.near > 0.0f)) bad("near", "must be > 0");
  if (!(c.far > c.near)) bad("far", "must be > near");
  glm::vec3 fwd = c.target - c.position;
  if (glm::length(fwd) < 1e-9f) bad("target", "equals position");
  if (glm::length(glm::cross(fwd, c.up)) < 1e-9f * glm::length(fwd) * glm::length(c.up))
    bad("up", "parallel to the view direction (or zero)");
  return c;
}

std::string camera_to_json(const Camera& c) {
  nlohmann::json j = {{"position", {c.position.x, c.position.y, c.position.z}},
                      {"target", {c.target.x, c.target.y, c.target.z}},
                      {"up", {c.up.x, c.up.y, c.up.z}},
                      {"fov_y_deg", c.fov_y_deg},
                      {"near", c.near},
                      {"far", c.far},
                      {"width", c.width},
                      {"height", c.height}};
  return j.dump();
}

ViewParams make_view(const Camera& c, int guard_px) {
  if (guard_px < 0) throw std::invalid_argument("guard band must not be negative");
  ViewParams v;
  v.view = c.view();
  v.width = c.width;
  v.height = c.height;
  v.guard_px = guard_px;
  v.near = c.near;
  v.far = c.far;
  v.tan_half_fov_y = std::tan(glm::radians(c.fov_y_deg) * 0.5f);
  v.aspect = float(c.width) / float(c.height);
  // Off-axis frustum grown by guard_px pixels on each side.
  float top = c.near * v.tan_half_fov_y;
  float right = top * v.aspect;
  float gx = 2.0f * right * float(guard_px) / float(c.width);
  float gy = 2.0f * top * float(guard_px) / float(c.height);
  v.projection = glm::frustum(-right - gx, right + gx, -top - gy, top + gy, c.near, c.far);
  return v;
}

glm::vec3 ViewParams::view_position(float i, float j, float z) const {
  float ndc_x = (i + 0.5f - float(guard_px)) / float(width) * 2.0f - 1.0f;
  float ndc_y = (j + 0.5f - float(guard_px)) / float(height) * 2.0f - 1.0f;
  return glm::vec3(ndc_x * z * tan_half_fov_y * aspect, ndc_y * z * tan_half_fov_y, -z);
}

}  // namespace ssdf
