// ssdf-client move: move one object in this session only (other clients
// never see it) and render: the files of `render`.
#include "commands.hpp"
#include "render_options.hpp"

#include <client/outputs.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

namespace ssdf_client {

namespace {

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

struct MoveOptions {
  RenderOptions render;
  uint32_t object = 0;
  std::string translate = "0,0,0", rotate = "0,0,0";
  std::vector<float> matrix_values;
  bool reset = false;
  double time = std::numeric_limits<double>::quiet_NaN();
  protocol::Vec3 t{}, r{};  // --translate, --rotate-deg, checked before connecting
};

}  // namespace

Command add_move_command(CLI::App& app, CommonOptions&) {
  auto mo = std::make_shared<MoveOptions>();
  Command cmd;
  CLI::App* move_cmd = cmd.app = app.add_subcommand(
      "move", "Move one object (in this session only; other clients never see it) and render: the files of `render`");
  move_cmd->add_option("--object", mo->object, "Object id (ssdf-client info)")->required()->check(CLI::Range(1u, 0xffffffffu));
  move_cmd->add_option("--translate", mo->translate, "World-space offset X,Y,Z in metres from the rest pose")->capture_default_str();
  move_cmd->add_option("--rotate-deg", mo->rotate,
                       "Rotation RX,RY,RZ in degrees (world axes, X first) about the centre of the object's rest bounds")
      ->capture_default_str();
  move_cmd->add_option("--matrix", mo->matrix_values, "Absolute object->world matrix: 16 numbers, column-major")
      ->expected(16)->delimiter(',');
  move_cmd->add_flag("--reset", mo->reset, "Back to the scene's own pose (rest transform or motion)");
  move_cmd->add_option("--time", mo->time, "Also set the animation time (seconds)");
  add_render_options(move_cmd, mo->render, true);
  cmd.check = [mo, move_cmd] {
    mo->t = parse_triple("--translate", mo->translate);
    mo->r = parse_triple("--rotate-deg", mo->rotate);
    const bool relative = mo->t != protocol::Vec3{} || mo->r != protocol::Vec3{};
    if (int(mo->reset) + int(!mo->matrix_values.empty()) + int(relative) > 1)
      throw UsageError("move: give one of --translate/--rotate-deg, --matrix, --reset");
    if (!move_cmd->get_option("--time")->empty() && !std::isfinite(mo->time)) throw UsageError("move: --time must be finite");
  };
  cmd.run = [mo](Context& ctx) {
    ctx.what = "move";
    client::Client& c = ctx.client;
    const RenderOptions& ro = mo->render;
    const auto t0 = Clock::now();
    const protocol::SceneInfo si = c.scene_info(ctx.call);
    const protocol::ObjectEntry& o = object_of(si, mo->object, "move --object");
    protocol::RenderRequest req = make_request(ro, resolve_camera(ro, si));
    if (req.threshold_m > 0.0f && !ro.no_clearance) ask_for_truth(req, c);
    if (std::isfinite(mo->time)) c.set_animation_time(mo->time, ctx.call);
    if (mo->reset) {
      c.reset_object_transform(o.id, ctx.call);
    } else {
      c.set_object_transform(o.id, move_matrix(o, mo->t, mo->r, mo->matrix_values), ctx.call);
    }
    ctx.what = "render";
    const client::RenderOutput out = c.render(req, ctx.call);
    client::write_render_files(ro.out, out);
    if (req.threshold_m > 0.0f && !ro.no_clearance) {
      ctx.what = "clearance report";
      client::write_clearance(ro.out, client::clearance_report(c, req.camera, out, req.threshold_m, &si));
    }
    if (!out.complete) std::fprintf(stderr, "ssdf-client: warning: incomplete frame (stats.json \"complete\": false)\n");
    std::printf("moved %s (%u)%s; wrote %s/{distance.npy,nearest_id.npy,color.png,stats.json} (%dx%d, %.2f s)\n",
                o.name.c_str(), o.id, mo->reset ? " back to its own pose" : "", ro.out.c_str(), out.distance.width,
                out.distance.height, ms_since(t0) / 1000.0);
  };
  return cmd;
}

}  // namespace ssdf_client
