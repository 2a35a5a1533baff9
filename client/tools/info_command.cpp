// ssdf-client info: scene info as JSON (objects, chunks, triangles, bounds)
// and the server's limits from its Welcome.
#include "commands.hpp"

#include <nlohmann/json.hpp>

#include <iostream>

namespace ssdf_client {

Command add_info_command(CLI::App& app, CommonOptions&) {
  Command cmd;
  cmd.app = app.add_subcommand("info", "Scene info as JSON (objects, chunks, triangles, bounds) + server limits");
  cmd.run = [](Context& ctx) {
    ctx.what = "info";
    client::Client& c = ctx.client;
    const protocol::SceneInfo si = c.scene_info(ctx.call);
    auto v3 = [](const protocol::Vec3& v) { return nlohmann::json::array({v[0], v[1], v[2]}); };
    nlohmann::json objs = nlohmann::json::array();
    for (const auto& o : si.objects) {
      nlohmann::json e = {{"id", o.id}, {"name", o.name}, {"kind", o.kind}, {"triangles", o.triangles},
                          {"bounds", {v3(o.bounds_min), v3(o.bounds_max)}}};
      // Where it came from in the source model (STEP / IFC imports).
      if (!o.source_id.empty()) e["source_id"] = o.source_id;
      if (!o.source_class.empty()) e["source_class"] = o.source_class;
      if (!o.source_path.empty()) e["source_path"] = o.source_path;
      objs.push_back(std::move(e));
    }
    const auto& w = c.welcome();
    nlohmann::json j = {{"objects", objs},
                        {"chunks", si.chunks},
                        {"triangles", si.triangles},
                        {"bounds", {v3(si.bounds_min), v3(si.bounds_max)}},
                        {"scene_dir", si.scene_dir},
                        {"source_format", si.source_format},
                        {"up_axis_conversion", si.up_axis_conversion},
                        {"tessellation_error_m", si.tessellation_error_m},
                        {"server", {{"name", w.server_name}, {"protocol_version", w.version},
                                    {"session_id", w.session_id}, {"max_width", w.max_width},
                                    {"max_height", w.max_height}, {"max_samples", w.max_samples},
                                    {"max_frame_bytes", w.max_frame_bytes}, {"max_queued", w.max_queued}}}};
    std::cout << j.dump(2) << "\n";
  };
  return cmd;
}

}  // namespace ssdf_client
