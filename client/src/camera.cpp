// Camera JSON, pixel rays and camera paths (see camera.hpp).
#include <client/camera.hpp>
#include <client/client.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

namespace client {

namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& where, const std::string& field, const std::string& why) {
  throw Error(Error::Kind::Usage, where + ": " + field + ": " + why);
}

protocol::Vec3 vec3_field(const json& j, const char* key, const std::string& where, const std::string& prefix) {
  if (!j.contains(key)) bad(where, prefix + key, "missing");
  const json& v = j[key];
  if (!v.is_array() || v.size() != 3) bad(where, prefix + key, "expected [x,y,z]");
  protocol::Vec3 out{};
  for (size_t i = 0; i < 3; ++i) {
    if (!v[i].is_number()) bad(where, prefix + key, "expected numbers");
    out[i] = v[i].get<float>();
    if (!std::isfinite(out[i])) bad(where, prefix + key, "not finite");
  }
  return out;
}

template <class T>
T number_field(const json& j, const char* key, T fallback, const std::string& where, const std::string& prefix) {
  if (!j.contains(key)) return fallback;
  const json& v = j[key];
  if (!v.is_number()) bad(where, prefix + key, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) bad(where, prefix + key, "not finite");
  if constexpr (std::is_integral_v<T>) {
    if (d != std::floor(d)) bad(where, prefix + key, "expected an integer");
    if (d < 1 || d > 16384) bad(where, prefix + key, "must be 1..16384");
  }
  return static_cast<T>(d);
}

glm::vec3 g(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }
protocol::Vec3 p(const glm::vec3& v) { return {v.x, v.y, v.z}; }

protocol::CameraMsg camera_from(const json& jin, const std::string& where, const std::string& prefix) {
  const json& j = jin.contains("camera") && jin["camera"].is_object() ? jin["camera"] : jin;
  if (!j.is_object()) bad(where, prefix.empty() ? "camera" : prefix.substr(0, prefix.size() - 1), "expected an object");
  protocol::CameraMsg c;
  c.position = vec3_field(j, "position", where, prefix);
  c.target = vec3_field(j, "target", where, prefix);
  c.up = j.contains("up") ? vec3_field(j, "up", where, prefix) : protocol::Vec3{0, 1, 0};
  c.fov_y_deg = number_field<float>(j, "fov_y_deg", c.fov_y_deg, where, prefix);
  c.near = number_field<float>(j, "near", c.near, where, prefix);
  c.far = number_field<float>(j, "far", c.far, where, prefix);
  c.width = number_field<int>(j, "width", c.width, where, prefix);
  c.height = number_field<int>(j, "height", c.height, where, prefix);
  if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) bad(where, prefix + "fov_y_deg", "must be in (0, 180)");
  if (!(c.near > 0.0f)) bad(where, prefix + "near", "must be > 0");
  if (!(c.far > c.near)) bad(where, prefix + "far", "must be > near");
  const glm::vec3 fwd = g(c.target) - g(c.position);
  if (glm::length(fwd) < 1e-9f) bad(where, prefix + "target", "equals position");
  if (glm::length(glm::cross(fwd, g(c.up))) < 1e-9f * glm::length(fwd) * glm::length(g(c.up)))
    bad(where, prefix + "up", "parallel to the view direction (or zero)");
  return c;
}

