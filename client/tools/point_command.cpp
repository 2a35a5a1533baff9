// ssdf-client point: distances from world points to the scene (the
// server's Embree ground truth, exact), as CSV or JSON.
#include "commands.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

namespace ssdf_client {

using client::Error;

namespace {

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

struct PointOptions {
  std::vector<std::string> at;
  std::string points_file, point_format = "csv", point_out;
  float max_distance = std::numeric_limits<float>::infinity();
  uint32_t exclude = 0;
  std::vector<uint32_t> point_env;
  std::vector<protocol::Vec3> points;  // --at and --file, checked before connecting
};

}  // namespace

Command add_point_command(CLI::App& app, CommonOptions&) {
  auto po = std::make_shared<PointOptions>();
  Command cmd;
  CLI::App* point_cmd = cmd.app = app.add_subcommand("point", "Distances from world points to the scene (Embree, exact)");
  point_cmd->add_option("--at", po->at, "A point X,Y,Z (repeatable)");
  point_cmd->add_option("--file", po->points_file, "Points file: lines 'x y z' (or x,y,z) or JSON [[x,y,z],...]");
  point_cmd->add_option("--format", po->point_format, "csv | json")->check(CLI::IsMember({"csv", "json"}))->capture_default_str();
  point_cmd->add_option("--out", po->point_out, "Write here instead of stdout");
  point_cmd->add_option("--max-distance", po->max_distance, "Ignore surfaces farther than this (metres)");
  point_cmd->add_option("--exclude", po->exclude, "Ignore this object id");
  point_cmd->add_option("--environment", po->point_env, "Only these object ids");
  cmd.check = [po] {
    std::vector<protocol::Vec3>& points = po->points;
    for (const auto& s : po->at) points.push_back(parse_triple("--at", s));
    if (!po->points_file.empty()) {
      auto more = read_points(po->points_file);
      points.insert(points.end(), more.begin(), more.end());
    }
    if (points.empty()) throw UsageError("point: give --at X,Y,Z or --file F");
  };
  cmd.run = [po](Context& ctx) {
    ctx.what = "point query";
    client::Client& c = ctx.client;
    const std::vector<protocol::Vec3>& points = po->points;
    const protocol::SceneInfo si = c.scene_info(ctx.call);
    protocol::PointQuery q;
    q.points = points;
    q.max_distance_m = po->max_distance;
    q.exclude_object = po->exclude;
    q.environment_set = po->point_env;
    const protocol::PointQueryResult r = c.point_query(q, ctx.call);
    std::ostringstream s;
    if (po->point_format == "json") {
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
    if (po->point_out.empty()) std::cout << s.str();
    else write_text_atomic(po->point_out, s.str());
  };
  return cmd;
}

}  // namespace ssdf_client
