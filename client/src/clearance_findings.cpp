// The model-wide clearance report: names, groups, statuses, JSON and CSV
// (client/clearance_findings.hpp).
#include <client/clearance_findings.hpp>

#include <client/client.hpp>

#include "csv.hpp"

#include <vgr/format/render_files.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>

namespace client {

namespace {

using nlohmann::ordered_json;

std::string name_in(const protocol::SceneInfo& scene, uint32_t id) {
  for (const auto& o : scene.objects)
    if (o.id == id) return o.name.empty() ? "#" + std::to_string(id) : o.name;
  return "#" + std::to_string(id);
}

std::string source_in(const protocol::SceneInfo& scene, uint32_t id) {
  for (const auto& o : scene.objects)
    if (o.id == id) return o.source_id;
  return {};
}

protocol::Vec3 midpoint(const Finding& f) {
  return {0.5f * (f.witness_a[0] + f.witness_b[0]), 0.5f * (f.witness_a[1] + f.witness_b[1]),
          0.5f * (f.witness_a[2] + f.witness_b[2])};
}

struct UnionFind {
  std::vector<size_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), size_t(0)); }
  size_t find(size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void join(size_t a, size_t b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

// "<X> vs <Y>, <Z> (+k)" when one object is in every finding of the group,
// else the most frequent objects: "<X>, <Y>, <Z> (+k)".
std::string group_name(const Findings& fs, const FindingGroup& g) {
  std::map<uint32_t, size_t> count;
  std::map<uint32_t, std::string> names;
  for (size_t i : g.findings) {
    const Finding& f = fs.findings[i];
    ++count[f.a], ++count[f.b];
    names[f.a] = f.name_a, names[f.b] = f.name_b;
  }
  std::vector<uint32_t> order;
  for (const auto& [id, n] : count) order.push_back(id);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t l, uint32_t r) { return count[l] > count[r]; });
  auto list = [&](size_t first) {
    std::string s;
    const size_t shown = std::min(order.size(), first + 3);
    for (size_t k = first; k < shown; ++k) s += (k > first ? ", " : "") + names[order[k]];
    if (order.size() > shown) s += " (+" + std::to_string(order.size() - shown) + ")";
    return s;
  };
  if (count[order[0]] == g.findings.size() && order.size() > 1) return names[order[0]] + " vs " + list(1);
  return list(0);
}

ordered_json vec_json(const protocol::Vec3& v) { return ordered_json::array({v[0], v[1], v[2]}); }

protocol::Vec3 vec_of(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != 3) return {0, 0, 0};
  return {j[0].get<float>(), j[1].get<float>(), j[2].get<float>()};
}

// Statuses match findings by their objects' names, in either order.
std::string pair_key(const std::string& x, const std::string& y) {
  return x < y ? x + '\x1f' + y : y + '\x1f' + x;
}

}  // namespace

