// ssdf-client: the command-line client of ssdfd (docs/architecture.md §9).
//   ssdf-client [--server HOST:PORT|unix:PATH] [--token-file F] info|render|point|flythrough ...
// Exit codes: 0 success, 2 bad usage, 1 failed job with a one-line reason on
// stderr naming what failed ("cannot connect to 127.0.0.1:7450: connection
// refused", "path.json: keyframes[1].t: must increase ...").
#include <client/camera.hpp>
#include <client/client.hpp>
#include <client/outputs.hpp>
#include <client/viewer.hpp>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>

#include <unistd.h>

namespace fs = std::filesystem;
using client::Error;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Bad usage found after parsing (exit 2).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct RenderOptions {
  std::string camera_path, kernel = "grid", abuffer = "auto", out = "out";
  int samples = 128, frames = 1, guard = 0, width = 0, height = 0;
  float radius = 1.0f, threshold_mm = 0.0f, cone_deg = 0.0f;
  std::vector<uint32_t> query, environment;
  bool progressive = false, no_clearance = false, no_subpixel = false;
  uint32_t deadline_ms = 0;
};

void add_render_options(CLI::App* app, RenderOptions& o, bool with_camera) {
  if (with_camera)
    app->add_option("--camera", o.camera_path,
                    "Camera JSON (docs/architecture.md §2); default: SCENE/cameras/default.json of the server's scene when that "
                    "folder is readable here (the protocol carries no default camera)");
  app->add_option("--kernel", o.kernel,
                  "random | halton | exact-image | grid | directed | xray | xray-back | groundtruth (Embree)")
      ->capture_default_str()
      ->check(CLI::IsMember({"random", "halton", "exact-image", "grid", "directed", "xray", "xray-back", "groundtruth"}));
  app->add_option("--samples", o.samples, "Samples per pixel per frame")->check(CLI::Range(1, 4096))->capture_default_str();
  app->add_option("--radius", o.radius, "Domain radius D in metres: distances >= D are clear")
      ->check(CLI::Range(1e-4f, 1e4f))->capture_default_str();
  app->add_option("--abuffer", o.abuffer, "A-buffer mode: auto (the server's choice for its driver) | stencil | list | two-pass")
      ->check(CLI::IsMember({"auto", "stencil", "list", "two-pass"}))->capture_default_str();
  app->add_option("--frames", o.frames, "Refinement frames (min-combined)")->check(CLI::Range(1, 64))->capture_default_str();
  app->add_option("--out", o.out, "Output directory")->capture_default_str();
  app->add_option("--guard-band", o.guard, "Extra pixels captured around the view")->check(CLI::Range(0, 256))->capture_default_str();
  app->add_option("--threshold", o.threshold_mm,
                  "Safety threshold in mm: pixels below it are painted and counted; also writes the clearance report")
      ->check(CLI::Range(0.0f, 1e7f));
  app->add_option("--query", o.query, "Query set: only these visible objects get distances");
  app->add_option("--environment", o.environment, "Environment set: distances only to these objects");
  app->add_option("--cone", o.cone_deg, "directed: cone half-angle in degrees (0 = along the normal)")->check(CLI::Range(0.0f, 89.0f));
  app->add_option("--width", o.width, "Override the camera's width")->check(CLI::Range(1, 8192));
  app->add_option("--height", o.height, "Override the camera's height")->check(CLI::Range(1, 8192));
  app->add_flag("--progressive", o.progressive, "Accept an incomplete frame (flagged in stats.json) instead of waiting");
  app->add_option("--deadline-ms", o.deadline_ms, "The render must start within this many ms (0 = no deadline)");
  app->add_flag("--no-clearance", o.no_clearance, "Skip the clearance report even with --threshold");
  app->add_flag("--no-subpixel", o.no_subpixel,
                "exact-image / grid: no sub-pixel surface refinement (pure A-buffer sample distances, as ssdf-render)");
}

