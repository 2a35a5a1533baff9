// Findings -> BCF topics: viewpoints where the witness segment is visible,
// snapshots rendered by the server with the segment drawn (client/bcf.hpp).
#include <client/bcf.hpp>

#include <vgr/format/png.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <map>
#include <sstream>

namespace client {

namespace {

glm::vec3 g(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }
protocol::Vec3 p3(const glm::vec3& v) { return {v.x, v.y, v.z}; }

std::string iso_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string mm(float metres) {
  std::ostringstream s;
  s.precision(4);
  s << metres * 1000.0f << " mm";
  return s.str();
}

float diagonal(const protocol::SceneInfo& si, uint32_t id) {
  for (const auto& o : si.objects)
    if (o.id == id) return glm::length(g(o.bounds_max) - g(o.bounds_min));
  return 1.0f;
}

protocol::Vec3 center_of(const protocol::SceneInfo& si, uint32_t id) {
  for (const auto& o : si.objects)
    if (o.id == id) return p3(0.5f * (g(o.bounds_max) + g(o.bounds_min)));
  return {0, 0, 0};
}

protocol::CameraMsg camera_at(const glm::vec3& target, const glm::vec3& dir, float dist, int w, int h, float fov,
                              float scene_diag) {
  protocol::CameraMsg c;
  c.position = p3(target - dir * dist);
  c.target = p3(target);
  c.up = std::abs(dir.y) > 0.95f ? protocol::Vec3{0, 0, -1} : protocol::Vec3{0, 1, 0};
  c.fov_y_deg = fov;
  c.near = std::max(1e-4f, dist * 1e-3f);
  c.far = dist + 2.0f * scene_diag + 1.0f;
  c.width = w;
  c.height = h;
  return c;
}

// Pixel of a world point in a camera (row 0 = top); false behind the eye.
bool project(const protocol::CameraMsg& c, const glm::vec3& p, float& x, float& y) {
  const glm::mat4 view = glm::lookAt(g(c.position), g(c.target), g(c.up));
  const glm::mat4 proj = glm::perspective(glm::radians(c.fov_y_deg), float(c.width) / float(c.height), c.near, c.far);
  const glm::vec4 q = proj * view * glm::vec4(p, 1.0f);
  if (q.w <= 0.0f) return false;
  x = (q.x / q.w * 0.5f + 0.5f) * float(c.width);
  y = (1.0f - (q.y / q.w * 0.5f + 0.5f)) * float(c.height);
  return true;
}

// Candidate view directions around the witness segment: perpendicular to
// it, looking down first (how reviewers like to see a gap), then round.
std::vector<glm::vec3> candidate_directions(const Finding& f, const protocol::SceneInfo& si) {
  glm::vec3 s = g(f.witness_b) - g(f.witness_a);
  if (glm::length(s) < 1e-7f) s = g(center_of(si, f.b)) - g(center_of(si, f.a));
  if (glm::length(s) < 1e-7f) s = {1, 0, 0};
  s = glm::normalize(s);
  const glm::vec3 ref = std::abs(s.y) < 0.9f ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
  const glm::vec3 u = glm::normalize(glm::cross(s, ref)), v = glm::cross(s, u);
  std::vector<glm::vec3> dirs;
  for (int k = 0; k < 8; ++k) {
    const float a = float(k) * 0.7853982f;
    // Tilted 30 degrees out of the perpendicular plane so faces are not seen edge-on.
    dirs.push_back(glm::normalize(std::cos(a) * u + std::sin(a) * v + 0.35f * s));
  }
  std::stable_sort(dirs.begin(), dirs.end(), [](const glm::vec3& l, const glm::vec3& r) {
    return std::abs(l.y + 0.5f) < std::abs(r.y + 0.5f);  // about 30 degrees down first
  });
  return dirs;
}

void draw_disc(std::vector<uint8_t>& rgba, int w, int h, float cx, float cy, float r, const uint8_t col[4]) {
  for (int y = int(cy - r) - 1; y <= int(cy + r) + 1; ++y)
    for (int x = int(cx - r) - 1; x <= int(cx + r) + 1; ++x) {
      if (x < 0 || y < 0 || x >= w || y >= h) continue;
      const float dx = float(x) + 0.5f - cx, dy = float(y) + 0.5f - cy;
      if (dx * dx + dy * dy > r * r) continue;
      std::copy(col, col + 4, &rgba[(size_t(y) * size_t(w) + size_t(x)) * 4]);
    }
}

// The witness segment as a dark-outlined white line with end dots (only the
// image rows, not the legend below them).
void draw_segment(std::vector<uint8_t>& rgba, int w, int image_h, float x0, float y0, float x1, float y1) {
  const uint8_t dark[4] = {20, 20, 20, 255}, light[4] = {255, 255, 255, 255}, dot[4] = {255, 0, 220, 255};
  const float len = std::max(1.0f, std::hypot(x1 - x0, y1 - y0));
  for (const auto& [col, r] : {std::pair{dark, 2.5f}, std::pair{light, 1.2f}})
    for (float t = 0.0f; t <= 1.0f; t += 0.5f / len) draw_disc(rgba, w, image_h, x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, r, col);
  draw_disc(rgba, w, image_h, x0, y0, 4.0f, dark);
  draw_disc(rgba, w, image_h, x0, y0, 3.0f, dot);
  draw_disc(rgba, w, image_h, x1, y1, 4.0f, dark);
  draw_disc(rgba, w, image_h, x1, y1, 3.0f, dot);
}

struct TopicSource {
  std::string key;                 // GUID seed: the objects' names
  std::vector<size_t> findings;    // into Findings::findings, closest first
  std::string name;                // group name, or "a - b"
};

}  // namespace

std::vector<BcfTopic> export_bcf(Client& client, const protocol::SceneInfo& si, const Findings& fs,
                                 const std::filesystem::path& file, const BcfExportOptions& o, const CallOptions& call) {
  const float scene_diag = glm::length(g(si.bounds_max) - g(si.bounds_min));
  std::vector<TopicSource> sources;
  auto pair_key = [&](const Finding& f) {
    return f.name_a < f.name_b ? f.name_a + "|" + f.name_b : f.name_b + "|" + f.name_a;
  };
  if (o.per_pair) {
    for (size_t i = 0; i < fs.findings.size(); ++i)
      sources.push_back({"pair:" + pair_key(fs.findings[i]), {i}, fs.findings[i].name_a + " - " + fs.findings[i].name_b});
  } else {
    for (const FindingGroup& gr : fs.groups) {
      std::string key = "group:";
      std::vector<std::string> names;
      for (size_t i : gr.findings) names.push_back(pair_key(fs.findings[i]));
      std::sort(names.begin(), names.end());
      for (const auto& n : names) key += n + ";";
      sources.push_back({key, gr.findings, gr.name});
    }
    for (size_t i = 0; i < fs.findings.size(); ++i)  // resolved ones are in no group
      if (fs.findings[i].group < 0)
        sources.push_back({"pair:" + pair_key(fs.findings[i]), {i}, fs.findings[i].name_a + " - " + fs.findings[i].name_b});
  }

  if (sources.size() > o.max_topics) sources.resize(o.max_topics);  // groups come closest first
  std::vector<BcfTopic> topics;
  for (const TopicSource& src : sources) {
    const Finding& rep = fs.findings[src.findings.front()];
    BcfTopic t;
    t.guid = guid_from(src.key);
    t.viewpoint_guid = guid_from("viewpoint:" + src.key);
    bool any_new = false, all_resolved = true;
    std::map<std::string, int> kinds;
    std::ostringstream desc;
    std::map<uint32_t, std::pair<std::string, std::string>> objects;  // id -> (name, source id)
    for (size_t i : src.findings) {
      const Finding& f = fs.findings[i];
      any_new = any_new || f.status == "new";
      all_resolved = all_resolved && f.status == "resolved";
      ++kinds[f.kind];
      objects[f.a] = {f.name_a, f.source_a};
      objects[f.b] = {f.name_b, f.source_b};
      desc << f.name_a << (f.source_a.empty() ? "" : " (" + f.source_a + ")") << " - " << f.name_b
           << (f.source_b.empty() ? "" : " (" + f.source_b + ")") << ": " << mm(f.distance_m) << " (" << f.kind << ", " << f.status
           << "), witness points [" << f.witness_a[0] << ", " << f.witness_a[1] << ", " << f.witness_a[2] << "] and ["
           << f.witness_b[0] << ", " << f.witness_b[1] << ", " << f.witness_b[2] << "] (scene frame, +Y up)\n";
      t.lines.push_back({f.witness_a, f.witness_b});
    }
    t.status = all_resolved ? "Closed" : (any_new ? "Open" : "Active");
    t.title = src.name + ": " + mm(rep.distance_m) +
              (src.findings.size() > 1 ? " (" + std::to_string(src.findings.size()) + " pairs)" : " (" + rep.kind + ")");
    t.description = "Clearance " + mm(fs.threshold_m) + ". " + desc.str();
    t.labels.push_back("clearance");
    for (const auto& [k, n] : kinds) t.labels.push_back(k);
    // Components by IfcGuid where the model came from IFC (the GlobalId the
    // importer kept), so a tracker selects the element in the source model.
    const bool ifc = si.source_format.rfind("IFC", 0) == 0;
    for (const auto& [id, ns] : objects) t.components.push_back({ifc ? ns.second : std::string(), ns.first});

    // The view: the representative finding's midpoint, from a direction
    // where the server's image sees the witness (its nearest object there is
    // the other one of the pair).
    const glm::vec3 target = 0.5f * (g(rep.witness_a) + g(rep.witness_b));
    const float dist = std::clamp(0.6f * std::min(diagonal(si, rep.a), diagonal(si, rep.b)),
                                  std::max(0.1f, 30.0f * rep.distance_m), std::max(0.2f, scene_diag));
    const float radius = std::max({2.0f * fs.threshold_m, 2.0f * rep.distance_m, 0.005f});
    const std::vector<glm::vec3> dirs = candidate_directions(rep, si);
    glm::vec3 chosen = dirs.front();
    if (rep.status != "resolved") {
      for (const glm::vec3& d : dirs) {
        protocol::RenderRequest probe;
        probe.camera = camera_at(target, d, dist, 64, 48, o.fov_y_deg, scene_diag);
        probe.kernel = "grid";
        probe.radius_m = radius;
        probe.outputs = protocol::kOutDistance | protocol::kOutNearestId;
        const RenderOutput out = client.render(probe, call);
        float px = 0, py = 0;
        if (!project(probe.camera, g(rep.witness_a), px, py)) continue;
        const float footprint = 2.0f * dist * std::tan(glm::radians(o.fov_y_deg) / 2.0f) / 48.0f;
        bool seen = false;
        for (int y = int(py) - 2; y <= int(py) + 2 && !seen; ++y)
          for (int x = int(px) - 2; x <= int(px) + 2 && !seen; ++x) {
            if (x < 0 || y < 0 || x >= 64 || y >= 48) continue;
            const float dpx = out.distance.at(x, y);
            const uint32_t n = out.nearest_id.at(x, y);
            seen = (n == rep.a || n == rep.b) && dpx <= rep.distance_m + 3.0f * footprint;
          }
        if (seen) {
          chosen = d;
          break;
        }
      }
    }
    const protocol::CameraMsg cam =
        camera_at(target, chosen, dist, o.snapshot_width, o.snapshot_height, o.fov_y_deg, scene_diag);
    t.camera = {cam.position, p3(chosen), cam.up, o.fov_y_deg, float(o.snapshot_width) / float(o.snapshot_height)};

    if (rep.status != "resolved") {
      protocol::RenderRequest snap;
      snap.camera = cam;
      snap.kernel = o.kernel;
      snap.radius_m = radius;
      snap.outputs = protocol::kOutColor;
      const RenderOutput out = client.render(snap, call);
      int w = 0, h = 0;
      std::vector<uint8_t> rgba = vgr::decode_png(out.color.bytes, w, h);
      for (const auto& [a, b] : t.lines) {
        float x0, y0, x1, y1;
        if (project(cam, g(a), x0, y0) && project(cam, g(b), x1, y1))
          draw_segment(rgba, w, std::min(h, cam.height), x0, y0, x1, y1);
      }
      t.snapshot_png = vgr::encode_png(rgba, w, h);
    }
    topics.push_back(std::move(t));
  }
  write_bcf(file, topics, o.version, o.creation_date.empty() ? iso_now() : o.creation_date);
  return topics;
}

}  // namespace client