Findings make_findings(const protocol::ClearanceResult& r, const protocol::SceneInfo& scene, float group_radius_m) {
  Findings out;
  out.threshold_m = r.threshold_m;
  out.touching_m = r.touching_m;
  out.group_radius_m = group_radius_m;
  out.complete = r.complete;
  out.cancelled = r.cancelled;
  out.error_bound_m = r.error_bound_m;
  out.stats_json = r.stats_json;
  for (const protocol::ClearancePairMsg& p : r.pairs) {
    Finding f;
    f.a = p.a, f.b = p.b;
    f.name_a = name_in(scene, p.a);
    f.name_b = name_in(scene, p.b);
    f.source_a = source_in(scene, p.a);
    f.source_b = source_in(scene, p.b);
    f.distance_m = p.distance_m;
    f.witness_a = p.witness_a;
    f.witness_b = p.witness_b;
    f.kind = protocol::to_string(p.kind);
    out.findings.push_back(std::move(f));
  }
  std::stable_sort(out.findings.begin(), out.findings.end(), [](const Finding& l, const Finding& r) {
    return l.distance_m != r.distance_m ? l.distance_m < r.distance_m : std::pair(l.a, l.b) < std::pair(r.a, r.b);
  });

  // Single linkage over the midpoints, through a hash grid of cells of the
  // radius: neighbours lie in the 27 cells around.
  const size_t n = out.findings.size();
  UnionFind uf(n);
  if (group_radius_m > 0.0f) {
    const double cell = group_radius_m;
    auto cell_of = [&](const protocol::Vec3& p) {
      return std::array<int64_t, 3>{int64_t(std::floor(p[0] / cell)), int64_t(std::floor(p[1] / cell)),
                                    int64_t(std::floor(p[2] / cell))};
    };
    auto hash = [](const std::array<int64_t, 3>& c) {
      return uint64_t(c[0]) * 73856093ull ^ uint64_t(c[1]) * 19349663ull ^ uint64_t(c[2]) * 83492791ull;
    };
    std::unordered_map<uint64_t, std::vector<size_t>> grid;
    std::vector<protocol::Vec3> mid(n);
    for (size_t i = 0; i < n; ++i) {
      mid[i] = midpoint(out.findings[i]);
      grid[hash(cell_of(mid[i]))].push_back(i);
    }
    const double r2 = double(group_radius_m) * double(group_radius_m);
    for (size_t i = 0; i < n; ++i) {
      const auto c = cell_of(mid[i]);
      for (int64_t dx = -1; dx <= 1; ++dx)
        for (int64_t dy = -1; dy <= 1; ++dy)
          for (int64_t dz = -1; dz <= 1; ++dz) {
            auto it = grid.find(hash({c[0] + dx, c[1] + dy, c[2] + dz}));
            if (it == grid.end()) continue;
            for (size_t j : it->second) {
              if (j <= i) continue;
              double d2 = 0.0;
              for (int k = 0; k < 3; ++k) d2 += double(mid[i][k] - mid[j][k]) * double(mid[i][k] - mid[j][k]);
              if (d2 <= r2) uf.join(i, j);
            }
          }
    }
  }
  // Groups numbered by their closest finding (findings are sorted).
  std::unordered_map<size_t, int> group_of_root;
  for (size_t i = 0; i < n; ++i) {
    const size_t root = uf.find(i);
    auto [it, fresh] = group_of_root.try_emplace(root, int(out.groups.size()));
    if (fresh) {
      FindingGroup g;
      g.id = int(out.groups.size()) + 1;
      g.min_distance_m = out.findings[i].distance_m;
      out.groups.push_back(std::move(g));
    }
    out.findings[i].group = it->second;
    out.groups[size_t(it->second)].findings.push_back(i);
  }
  for (FindingGroup& g : out.groups) {
    protocol::Vec3 c{0, 0, 0};
    for (size_t i : g.findings) {
      const protocol::Vec3 m = midpoint(out.findings[i]);
      for (int k = 0; k < 3; ++k) c[k] += m[k] / float(g.findings.size());
      g.objects.push_back(out.findings[i].a);
      g.objects.push_back(out.findings[i].b);
    }
    std::sort(g.objects.begin(), g.objects.end());
    g.objects.erase(std::unique(g.objects.begin(), g.objects.end()), g.objects.end());
    g.center = c;
    g.name = group_name(out, g);
  }
  return out;
}

void apply_previous(Findings& fs, const std::string& text, const std::string& what) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("pairs") || !j["pairs"].is_array())
    throw Error(Error::Kind::Usage, what + ": not a clearance report (expected a JSON object with \"pairs\")");
  std::map<std::string, const nlohmann::json*> before;
  for (const auto& p : j["pairs"]) {
    if (!p.is_object() || !p.contains("object_names") || !p["object_names"].is_array() ||
        p["object_names"].size() != 2 || !p["object_names"][0].is_string() || !p["object_names"][1].is_string())
      throw Error(Error::Kind::Usage, what + ": a pair without \"object_names\": [a, b]");
    if (p.value("status", std::string()) == "resolved") continue;  // resolved before: not carried again
    before[pair_key(p["object_names"][0].get<std::string>(), p["object_names"][1].get<std::string>())] = &p;
  }
  for (Finding& f : fs.findings) {
    auto it = before.find(pair_key(f.name_a, f.name_b));
    f.status = it == before.end() ? "new" : "active";
    if (it != before.end()) before.erase(it);
  }
  for (const auto& [key, p] : before) {
    Finding f;
    const auto& ids = (*p).value("objects", nlohmann::json::array());
    if (ids.is_array() && ids.size() == 2 && ids[0].is_number_unsigned() && ids[1].is_number_unsigned())
      f.a = ids[0].get<uint32_t>(), f.b = ids[1].get<uint32_t>();
    f.name_a = (*p)["object_names"][0].get<std::string>();
    f.name_b = (*p)["object_names"][1].get<std::string>();
    const auto& src = (*p).value("object_source_ids", nlohmann::json::array());
    if (src.is_array() && src.size() == 2 && src[0].is_string() && src[1].is_string())
      f.source_a = src[0].get<std::string>(), f.source_b = src[1].get<std::string>();
    f.distance_m = (*p).value("distance_m", 0.0f);
    if (p->contains("witness_a")) f.witness_a = vec_of((*p)["witness_a"]);
    if (p->contains("witness_b")) f.witness_b = vec_of((*p)["witness_b"]);
    f.kind = (*p).value("kind", std::string("clearance"));
    f.group = -1;
    f.status = "resolved";
    fs.findings.push_back(std::move(f));
  }
}