protocol::RenderRequest make_request(const RenderOptions& o, protocol::CameraMsg camera) {
  if (o.width) camera.width = o.width;
  if (o.height) camera.height = o.height;
  protocol::RenderRequest r;
  r.camera = camera;
  r.kernel = o.kernel;
  r.samples = o.samples;
  r.radius_m = o.radius;
  r.query_set = o.query;
  r.environment_set = o.environment;
  r.abuffer = o.abuffer == "auto" ? "" : o.abuffer;  // "": the server's choice for its driver
  r.frames = o.frames;
  r.guard_px = o.guard;
  r.threshold_m = o.threshold_mm * 1e-3f;
  r.directed_cone = o.cone_deg > 0.0f;
  if (o.cone_deg > 0.0f) r.cone_half_angle_deg = o.cone_deg;
  r.progressive = o.progressive;
  r.deadline_ms = o.deadline_ms;
  r.subpixel = !o.no_subpixel;
  return r;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw Error(Error::Kind::Usage, p.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

protocol::CameraMsg resolve_camera(const RenderOptions& o, const protocol::SceneInfo& info) {
  if (!o.camera_path.empty()) return client::load_camera(o.camera_path);
  const fs::path local = fs::path(info.scene_dir) / "cameras" / "default.json";
  if (!info.scene_dir.empty() && fs::is_regular_file(local)) return client::load_camera(local);
  throw UsageError("--camera is required: the protocol carries no default camera and the server's scene folder (" +
                   info.scene_dir + ") is not readable here");
}

struct FrameSummary {  // one row of frames.csv, from stats.json
  long frame = 0;
  double ms = 0;
  double min_m = std::numeric_limits<double>::infinity();
  uint32_t a = 0, b = 0;
  uint64_t under = 0;
  bool complete = true;
};

FrameSummary summarise(long frame, double ms, const std::string& stats_json) {
  FrameSummary s;
  s.frame = frame;
  s.ms = ms;
  const auto j = nlohmann::json::parse(stats_json, nullptr, false);
  if (j.is_discarded()) return s;
  if (j.contains("min_distance") && j["min_distance"].is_object()) {
    s.min_m = j["min_distance"].value("m", s.min_m);
    if (j["min_distance"].contains("objects") && j["min_distance"]["objects"].size() == 2) {
      s.a = j["min_distance"]["objects"][0].get<uint32_t>();
      s.b = j["min_distance"]["objects"][1].get<uint32_t>();
    }
  }
  s.under = j.value("pixels_under_threshold", uint64_t(0));
  s.complete = j.value("complete", true);
  return s;
}

std::string csv_row(const FrameSummary& s) {
  char buf[256];
  char min[32] = "inf";
  if (std::isfinite(s.min_m)) std::snprintf(min, sizeof min, "%.9g", s.min_m);
  std::snprintf(buf, sizeof buf, "%ld,%.3f,%s,%u,%u,%llu,%s\n", s.frame, s.ms, min, s.a, s.b,
                static_cast<unsigned long long>(s.under), s.complete ? "true" : "false");
  return buf;
}
constexpr const char* kFramesCsvHeader = "frame,ms,min_distance_m,object_a,object_b,pixels_under_threshold,complete\n";

std::string name_of(const protocol::SceneInfo& info, uint32_t id) {
  for (const auto& o : info.objects)
    if (o.id == id) return o.name;
  return id ? "#" + std::to_string(id) : "none";
}

// Progress bar with ETA on stderr ("\r" redraw on a terminal, a line every
// 10% otherwise).
class Progress {
 public:
  Progress(long total, bool quiet) : total_(total), quiet_(quiet), tty_(::isatty(2)), t0_(Clock::now()) {}
  void update(long done, long rendered) {
    if (quiet_ || total_ <= 0) return;
    const double el = ms_since(t0_) / 1000.0;
    const double eta = rendered > 0 ? el / double(rendered) * double(total_ - done) : 0.0;
    const int width = 30, fill = int(double(width) * double(done) / double(total_));
    const int pct = int(100.0 * double(done) / double(total_));
    if (!tty_ && pct / 10 == last_decile_ && done != total_) return;
    last_decile_ = pct / 10;
    std::fprintf(stderr, "%sflythrough [%s%s] %ld/%ld %3d%% elapsed %.1fs ETA %.1fs%s", tty_ ? "\r" : "",
                 std::string(size_t(fill), '#').c_str(), std::string(size_t(width - fill), '.').c_str(), done, total_,
                 pct, el, eta, tty_ ? "" : "\n");
    if (tty_ && done == total_) std::fprintf(stderr, "\n");
  }

 private:
  long total_;
  bool quiet_, tty_;
  Clock::time_point t0_;
  int last_decile_ = -1;
};

void write_text_atomic(const fs::path& p, const std::string& text) {
  const fs::path tmp = p.string() + ".part";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw Error(Error::Kind::Io, tmp.string() + ": cannot create");
    f << text;
    if (!f) throw Error(Error::Kind::Io, tmp.string() + ": write failed");
  }
  fs::rename(tmp, p);
}

// [x,y,z] triples from a file: JSON ([[x,y,z],...] or {"points":[...]}) or
// text lines "x y z" / "x,y,z" (# comments).
std::vector<protocol::Vec3> read_points(const fs::path& path) {
  const std::string text = read_text(path);
  std::vector<protocol::Vec3> pts;
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && (text[first] == '[' || text[first] == '{')) {
    auto j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded()) throw Error(Error::Kind::Usage, path.string() + ": not valid JSON");
    if (j.is_object()) j = j.value("points", nlohmann::json());
    if (!j.is_array()) throw Error(Error::Kind::Usage, path.string() + ": expected [[x,y,z],...] or {\"points\":[...]}");
    for (size_t i = 0; i < j.size(); ++i) {
      const auto& v = j[i];
      if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number())
        throw Error(Error::Kind::Usage, path.string() + ": points[" + std::to_string(i) + "]: expected [x,y,z]");
      pts.push_back({v[0].get<float>(), v[1].get<float>(), v[2].get<float>()});
    }
    return pts;
  }
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream ls(line);
    protocol::Vec3 p{};
    std::string extra;
    if (!(ls >> p[0])) continue;  // blank line
    if (!(ls >> p[1] >> p[2]) || (ls >> extra))
      throw Error(Error::Kind::Usage, path.string() + ":" + std::to_string(n) + ": expected three numbers x y z");
    pts.push_back(p);
  }
  return pts;
}