json parse_json(const std::string& text, const std::string& where) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw Error(Error::Kind::Usage, where + ": not valid JSON: " + e.what());
  }
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(Error::Kind::Usage, path.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Camera-to-world rotation of a camera (columns: right, up, back).
glm::quat orientation(const protocol::CameraMsg& c) {
  const glm::vec3 f = glm::normalize(g(c.target) - g(c.position));
  const glm::vec3 s = glm::normalize(glm::cross(f, g(c.up)));
  const glm::vec3 u = glm::cross(s, f);
  return glm::normalize(glm::quat_cast(glm::mat3(s, u, -f)));
}

// A rigid object pose of a path: translation + unit rotation, or (explicit
// frames only) a full matrix.
struct ObjectPose {
  glm::dvec3 translation{0.0};
  glm::dquat rotation{1.0, 0.0, 0.0, 0.0};
  bool has_matrix = false;
  std::array<float, 16> matrix{};
};

std::array<float, 16> matrix_of(const ObjectPose& o) {
  if (o.has_matrix) return o.matrix;
  glm::dmat4 m = glm::mat4_cast(o.rotation);
  m[3] = glm::dvec4(o.translation, 1.0);
  std::array<float, 16> out{};
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) out[size_t(c * 4 + r)] = float(m[c][r]);
  return out;
}

std::map<uint32_t, ObjectPose> objects_from(const json& frame, const std::string& where, const std::string& pre,
                                            bool allow_matrix) {
  std::map<uint32_t, ObjectPose> out;
  if (!frame.contains("objects")) return out;
  const json& list = frame["objects"];
  if (!list.is_array()) bad(where, pre + "objects", "expected an array of {\"id\", \"translation\", \"rotation\"}");
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string op = pre + "objects[" + std::to_string(i) + "].";
    const json& o = list[i];
    if (!o.is_object()) bad(where, op.substr(0, op.size() - 1), "expected an object");
    if (!o.contains("id") || !o["id"].is_number_unsigned() || o["id"].get<uint64_t>() == 0 ||
        o["id"].get<uint64_t>() > 0xffffffffu)
      bad(where, op + "id", "expected an object id >= 1");
    const uint32_t id = o["id"].get<uint32_t>();
    ObjectPose pose;
    if (o.contains("matrix")) {
      if (!allow_matrix) bad(where, op + "matrix", "keyframes interpolate translation + rotation; give those");
      const json& m = o["matrix"];
      if (!m.is_array() || m.size() != 16) bad(where, op + "matrix", "expected 16 numbers (column-major)");
      for (size_t k = 0; k < 16; ++k) {
        if (!m[k].is_number() || !std::isfinite(m[k].get<double>())) bad(where, op + "matrix", "expected finite numbers");
        pose.matrix[k] = m[k].get<float>();
      }
      pose.has_matrix = true;
    } else {
      if (!o.contains("translation")) bad(where, op + "translation", "missing (or give \"matrix\")");
      pose.translation = glm::dvec3(g(vec3_field(o, "translation", where, op)));
      if (o.contains("rotation")) {
        const json& q = o["rotation"];
        if (!q.is_array() || q.size() != 4) bad(where, op + "rotation", "expected a quaternion [w,x,y,z]");
        double v[4];
        for (size_t k = 0; k < 4; ++k) {
          if (!q[k].is_number() || !std::isfinite(q[k].get<double>())) bad(where, op + "rotation", "expected finite numbers");
          v[k] = q[k].get<double>();
        }
        const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
        if (std::abs(len - 1.0) > 1e-3) bad(where, op + "rotation", "must be a unit quaternion (length " + std::to_string(len) + ")");
        pose.rotation = glm::normalize(glm::dquat(v[0], v[1], v[2], v[3]));
      }
    }
    if (!out.emplace(id, pose).second) bad(where, op + "id", "object " + std::to_string(id) + " listed twice");
  }
  return out;
}

}  // namespace

protocol::CameraMsg camera_from_json(const std::string& text, const std::string& where) {
  json j = parse_json(text, where);
  if (!j.is_object()) bad(where, "camera", "expected a JSON object");
  return camera_from(j, where, "camera.");
}

protocol::CameraMsg load_camera(const std::filesystem::path& path) {
  return camera_from_json(read_text(path), path.string());
}