std::string findings_json(const Findings& fs) {
  ordered_json pairs = ordered_json::array();
  for (const Finding& f : fs.findings) {
    ordered_json p;
    p["objects"] = {f.a, f.b};
    p["object_names"] = {f.name_a, f.name_b};
    p["object_source_ids"] = {f.source_a, f.source_b};  // IFC GlobalId / STEP product path, "" unknown
    p["distance_m"] = f.distance_m;
    p["witness_a"] = vec_json(f.witness_a);
    p["witness_b"] = vec_json(f.witness_b);
    p["kind"] = f.kind;
    p["group"] = f.group >= 0 ? ordered_json(fs.groups[size_t(f.group)].id) : ordered_json(nullptr);
    p["status"] = f.status;
    pairs.push_back(std::move(p));
  }
  ordered_json groups = ordered_json::array();
  for (const FindingGroup& g : fs.groups) {
    ordered_json jg;
    jg["id"] = g.id;
    jg["name"] = g.name;
    jg["objects"] = g.objects;
    jg["pairs"] = g.findings.size();
    jg["min_distance_m"] = g.min_distance_m;
    jg["center"] = vec_json(g.center);
    groups.push_back(std::move(jg));
  }
  ordered_json j;
  j["threshold_m"] = fs.threshold_m;
  j["touching_m"] = fs.touching_m;
  j["group_radius_m"] = fs.group_radius_m;
  j["pairs"] = std::move(pairs);
  j["groups"] = std::move(groups);
  j["complete"] = fs.complete;
  j["cancelled"] = fs.cancelled;
  // Exact on the package's geometry to float rounding; against the source
  // model within both objects' quantisation bounds (docs/architecture.md §10).
  j["exact"] = true;
  j["error_bound_m"] = fs.error_bound_m;
  const auto stats = nlohmann::ordered_json::parse(fs.stats_json, nullptr, false);
  if (!stats.is_discarded()) j["stats"] = stats;
  return j.dump(2);
}

std::string findings_csv(const Findings& fs) {
  std::ostringstream s;
  s.precision(9);
  s << "group,status,kind,distance_m,object_a,object_b,name_a,name_b,"
       "witness_a_x,witness_a_y,witness_a_z,witness_b_x,witness_b_y,witness_b_z\n";
  for (const Finding& f : fs.findings) {
    s << (f.group >= 0 ? std::to_string(fs.groups[size_t(f.group)].id) : std::string()) << ',' << f.status << ','
      << f.kind << ',' << f.distance_m << ',' << f.a << ',' << f.b << ',' << detail::csv_quote(f.name_a) << ','
      << detail::csv_quote(f.name_b);
    for (const protocol::Vec3* v : {&f.witness_a, &f.witness_b})
      for (int k = 0; k < 3; ++k) s << ',' << (*v)[k];
    s << '\n';
  }
  return s.str();
}

void write_findings(const std::filesystem::path& dir, const Findings& fs) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  try {
    vgr::write_file_atomic(dir / "clearance.json", findings_json(fs) + "\n");
    vgr::write_file_atomic(dir / "clearance.csv", findings_csv(fs));
  } catch (const std::exception& e) {
    throw Error(Error::Kind::Io, e.what());
  }
}

}  // namespace client