// "A,B,C" -> three finite numbers (flag named in errors).
protocol::Vec3 parse_triple(const std::string& flag, const std::string& s) {
  protocol::Vec3 p{};
  std::string t = s;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream ls(t);
  std::string extra;
  if (!(ls >> p[0] >> p[1] >> p[2]) || (ls >> extra)) throw UsageError(flag + " " + s + ": expected X,Y,Z");
  for (float v : p)
    if (!std::isfinite(v)) throw UsageError(flag + " " + s + ": not finite");
  return p;
}

// `move`: the object's new object->world matrix. A translation / rotation is
// applied to the object's rest pose in world space, the rotation about the
// centre of its rest bounds (what a reviewer nudging a car body expects);
// --matrix gives the absolute matrix.
std::array<float, 16> move_matrix(const protocol::ObjectEntry& o, const protocol::Vec3& translate,
                                  const protocol::Vec3& rotate_deg, const std::vector<float>& absolute) {
  std::array<float, 16> out{};
  if (!absolute.empty()) {
    if (absolute.size() != 16) throw UsageError("--matrix: expected 16 numbers (column-major), got " + std::to_string(absolute.size()));
    std::copy(absolute.begin(), absolute.end(), out.begin());
    return out;
  }
  const glm::vec3 c = (glm::vec3(o.bounds_min[0], o.bounds_min[1], o.bounds_min[2]) +
                       glm::vec3(o.bounds_max[0], o.bounds_max[1], o.bounds_max[2])) * 0.5f;
  const glm::vec3 t(translate[0], translate[1], translate[2]);
  glm::mat4 r(1.0f);  // R = Rz * Ry * Rx: X first
  r = glm::rotate(r, glm::radians(rotate_deg[2]), glm::vec3(0, 0, 1));
  r = glm::rotate(r, glm::radians(rotate_deg[1]), glm::vec3(0, 1, 0));
  r = glm::rotate(r, glm::radians(rotate_deg[0]), glm::vec3(1, 0, 0));
  const glm::mat4 rest = glm::make_mat4(o.transform.data());
  const glm::mat4 m = glm::translate(glm::mat4(1.0f), c + t) * r * glm::translate(glm::mat4(1.0f), -c) * rest;
  const float* v = glm::value_ptr(m);
  std::copy(v, v + 16, out.begin());
  return out;
}