std::string camera_to_json(const protocol::CameraMsg& c) {
  json j = {{"position", {c.position[0], c.position[1], c.position[2]}},
            {"target", {c.target[0], c.target[1], c.target[2]}},
            {"up", {c.up[0], c.up[1], c.up[2]}},
            {"fov_y_deg", c.fov_y_deg},
            {"near", c.near},
            {"far", c.far},
            {"width", c.width},
            {"height", c.height}};
  return j.dump();
}

PixelRay pixel_ray(const protocol::CameraMsg& c, float x, float y) {
  const glm::vec3 f = glm::normalize(g(c.target) - g(c.position));
  const glm::vec3 s = glm::normalize(glm::cross(f, g(c.up)));
  const glm::vec3 u = glm::cross(s, f);
  const float t = std::tan(glm::radians(c.fov_y_deg) * 0.5f);
  const float aspect = float(c.width) / float(c.height);
  const float ndc_x = (x + 0.5f) / float(c.width) * 2.0f - 1.0f;
  const float ndc_y = 1.0f - (y + 0.5f) / float(c.height) * 2.0f;  // row 0 = top
  return {c.position, p(s * (ndc_x * t * aspect) + u * (ndc_y * t) + f)};
}

std::vector<PathFrame> parse_path(const std::string& text, const std::string& where) {
  const json j = parse_json(text, where);
  if (!j.is_object()) bad(where, "path", "expected a JSON object with \"frames\" or \"keyframes\"");
  std::vector<PathFrame> out;
  if (j.contains("frames")) {
    const json& fr = j["frames"];
    if (!fr.is_array() || fr.empty()) bad(where, "frames", "expected a non-empty array");
    for (size_t i = 0; i < fr.size(); ++i) {
      const std::string pre = "frames[" + std::to_string(i) + "]";
      if (!fr[i].is_object() || !fr[i].contains("camera")) bad(where, pre + ".camera", "missing");
      PathFrame pf;
      pf.camera = camera_from(fr[i]["camera"], where, pre + ".camera.");
      if (fr[i].contains("time")) {
        pf.time = number_field<double>(fr[i], "time", 0.0, where, pre + ".");
        pf.has_time = true;
      }
      for (const auto& [id, pose] : objects_from(fr[i], where, pre + ".", true)) pf.objects[id] = matrix_of(pose);
      out.push_back(pf);
    }
    return out;
  }
  if (!j.contains("keyframes")) bad(where, "path", "expected \"frames\" or \"keyframes\"");
  if (!j.contains("fps")) bad(where, "fps", "missing (keyframes need a frame rate)");
  const double fps = number_field<double>(j, "fps", 0.0, where, "");
  if (!(fps > 0.0 && fps <= 1000.0)) bad(where, "fps", "must be in (0, 1000]");
  const json& kf = j["keyframes"];
  if (!kf.is_array() || kf.empty()) bad(where, "keyframes", "expected a non-empty array");
  std::vector<double> t;
  std::vector<protocol::CameraMsg> cam;
  std::vector<std::map<uint32_t, ObjectPose>> poses;
  for (size_t i = 0; i < kf.size(); ++i) {
    const std::string pre = "keyframes[" + std::to_string(i) + "]";
    if (!kf[i].is_object()) bad(where, pre, "expected an object");
    if (!kf[i].contains("t")) bad(where, pre + ".t", "missing");
    if (!kf[i].contains("camera")) bad(where, pre + ".camera", "missing");
    const double ti = number_field<double>(kf[i], "t", 0.0, where, pre + ".");
    if (!t.empty() && !(ti > t.back())) bad(where, pre + ".t", "must increase (previous is " + std::to_string(t.back()) + ")");
    t.push_back(ti);
    cam.push_back(camera_from(kf[i]["camera"], where, pre + ".camera."));
    poses.push_back(objects_from(kf[i], where, pre + ".", false));
    for (const auto& [id, pose] : poses.front())
      if (!poses.back().count(id))
        bad(where, pre + ".objects", "object " + std::to_string(id) + " is in keyframes[0] but not here");
    if (poses.back().size() != poses.front().size())
      bad(where, pre + ".objects", "lists an object keyframes[0] does not (every keyframe lists the same objects)");
  }
  // Object poses at sample s of keyframe interval [i, i + 1].
  auto objects_at = [&](size_t i, size_t i1, double s) {
    std::map<uint32_t, std::array<float, 16>> m;
    for (const auto& [id, a] : poses[i]) {
      const ObjectPose& b = poses[i1].at(id);
      glm::dquat qb = b.rotation;
      if (glm::dot(a.rotation, qb) < 0.0) qb = -qb;  // shortest arc
      ObjectPose x;
      x.translation = a.translation + (b.translation - a.translation) * s;
      x.rotation = glm::normalize(glm::slerp(a.rotation, qb, s));
      m[id] = matrix_of(x);
    }
    return m;
  };
  const size_t n = t.size();
  const double span = t.back() - t.front();
  const long frames = long(std::floor(span * fps + 1e-9)) + 1;
  if (frames > 1000000) bad(where, "fps", "path has more than 10^6 frames");
  auto pos = [&](size_t i) { return glm::dvec3(g(cam[i].position)); };
  auto tangent = [&](size_t i) -> glm::dvec3 {
    if (n == 1) return glm::dvec3(0.0);
    if (i == 0) return (pos(1) - pos(0)) / (t[1] - t[0]);
    if (i == n - 1) return (pos(n - 1) - pos(n - 2)) / (t[n - 1] - t[n - 2]);
    return (pos(i + 1) - pos(i - 1)) / (t[i + 1] - t[i - 1]);
  };
  for (long k = 0; k < frames; ++k) {
    const double tk = std::min(t.front() + double(k) / fps, t.back());
    size_t i = 0;
    while (i + 2 < n && tk > t[i + 1]) ++i;
    PathFrame pf;
    pf.time = tk;
    pf.has_time = true;
    if (n == 1) {
      pf.camera = cam[0];
      pf.objects = objects_at(0, 0, 0.0);
      out.push_back(pf);
      continue;
    }
    const double h = t[i + 1] - t[i];
    const double s = (tk - t[i]) / h;
    pf.objects = objects_at(i, i + 1, s);
    // Cubic Hermite basis with time-scaled tangents.
    const double s2 = s * s, s3 = s2 * s;
    const glm::dvec3 P = (2 * s3 - 3 * s2 + 1) * pos(i) + (s3 - 2 * s2 + s) * h * tangent(i) +
                         (-2 * s3 + 3 * s2) * pos(i + 1) + (s3 - s2) * h * tangent(i + 1);
    glm::quat qa = orientation(cam[i]), qb = orientation(cam[i + 1]);
    if (glm::dot(qa, qb) < 0.0f) qb = -qb;  // shortest arc
    const glm::quat q = glm::normalize(glm::slerp(qa, qb, float(s)));
    const auto lerp = [&](float a, float b) { return float(a + (b - a) * s); };
    const float da = glm::length(g(cam[i].target) - g(cam[i].position));
    const float db = glm::length(g(cam[i + 1].target) - g(cam[i + 1].position));
    const glm::vec3 fwd = q * glm::vec3(0, 0, -1), up = q * glm::vec3(0, 1, 0);
    protocol::CameraMsg c = cam[0];
    c.position = p(glm::vec3(P));
    c.target = p(glm::vec3(P) + fwd * lerp(da, db));
    c.up = p(up);
    c.fov_y_deg = lerp(cam[i].fov_y_deg, cam[i + 1].fov_y_deg);
    c.near = lerp(cam[i].near, cam[i + 1].near);
    c.far = lerp(cam[i].far, cam[i + 1].far);
    pf.camera = c;
    out.push_back(pf);
  }
  return out;
}

std::vector<PathFrame> load_path(const std::filesystem::path& path) {
  return parse_path(read_text(path), path.string());
}

}  // namespace client
