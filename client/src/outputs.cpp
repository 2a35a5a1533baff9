// Render files on disk and the clearance report (see outputs.hpp).
#include <client/camera.hpp>
#include <client/outputs.hpp>

#include "csv.hpp"

#include <vgr/format/render_files.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

namespace client {

namespace fs = std::filesystem;

namespace {

// The writer's failures (vgr::RenderFilesError, std::invalid_argument) become
// the client's Io errors, which the CLI maps to exit code 1.
template <class Fn>
void io_guard(Fn&& fn) {
  try {
    fn();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(Error::Kind::Io, e.what());
  }
}

}  // namespace

void write_render_files(const fs::path& dir, const RenderOutput& o) {
  const bool by_distance = !o.distance.pixels.empty();  // either plane may be absent
  io_guard([&] {
    vgr::write_render_files(dir, vgr::RenderFiles{.width = by_distance ? o.distance.width : o.nearest_id.width,
                                                  .height = by_distance ? o.distance.height : o.nearest_id.height,
                                                  .distance = o.distance.pixels,
                                                  .nearest_id = o.nearest_id.pixels,
                                                  .color_png = o.color.bytes,
                                                  .stats_json = o.stats_json});
  });
}

bool render_files_complete(const fs::path& dir) { return vgr::render_files_complete(dir); }

ClearanceReport clearance_report(Client& client, const protocol::CameraMsg& camera, const RenderOutput& o,
                                 float threshold_m, const protocol::SceneInfo* scene, const ClearanceOptions& opt) {
  ClearanceReport rep;
  rep.threshold_m = threshold_m;
  if (!(threshold_m > 0.0f) || o.distance.empty()) return rep;
  if (o.nearest_id.pixels.size() != o.distance.pixels.size())
    throw Error(Error::Kind::Usage, "clearance report needs the nearest id image");
  const int W = o.distance.width;
  // Pixels under the threshold, nearest first.
  std::vector<uint32_t> under;
  for (size_t i = 0; i < o.distance.pixels.size(); ++i) {
    const float d = o.distance.pixels[i];
    if (std::isfinite(d) && d < threshold_m) under.push_back(uint32_t(i));
  }
  rep.pixels_under = under.size();
  std::stable_sort(under.begin(), under.end(),
                   [&](uint32_t a, uint32_t b) { return o.distance.pixels[a] < o.distance.pixels[b]; });
  if (under.size() > opt.max_pixels) {
    rep.pixels_unresolved += under.size() - opt.max_pixels;
    under.resize(opt.max_pixels);
  }

  // Names, order by distance: the same for both paths.
  auto finish = [&](std::map<std::pair<uint32_t, uint32_t>, ClearancePair>& pairs) {
    for (auto& [key, p] : pairs) {
      if (scene)
        for (const auto& obj : scene->objects) {
          if (obj.id == p.a) p.name_a = obj.name;
          if (obj.id == p.b) p.name_b = obj.name;
        }
      rep.pairs.push_back(p);
    }
    std::stable_sort(rep.pairs.begin(), rep.pairs.end(),
                     [](const ClearancePair& x, const ClearancePair& y) { return x.min_m < y.min_m; });
  };
  // Keeps the pixel if it is the pair's closest so far; v is the visible
  // object, n the nearest other, pv the visible point, pn the witness on n.
  std::map<std::pair<uint32_t, uint32_t>, ClearancePair> pairs;
  auto add = [&](uint32_t pixel, uint32_t v, uint32_t n, const protocol::Vec3& pv, const protocol::Vec3& pn) {
    const float d = o.distance.pixels[pixel];
    const uint32_t a = std::min(v, n), b = std::max(v, n);
    auto [it, fresh] = pairs.try_emplace({a, b});
    ClearancePair& p = it->second;
    if (fresh || d < p.min_m) {
      p.a = a;
      p.b = b;
      p.min_m = d;
      p.pixel_x = int(pixel % uint32_t(W));
      p.pixel_y = int(pixel / uint32_t(W));
      p.world = pv;
      p.witness_a = v == a ? pv : pn;
      p.witness_b = v == a ? pn : pv;
    }
    ++p.pixels;
  };

  const size_t npx = o.distance.pixels.size();
  if (o.visible_id.pixels.size() == npx && o.depth.pixels.size() == npx && o.witness.pixels.size() == npx) {
    // The per-pixel truth: one pass, no round trips.
    for (uint32_t i : under) {
      const uint32_t v = o.visible_id.pixels[i], n = o.nearest_id.pixels[i];
      const protocol::Vec3& w = o.witness.pixels[i];
      if (v == 0 || n == 0 || v == n || !std::isfinite(o.depth.pixels[i]) || !std::isfinite(w[0])) {
        ++rep.pixels_unresolved;
        continue;
      }
      const PixelRay ray = pixel_ray(camera, float(i % uint32_t(W)), float(i / uint32_t(W)));
      const float z = o.depth.pixels[i];  // the ray's direction has unit length along the view axis
      add(i, v, n, {ray.origin[0] + z * ray.dir[0], ray.origin[1] + z * ray.dir[1], ray.origin[2] + z * ray.dir[2]}, w);
    }
    finish(pairs);
    return rep;
  }

  // Sphere tracing, all active rays in one point query per step.
  struct Ray {
    uint32_t pixel;
    PixelRay ray;
    float inv_len, z;
    bool hit = false;
  };
  std::vector<Ray> rays;
  rays.reserve(under.size());
  for (uint32_t i : under) {
    Ray r{i, pixel_ray(camera, float(i % uint32_t(W)), float(i / uint32_t(W))), 0.0f, camera.near};
    const float len = std::sqrt(r.ray.dir[0] * r.ray.dir[0] + r.ray.dir[1] * r.ray.dir[1] + r.ray.dir[2] * r.ray.dir[2]);
    r.inv_len = 1.0f / len;
    rays.push_back(r);
  }
  auto point_at = [](const Ray& r) {
    return protocol::Vec3{r.ray.origin[0] + r.z * r.ray.dir[0], r.ray.origin[1] + r.z * r.ray.dir[1],
                          r.ray.origin[2] + r.z * r.ray.dir[2]};
  };
  std::vector<size_t> active(rays.size());
  for (size_t k = 0; k < active.size(); ++k) active[k] = k;
  for (int step = 0; step < opt.max_steps && !active.empty(); ++step) {
    protocol::PointQuery q;
    q.points.reserve(active.size());
    for (size_t k : active) q.points.push_back(point_at(rays[k]));
    const protocol::PointQueryResult res = client.point_query(q);
    std::vector<size_t> next;
    for (size_t j = 0; j < active.size(); ++j) {
      Ray& r = rays[active[j]];
      const float d = res.distance[j];
      if (d < opt.hit_epsilon_m) {
        r.hit = true;
        continue;
      }
      if (!std::isfinite(d)) continue;  // nothing left along the ray (should not happen for a surface pixel)
      r.z += d * r.inv_len;
      if (r.z > camera.far) continue;
      next.push_back(active[j]);
    }
    active.swap(next);
  }

  // A(x): nearest object at the hit other than n(x); world point = the hit.
  std::vector<size_t> hits;
  for (size_t k = 0; k < rays.size(); ++k)
    if (rays[k].hit) hits.push_back(k);
  rep.pixels_unresolved += rays.size() - hits.size();
  // Group by the excluded object: a point query excludes one object id.
  std::map<uint32_t, std::vector<size_t>> by_nearest;
  for (size_t k : hits) by_nearest[o.nearest_id.pixels[rays[k].pixel]].push_back(k);
  for (const auto& [b, ks] : by_nearest) {
    protocol::PointQuery q;
    q.exclude_object = b;
    for (size_t k : ks) q.points.push_back(point_at(rays[k]));
    const protocol::PointQueryResult res = client.point_query(q);
    // The witness on n(x): its closest point to the hit.
    protocol::PointQuery qb;
    qb.environment_set = {b};
    qb.points = q.points;
    const protocol::PointQueryResult on_b = client.point_query(qb);
    for (size_t j = 0; j < ks.size(); ++j) {
      const Ray& r = rays[ks[j]];
      const uint32_t a = res.object_id[j];
      if (a == 0 || !(res.distance[j] < 4.0f * opt.hit_epsilon_m)) {
        ++rep.pixels_unresolved;
        continue;
      }
      add(r.pixel, a, b, point_at(r), on_b.closest[j]);
    }
  }
  finish(pairs);
  return rep;
}

std::string clearance_json(const ClearanceReport& r) {
  nlohmann::json pairs = nlohmann::json::array();
  for (const auto& p : r.pairs)
    pairs.push_back({{"objects", {p.a, p.b}},
                     {"object_names", {p.name_a, p.name_b}},
                     {"min_distance_m", p.min_m},
                     {"distance_m", p.min_m},
                     {"witness_a", {p.witness_a[0], p.witness_a[1], p.witness_a[2]}},
                     {"witness_b", {p.witness_b[0], p.witness_b[1], p.witness_b[2]}},
                     {"kind", "clearance"},
                     {"pixel", {p.pixel_x, p.pixel_y}},
                     {"world", {p.world[0], p.world[1], p.world[2]}},
                     {"pixels", p.pixels}});
  nlohmann::json j = {{"threshold_m", r.threshold_m},
                      {"pixels_under_threshold", r.pixels_under},
                      {"pixels_unresolved", r.pixels_unresolved},
                      {"pairs", pairs}};
  return j.dump(2);
}

std::string clearance_csv(const ClearanceReport& r) {
  std::ostringstream s;
  s.precision(9);
  s << "object_a,object_b,name_a,name_b,min_distance_m,pixel_x,pixel_y,world_x,world_y,world_z,pixels,"
       "witness_a_x,witness_a_y,witness_a_z,witness_b_x,witness_b_y,witness_b_z\n";
  auto q = detail::csv_quote;
  for (const auto& p : r.pairs) {
    s << p.a << ',' << p.b << ',' << q(p.name_a) << ',' << q(p.name_b) << ',' << p.min_m << ',' << p.pixel_x << ','
      << p.pixel_y << ',' << p.world[0] << ',' << p.world[1] << ',' << p.world[2] << ',' << p.pixels;
    for (const protocol::Vec3* v : {&p.witness_a, &p.witness_b})
      for (int k = 0; k < 3; ++k) s << ',' << (*v)[k];
    s << '\n';
  }
  return s.str();
}

void write_clearance(const fs::path& dir, const ClearanceReport& r) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  for (const auto& [name, text] : {std::pair{"clearance.json", clearance_json(r) + "\n"},
                                   std::pair{"clearance.csv", clearance_csv(r)}})
    io_guard([&] { vgr::write_file_atomic(dir / name, text); });
}

}  // namespace client