const protocol::ObjectEntry& object_of(const protocol::SceneInfo& si, uint32_t id, const std::string& what) {
  for (const auto& o : si.objects)
    if (o.id == id) return o;
  throw UsageError(what + ": object " + std::to_string(id) + " is not in the scene (see ssdf-client info)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ssdf-client — talk to an ssdfd server: scene info, distance images, point queries, fly-throughs"};
  app.require_subcommand(1);
  std::string server = "127.0.0.1:7450", token_file;
  int timeout_s = 600;
  bool quiet = false;
  app.add_option("--server", server, "HOST:PORT or unix:PATH")->capture_default_str();
  app.add_option("--token-file", token_file, "File holding the server's auth token");
  app.add_option("--timeout", timeout_s, "Seconds to wait for each answer")->check(CLI::Range(1, 86400))->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "No progress on stderr");

  CLI::App* info_cmd = app.add_subcommand("info", "Scene info as JSON (objects, chunks, triangles, bounds) + server limits");

  RenderOptions ro;
  CLI::App* render_cmd = app.add_subcommand("render", "One distance image: the same options and files as ssdf-render");
  add_render_options(render_cmd, ro, true);

  std::vector<std::string> at;
  std::string points_file, point_format = "csv", point_out;
  float max_distance = std::numeric_limits<float>::infinity();
  uint32_t exclude = 0;
  std::vector<uint32_t> point_env;
  CLI::App* point_cmd = app.add_subcommand("point", "Distances from world points to the scene (Embree, exact)");
  point_cmd->add_option("--at", at, "A point X,Y,Z (repeatable)");
  point_cmd->add_option("--file", points_file, "Points file: lines 'x y z' (or x,y,z) or JSON [[x,y,z],...]");
  point_cmd->add_option("--format", point_format, "csv | json")->check(CLI::IsMember({"csv", "json"}))->capture_default_str();
  point_cmd->add_option("--out", point_out, "Write here instead of stdout");
  point_cmd->add_option("--max-distance", max_distance, "Ignore surfaces farther than this (metres)");
  point_cmd->add_option("--exclude", exclude, "Ignore this object id");
  point_cmd->add_option("--environment", point_env, "Only these object ids");

  RenderOptions fo;
  std::string path_file;
  bool resume = false;
  CLI::App* fly_cmd = app.add_subcommand("flythrough", "Render a camera path: DIR/frame_NNNNN/ + DIR/frames.csv");
  fly_cmd->add_option("--path", path_file, "Path JSON: {\"frames\":[...]} or {\"fps\":F,\"keyframes\":[...]}")->required();
  add_render_options(fly_cmd, fo, false);
  fly_cmd->add_flag("--resume", resume, "Skip frames already complete on disk");

  RenderOptions mo;
  uint32_t move_object = 0;
  std::string move_translate = "0,0,0", move_rotate = "0,0,0";
  std::vector<float> move_matrix_values;
  bool move_reset = false;
  double move_time = std::numeric_limits<double>::quiet_NaN();
  CLI::App* move_cmd = app.add_subcommand(
      "move", "Move one object (in this session only; other clients never see it) and render: the files of `render`");
  move_cmd->add_option("--object", move_object, "Object id (ssdf-client info)")->required()->check(CLI::Range(1u, 0xffffffffu));
  move_cmd->add_option("--translate", move_translate, "World-space offset X,Y,Z in metres from the rest pose")->capture_default_str();
  move_cmd->add_option("--rotate-deg", move_rotate,
                       "Rotation RX,RY,RZ in degrees (world axes, X first) about the centre of the object's rest bounds")
      ->capture_default_str();
  move_cmd->add_option("--matrix", move_matrix_values, "Absolute object->world matrix: 16 numbers, column-major")
      ->expected(16)->delimiter(',');
  move_cmd->add_flag("--reset", move_reset, "Back to the scene's own pose (rest transform or motion)");
  move_cmd->add_option("--time", move_time, "Also set the animation time (seconds)");
  add_render_options(move_cmd, mo, true);

  RenderOptions ao;
  double anim_from = 0.0, anim_to = 0.0, anim_fps = 10.0;
  bool anim_resume = false;
  CLI::App* anim_cmd = app.add_subcommand(
      "animate", "Render the scene's animation (moving and deforming objects) from a fixed camera over a time range: "
                 "DIR/frame_NNNNN/ + DIR/frames.csv, like flythrough");
  anim_cmd->add_option("--from", anim_from, "First time, seconds")->capture_default_str();
  anim_cmd->add_option("--to", anim_to, "Last time, seconds")->required();
  anim_cmd->add_option("--fps", anim_fps, "Frames per second of animation time")->check(CLI::Range(1e-3, 1000.0))->capture_default_str();
  anim_cmd->add_flag("--resume", anim_resume, "Skip frames already complete on disk");
  add_render_options(anim_cmd, ao, true);

  RenderOptions vo;
  client::ViewerOptions view_opt;
  CLI::App* view_cmd = app.add_subcommand(
      "viewer", "Interactive window: WASD/QE + mouse drag fly, K kernel, [ ] samples, R/F radius, T/G threshold, P "
                "screenshot, Esc quit; the title shows distance + nearest object under the cursor");
  add_render_options(view_cmd, vo, true);
  view_cmd->add_option("--show-frames", view_opt.frames, "Scripted: quit after this many images were shown (0 = interactive)")
      ->check(CLI::Range(0, 100000));
  view_cmd->add_option("--screenshot", view_opt.screenshot, "Scripted: write the last frame to this PNG before quitting");
  view_cmd->add_option("--refine-rounds", view_opt.refine_rounds, "Refinement requests while the camera rests")
      ->check(CLI::Range(0, 64))->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  const char* what = "ssdf-client";
  try {
    client::ConnectOptions co;
    co.address = server;
    if (!token_file.empty()) co.token = client::read_token_file(token_file);
    // Validate local inputs before connecting.
    std::vector<client::PathFrame> path;
    if (fly_cmd->parsed()) path = client::load_path(path_file);
    if (anim_cmd->parsed() && !(std::isfinite(anim_from) && std::isfinite(anim_to) && anim_to >= anim_from))
      throw UsageError("animate: need finite --from <= --to");
    if (anim_cmd->parsed() && (anim_to - anim_from) * anim_fps > 1e6) throw UsageError("animate: more than 10^6 frames");
    protocol::Vec3 move_t{}, move_r{};
    if (move_cmd->parsed()) {
      move_t = parse_triple("--translate", move_translate);
      move_r = parse_triple("--rotate-deg", move_rotate);
      const bool relative = move_t != protocol::Vec3{} || move_r != protocol::Vec3{};
      if (int(move_reset) + int(!move_matrix_values.empty()) + int(relative) > 1)
        throw UsageError("move: give one of --translate/--rotate-deg, --matrix, --reset");
      if (!move_cmd->get_option("--time")->empty() && !std::isfinite(move_time)) throw UsageError("move: --time must be finite");
    }
    std::vector<protocol::Vec3> points;
    if (point_cmd->parsed()) {
      for (const auto& s : at) points.push_back(parse_triple("--at", s));
      if (!points_file.empty()) {
        auto more = read_points(points_file);
        points.insert(points.end(), more.begin(), more.end());
      }
      if (points.empty()) throw UsageError("point: give --at X,Y,Z or --file F");
    }

    client::Client c = client::Client::connect(co);
    client::CallOptions call;
    call.timeout_ms = timeout_s * 1000;

    if (info_cmd->parsed()) {
      what = "info";
      const protocol::SceneInfo si = c.scene_info(call);
      auto v3 = [](const protocol::Vec3& v) { return nlohmann::json::array({v[0], v[1], v[2]}); };
      nlohmann::json objs = nlohmann::json::array();
      for (const auto& o : si.objects)
        objs.push_back({{"id", o.id}, {"name", o.name}, {"kind", o.kind}, {"triangles", o.triangles},
                        {"bounds", {v3(o.bounds_min), v3(o.bounds_max)}}});
      const auto& w = c.welcome();
      nlohmann::json j = {{"objects", objs},
                          {"chunks", si.chunks},
                          {"triangles", si.triangles},
                          {"bounds", {v3(si.bounds_min), v3(si.bounds_max)}},
                          {"scene_dir", si.scene_dir},
                          {"server", {{"name", w.server_name}, {"protocol_version", w.version},
                                      {"session_id", w.session_id}, {"max_width", w.max_width},
                                      {"max_height", w.max_height}, {"max_samples", w.max_samples},
                                      {"max_frame_bytes", w.max_frame_bytes}, {"max_queued", w.max_queued}}}};
      std::cout << j.dump(2) << "\n";
      return 0;
    }

    if (render_cmd->parsed()) {
      what = "render";
      const auto t0 = Clock::now();
      const protocol::SceneInfo si = c.scene_info(call);
      const protocol::RenderRequest req = make_request(ro, resolve_camera(ro, si));
      const client::RenderOutput out = c.render(req, call);
      client::write_render_files(ro.out, out);
      if (req.threshold_m > 0.0f && !ro.no_clearance) {
        what = "clearance report";
        const client::ClearanceReport rep = client::clearance_report(c, req.camera, out, req.threshold_m, &si);
        client::write_clearance(ro.out, rep);
        if (!quiet)
          std::fprintf(stderr, "ssdf-client: clearance: %zu object pair(s) under %.1f mm (%llu pixels, %llu unresolved)\n",
                       rep.pairs.size(), ro.threshold_mm, static_cast<unsigned long long>(rep.pixels_under),
                       static_cast<unsigned long long>(rep.pixels_unresolved));
      }
      if (!out.complete)
        std::fprintf(stderr, "ssdf-client: warning: incomplete frame (stats.json \"complete\": false)\n");
      std::printf("wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, kernel %s, %.2f s)\n",
                  ro.out.c_str(), out.distance.width, out.distance.height, ro.kernel.c_str(), ms_since(t0) / 1000.0);
      return 0;
    }

    if (point_cmd->parsed()) {
      what = "point query";
      const protocol::SceneInfo si = c.scene_info(call);
      protocol::PointQuery q;
      q.points = points;
      q.max_distance_m = max_distance;
      q.exclude_object = exclude;
      q.environment_set = point_env;
      const protocol::PointQueryResult r = c.point_query(q, call);
      std::ostringstream s;
      if (point_format == "json") {
        nlohmann::json arr = nlohmann::json::array();
        for (size_t i = 0; i < points.size(); ++i) {
          const bool hit = std::isfinite(r.distance[i]);
          arr.push_back({{"point", {points[i][0], points[i][1], points[i][2]}},
                         {"distance_m", hit ? nlohmann::json(r.distance[i]) : nlohmann::json(nullptr)},
                         {"object_id", r.object_id[i]},
                         {"object_name", r.object_id[i] ? name_of(si, r.object_id[i]) : ""},
                         {"closest", hit ? nlohmann::json({r.closest[i][0], r.closest[i][1], r.closest[i][2]})
                                         : nlohmann::json(nullptr)}});
        }
        s << nlohmann::json({{"points", arr}}).dump(2) << "\n";
      } else {
        s.precision(9);
        s << "x,y,z,distance_m,object_id,object_name,closest_x,closest_y,closest_z\n";
        for (size_t i = 0; i < points.size(); ++i) {
          s << points[i][0] << ',' << points[i][1] << ',' << points[i][2] << ',';
          if (std::isfinite(r.distance[i]))
            s << r.distance[i] << ',' << r.object_id[i] << ",\"" << name_of(si, r.object_id[i]) << "\","
              << r.closest[i][0] << ',' << r.closest[i][1] << ',' << r.closest[i][2] << '\n';
          else
            s << "inf,0,\"\",,,\n";
        }
      }
      if (point_out.empty()) std::cout << s.str();
      else write_text_atomic(point_out, s.str());
      return 0;
    }

    if (move_cmd->parsed()) {
      what = "move";
      const auto t0 = Clock::now();
      const protocol::SceneInfo si = c.scene_info(call);
      const protocol::ObjectEntry& o = object_of(si, move_object, "move --object");
      const protocol::RenderRequest req = make_request(mo, resolve_camera(mo, si));
      if (std::isfinite(move_time)) c.set_animation_time(move_time, call);
      if (move_reset) {
        c.reset_object_transform(o.id, call);
      } else {
        c.set_object_transform(o.id, move_matrix(o, move_t, move_r, move_matrix_values), call);
      }
      what = "render";
      const client::RenderOutput out = c.render(req, call);
      client::write_render_files(mo.out, out);
      if (req.threshold_m > 0.0f && !mo.no_clearance) {
        what = "clearance report";
        client::write_clearance(mo.out, client::clearance_report(c, req.camera, out, req.threshold_m, &si));
      }
      if (!out.complete) std::fprintf(stderr, "ssdf-client: warning: incomplete frame (stats.json \"complete\": false)\n");
      std::printf("moved %s (%u)%s; wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, %.2f s)\n",
                  o.name.c_str(), o.id, move_reset ? " back to its own pose" : "", mo.out.c_str(), out.distance.width,
                  out.distance.height, ms_since(t0) / 1000.0);
      return 0;
    }

    if (view_cmd->parsed()) {
      what = "viewer";
      const protocol::SceneInfo si = c.scene_info(call);
      view_opt.request = make_request(vo, resolve_camera(vo, si));
      view_opt.objects = si.objects;
      client::run_viewer(c, view_opt);
      return 0;
    }

    if (fly_cmd->parsed() || anim_cmd->parsed()) {
      what = fly_cmd->parsed() ? "flythrough" : "animate";
      const protocol::SceneInfo si = c.scene_info(call);
      const RenderOptions& run = fly_cmd->parsed() ? fo : ao;
      if (anim_cmd->parsed()) {
        resume = anim_resume;
        const protocol::CameraMsg cam = resolve_camera(ao, si);
        const long n = long(std::floor((anim_to - anim_from) * anim_fps + 1e-9)) + 1;
        for (long k = 0; k < n; ++k) {
          client::PathFrame f;
          f.camera = cam;
          f.time = std::min(anim_from + double(k) / anim_fps, anim_to);
          f.has_time = true;
          path.push_back(f);
        }
      }
      for (size_t k = 0; k < path.size(); ++k)
        for (const auto& [id, m] : path[k].objects) object_of(si, id, "path frame " + std::to_string(k));
      const fs::path dir = run.out;
      fs::create_directories(dir);
      std::vector<FrameSummary> rows(path.size());
      std::vector<bool> have(path.size(), false);
      std::map<std::pair<uint32_t, uint32_t>, std::pair<long, client::ClearancePair>> worst_pairs;
      const float threshold_m = run.threshold_mm * 1e-3f;
      const bool clearance = threshold_m > 0.0f && !run.no_clearance;
      auto frame_dir = [&](size_t k) {
        char name[32];
        std::snprintf(name, sizeof name, "frame_%05zu", k);
        return dir / name;
      };
      auto merge_clearance = [&](long k, const client::ClearanceReport& rep) {
        for (const auto& p : rep.pairs) {
          auto [it, fresh] = worst_pairs.try_emplace({p.a, p.b}, k, p);
          if (!fresh && p.min_m < it->second.second.min_m) it->second = {k, p};
        }
      };
      long skipped = 0;
      if (resume)
        for (size_t k = 0; k < path.size(); ++k) {
          const fs::path fd = frame_dir(k);
          if (!client::render_files_complete(fd) || !fs::is_regular_file(fd / "frame.json")) continue;
          const auto meta = nlohmann::json::parse(read_text(fd / "frame.json"), nullptr, false);
          rows[k] = summarise(long(k), meta.is_discarded() ? 0.0 : meta.value("ms", 0.0), read_text(fd / "stats.json"));
          have[k] = true;
          ++skipped;
        }
      // The session's scene state as this run has set it: only changes are
      // sent; objects a frame does not list go back to their own pose.
      std::map<uint32_t, std::array<float, 16>> posed;
      double posed_time = std::numeric_limits<double>::quiet_NaN();
      auto pose_scene = [&](const client::PathFrame& f) {
        if (f.has_time && !(f.time == posed_time)) {
          c.set_animation_time(f.time, call);
          posed_time = f.time;
        }
        for (auto it = posed.begin(); it != posed.end();) {
          if (f.objects.count(it->first)) {
            ++it;
            continue;
          }
          c.reset_object_transform(it->first, call);
          it = posed.erase(it);
        }
        for (const auto& [id, m] : f.objects) {
          auto it = posed.find(id);
          if (it != posed.end() && it->second == m) continue;
          c.set_object_transform(id, m, call);
          posed[id] = m;
        }
      };
      Progress progress(long(path.size()), quiet);
      long done = skipped, rendered = 0;
      if (skipped && !quiet) std::fprintf(stderr, "flythrough: --resume: %ld of %zu frames already on disk\n", skipped, path.size());
      {
        std::ofstream csv(dir / "frames.csv.part", std::ios::binary);
        csv << kFramesCsvHeader;
        for (size_t k = 0; k < path.size(); ++k)
          if (have[k]) csv << csv_row(rows[k]);
      }
      std::ofstream csv(dir / "frames.csv.part", std::ios::binary | std::ios::app);
      for (size_t k = 0; k < path.size(); ++k) {
        const fs::path fd = frame_dir(k);
        if (have[k]) {
          if (clearance && fs::is_regular_file(fd / "clearance.json")) {
            // Fold the saved per-frame report into the whole-run one.
            const auto j = nlohmann::json::parse(read_text(fd / "clearance.json"), nullptr, false);
            client::ClearanceReport rep;
            if (!j.is_discarded())
              for (const auto& p : j.value("pairs", nlohmann::json::array())) {
                client::ClearancePair cp;
                cp.a = p["objects"][0];
                cp.b = p["objects"][1];
                cp.name_a = p["object_names"][0];
                cp.name_b = p["object_names"][1];
                cp.min_m = p["min_distance_m"];
                cp.pixel_x = p["pixel"][0];
                cp.pixel_y = p["pixel"][1];
                cp.world = {p["world"][0], p["world"][1], p["world"][2]};
                cp.pixels = p["pixels"];
                rep.pairs.push_back(cp);
              }
            merge_clearance(long(k), rep);
          }
          continue;
        }
        what = "flythrough frame";
        pose_scene(path[k]);
        const auto tf = Clock::now();
        const protocol::RenderRequest req = make_request(run, path[k].camera);
        const client::RenderOutput out = c.render(req, call);
        const double ms = ms_since(tf);
        if (clearance) {
          const client::ClearanceReport rep = client::clearance_report(c, req.camera, out, threshold_m, &si);
          client::write_clearance(fd, rep);
          merge_clearance(long(k), rep);
        }
        fs::create_directories(fd);
        nlohmann::json objects = nlohmann::json::array();
        for (const auto& [id, m] : path[k].objects) objects.push_back({{"id", id}, {"matrix", m}});
        write_text_atomic(fd / "frame.json",
                          nlohmann::json({{"frame", k}, {"ms", ms}, {"time", path[k].time},
                                          {"camera", nlohmann::json::parse(client::camera_to_json(req.camera))},
                                          {"objects", objects}})
                                  .dump(2) + "\n");
        client::write_render_files(fd, out);  // stats.json last: the frame is whole
        rows[k] = summarise(long(k), ms, out.stats_json);
        have[k] = true;
        csv << csv_row(rows[k]) << std::flush;
        ++done;
        ++rendered;
        progress.update(done, rendered);
      }
      csv.close();
      {  // rows in frame order
        std::string text = kFramesCsvHeader;
        for (const auto& r : rows) text += csv_row(r);
        write_text_atomic(dir / "frames.csv", text);
        fs::remove(dir / "frames.csv.part");
      }
      if (clearance) {
        client::ClearanceReport all;
        all.threshold_m = threshold_m;
        nlohmann::json pairs = nlohmann::json::array();
        std::string csv_text = "frame,object_a,object_b,name_a,name_b,min_distance_m,pixel_x,pixel_y,world_x,world_y,world_z\n";
        std::vector<std::pair<long, client::ClearancePair>> sorted;
        for (const auto& [key, v] : worst_pairs) sorted.push_back(v);
        std::sort(sorted.begin(), sorted.end(), [](const auto& x, const auto& y) { return x.second.min_m < y.second.min_m; });
        for (const auto& [k, p] : sorted) {
          pairs.push_back({{"frame", k}, {"objects", {p.a, p.b}}, {"object_names", {p.name_a, p.name_b}},
                           {"min_distance_m", p.min_m}, {"pixel", {p.pixel_x, p.pixel_y}},
                           {"world", {p.world[0], p.world[1], p.world[2]}}});
          char buf[512];
          std::snprintf(buf, sizeof buf, "%ld,%u,%u,\"%s\",\"%s\",%.9g,%d,%d,%.9g,%.9g,%.9g\n", k, p.a, p.b,
                        p.name_a.c_str(), p.name_b.c_str(), double(p.min_m), p.pixel_x, p.pixel_y, double(p.world[0]),
                        double(p.world[1]), double(p.world[2]));
          csv_text += buf;
        }
        write_text_atomic(dir / "clearance.json",
                          nlohmann::json({{"threshold_m", threshold_m}, {"frames", path.size()}, {"pairs", pairs}}).dump(2) + "\n");
        write_text_atomic(dir / "clearance.csv", csv_text);
      }
      // Summary: the worst frame.
      const FrameSummary* worst = nullptr;
      long incomplete = 0;
      for (const auto& r : rows) {
        if (!r.complete) ++incomplete;
        if (!worst || r.min_m < worst->min_m) worst = &r;
      }
      if (worst && std::isfinite(worst->min_m))
        std::printf("flythrough: %zu frames in %s (%ld rendered, %ld resumed); worst frame %ld: min distance %.4f m "
                    "between %s (%u) and %s (%u)%s\n",
                    path.size(), dir.c_str(), rendered, skipped, worst->frame, worst->min_m,
                    name_of(si, worst->a).c_str(), worst->a, name_of(si, worst->b).c_str(), worst->b,
                    incomplete ? (", " + std::to_string(incomplete) + " incomplete frame(s)").c_str() : "");
      else
        std::printf("flythrough: %zu frames in %s (%ld rendered, %ld resumed); all clear within D\n", path.size(),
                    dir.c_str(), rendered, skipped);
      return 0;
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "ssdf-client: %s\n", e.what());
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "ssdf-client: %s%s%s\n", e.kind() == Error::Kind::Connect || e.kind() == Error::Kind::Auth ? "" : what,
                 e.kind() == Error::Kind::Connect || e.kind() == Error::Kind::Auth ? "" : ": ", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ssdf-client: %s: %s\n", what, e.what());
    return 1;
  }
  return 0;
}
