// Out-of-core closest-point queries (point_queries.hpp).
#include "point_queries.hpp"

#include <vgr/culling.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace vgr {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr size_t kBatchPoints = 2048;

// A unit's transform as the queries use it: object space when it is a
// similarity (rotation, translation, uniform scale s), else world space.
struct UnitTransform {
  glm::mat4 model{1.0f};
  glm::mat4 inverse{1.0f};
  float scale = 1.0f;      // s; 0 = not a similarity
};

UnitTransform unit_transform(const glm::mat4& model) {
  UnitTransform t;
  t.model = model;
  t.inverse = glm::inverse(model);
  const glm::vec3 c0(model[0]), c1(model[1]), c2(model[2]);
  const float s = glm::length(c0);
  const float tol = 1e-5f * s;
  const bool similar = s > 0.0f && std::abs(glm::length(c1) - s) <= tol && std::abs(glm::length(c2) - s) <= tol &&
                       std::abs(glm::dot(c0, c1)) <= tol * s && std::abs(glm::dot(c0, c2)) <= tol * s &&
                       std::abs(glm::dot(c1, c2)) <= tol * s && model[0][3] == 0.0f && model[1][3] == 0.0f &&
                       model[2][3] == 0.0f && model[3][3] == 1.0f;
  t.scale = similar ? s : 0.0f;
  return t;
}

struct Best {
  float distance = kInf;  // world metres
  uint32_t object_id = 0;
  glm::vec3 closest{std::numeric_limits<float>::quiet_NaN()};
};

struct QueryState {
  const UnitBvh* bvh = nullptr;
  glm::vec3 p{0.0f};  // object space
  bool found = false;
  glm::vec3 q{0.0f};
};

bool closest_point_callback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<QueryState*>(args->userPtr);
  glm::vec3 a, b, c;
  s->bvh->triangle(args->primID, a, b, c);
  const glm::vec3 q = ssdf::closest_point_on_triangle(s->p, a, b, c);
  const float d = glm::length(q - s->p);
  if (d < args->query->radius) {
    args->query->radius = d;
    s->q = q;
    s->found = true;
    return true;
  }
  return false;
}

// The nearest point of unit `bvh` (object id `object`) to world point p,
// if closer than best.distance (strictly: ties keep the earlier unit).
void query_unit(const UnitBvh& bvh, const UnitTransform& x, uint32_t object, const glm::vec3& p, Best& best) {
  if (bvh.triangle_count == 0) return;
  if (x.scale > 0.0f) {
    QueryState s;
    s.bvh = &bvh;
    s.p = glm::vec3(x.inverse * glm::vec4(p, 1.0f));
    RTCPointQuery q;
    q.x = s.p.x;
    q.y = s.p.y;
    q.z = s.p.z;
    q.time = 0.0f;
    q.radius = std::isfinite(best.distance) ? best.distance / x.scale : kInf;
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    rtcPointQuery(bvh.scene.get(), &q, &ctx, closest_point_callback, &s);
    if (!s.found) return;
    const glm::vec3 w = glm::vec3(x.model * glm::vec4(s.q, 1.0f));
    const float d = glm::length(s.q - s.p) * x.scale;
    if (d < best.distance) best = {d, object, w};
    return;
  }
  // Not a similarity: every triangle in world space.
  for (uint32_t t = 0; t < bvh.triangle_count; ++t) {
    glm::vec3 a, b, c;
    bvh.triangle(t, a, b, c);
    a = glm::vec3(x.model * glm::vec4(a, 1.0f));
    b = glm::vec3(x.model * glm::vec4(b, 1.0f));
    c = glm::vec3(x.model * glm::vec4(c, 1.0f));
    const glm::vec3 q = ssdf::closest_point_on_triangle(p, a, b, c);
    const float d = glm::length(q - p);
    if (d < best.distance) best = {d, object, q};
  }
}

uint32_t expand_bits(uint32_t v) {
  v = (v * 0x00010001u) & 0xFF0000FFu;
  v = (v * 0x00000101u) & 0x0F00F00Fu;
  v = (v * 0x00000011u) & 0xC30C30C3u;
  v = (v * 0x00000005u) & 0x49249249u;
  return v;
}

// Which units a query may reach, and their boxes: the rest-pose hierarchy
// for static chunks, the rest ("loose": moved chunks, deformables) one by one.
class UnitIndex {
 public:
  UnitIndex(const RenderUnits& units, std::span<const uint32_t> environment) : units_(units) {
    const Manifest& m = units.package.manifest();
    std::vector<uint8_t> allowed_object(m.objects.size() + 1, environment.empty() ? 1 : 0);
    for (uint32_t id : environment)
      if (id >= 1 && id <= m.objects.size()) allowed_object[id] = 1;
    allowed_.assign(units.count(), 0);
    for (uint32_t u = 0; u < units.count(); ++u) {
      const bool deformable_chunk = units.is_chunk(u) && units.state.chunk_is_deformable(u);
      allowed_[u] = !deformable_chunk && allowed_object[units.object(u)];
    }
    use_hierarchy_ = !m.hierarchy.empty();
    const ChunkBounds& b = units.state.chunk_bounds();
    for (uint32_t u = 0; u < units.count(); ++u) {
      if (!allowed_[u]) continue;
      if (!use_hierarchy_ || !units.is_chunk(u) || b.moved[u]) loose_.push_back(u);
    }
  }

  float box_distance(uint32_t u, const glm::vec3& p) const { return std::sqrt(distance_squared(units_.box(u), p)); }

  // Whether a query skipping object `exclude` (0 = none) may reach unit u.
  bool reachable(uint32_t u, uint32_t exclude) const { return allowed_[u] && units_.object(u) != exclude; }

  // The reachable unit with the nearest box (ties: smaller index); none: -1.
  int64_t nearest(const glm::vec3& p, uint32_t exclude) const {
    float best = kInf;
    int64_t best_unit = -1;
    auto consider = [&](uint32_t u) {
      if (units_.object(u) == exclude) return;
      const float d = box_distance(u, p);
      if (d < best || (d == best && int64_t(u) < best_unit)) {
        best = d;
        best_unit = u;
      }
    };
    for (uint32_t u : loose_) consider(u);
    if (use_hierarchy_) {
      const Manifest& m = units_.package.manifest();
      const ChunkBounds& b = units_.state.chunk_bounds();
      using Item = std::pair<float, int32_t>;
      std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
      open.push({std::sqrt(distance_squared(m.hierarchy[0].bounds, p)), 0});
      while (!open.empty()) {
        auto [d, ni] = open.top();
        open.pop();
        if (d > best) break;
        const HierarchyNode& n = m.hierarchy[size_t(ni)];
        if (n.leaf()) {
          for (uint32_t k = n.first; k < n.first + n.count; ++k) {
            const uint32_t c = m.leaf_chunks[k];
            if (allowed_[c] && !b.moved[c]) consider(c);
          }
        } else {
          open.push({std::sqrt(distance_squared(m.hierarchy[size_t(n.left)].bounds, p)), n.left});
          open.push({std::sqrt(distance_squared(m.hierarchy[size_t(n.right)].bounds, p)), n.right});
        }
      }
    }
    return best_unit;
  }

  // Every reachable unit whose box is within `radius` of p (<=: ties reach).
  void within(const glm::vec3& p, float radius, uint32_t exclude, std::vector<uint32_t>& out) const {
    for (uint32_t u : loose_)
      if (units_.object(u) != exclude && box_distance(u, p) <= radius) out.push_back(u);
    if (!use_hierarchy_) return;
    const Manifest& m = units_.package.manifest();
    const ChunkBounds& b = units_.state.chunk_bounds();
    std::vector<int32_t> stack{0};
    while (!stack.empty()) {
      const HierarchyNode& n = m.hierarchy[size_t(stack.back())];
      stack.pop_back();
      if (std::sqrt(distance_squared(n.bounds, p)) > radius) continue;
      if (n.leaf()) {
        for (uint32_t k = n.first; k < n.first + n.count; ++k) {
          const uint32_t c = m.leaf_chunks[k];
          if (reachable(c, exclude) && !b.moved[c] && box_distance(c, p) <= radius) out.push_back(c);
        }
      } else {
        stack.push_back(n.left);
        stack.push_back(n.right);
      }
    }
  }

 private:
  const RenderUnits& units_;
  std::vector<uint8_t> allowed_;
  std::vector<uint32_t> loose_;
  bool use_hierarchy_ = false;
};

}  // namespace

std::vector<ssdf::PointQueryResult> query_points_out_of_core(
    RayScene& scene, const RenderUnits& units, std::span<const glm::vec3> points, float max_distance,
    std::span<const uint32_t> exclude_objects, std::span<const uint32_t> environment,
    const std::function<void(const std::vector<uint32_t>&)>& ensure_bvhs, PointQueryStats& stats) {
  std::vector<ssdf::PointQueryResult> out(points.size());
  if (points.empty()) return out;
  if (exclude_objects.size() > 1 && exclude_objects.size() != points.size())
    throw std::invalid_argument("point queries: " + std::to_string(exclude_objects.size()) +
                                " excluded objects for " + std::to_string(points.size()) + " points");
  auto exclude = [&](uint32_t i) -> uint32_t {
    return exclude_objects.empty() ? 0u : exclude_objects[exclude_objects.size() == 1 ? 0 : i];
  };
  const UnitIndex index(units, environment);

  // Morton order over the scene's bounds: a batch's points are near each
  // other, so their units are few and shared.
  const Aabb& sb = units.package.manifest().bounds;
  const glm::vec3 extent = glm::max(sb.max - sb.min, glm::vec3(1e-6f));
  std::vector<std::pair<uint32_t, uint32_t>> order(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const glm::vec3 t = glm::clamp((points[i] - sb.min) / extent, glm::vec3(0.0f), glm::vec3(1.0f)) * 1023.0f;
    const uint32_t code = (expand_bits(uint32_t(t.x)) << 2) | (expand_bits(uint32_t(t.y)) << 1) | expand_bits(uint32_t(t.z));
    order[i] = {code, uint32_t(i)};
  }
  std::sort(order.begin(), order.end());

  // The transforms of the units reached (a map, not one slot per unit of
  // the scene: a query reaches few of 10^5 units, and a repeat query must
  // not pay for the rest). Filled between the parallel phases only.
  std::unordered_map<uint32_t, UnitTransform> transforms;
  auto prepare = [&](std::vector<uint32_t>& needed) {
    std::sort(needed.begin(), needed.end());
    needed.erase(std::unique(needed.begin(), needed.end()), needed.end());
    ensure_bvhs(needed);
    for (uint32_t u : needed)
      if (!transforms.count(u)) {
        transforms.emplace(u, unit_transform(units.state.transform(units.object(u))));
        ++stats.units_reached;
      }
  };

  for (size_t first = 0; first < order.size(); first += kBatchPoints) {
    const size_t n = std::min(kBatchPoints, order.size() - first);
    scene.begin_frame();
    ++stats.batches;
    std::vector<Best> best(n);
    std::vector<int64_t> nearest(n, -1);
    // Round 1: the nearest box's unit bounds the search.
    tbb::parallel_for(size_t(0), n, [&](size_t k) {
      const uint32_t i = order[first + k].second;
      nearest[k] = index.nearest(points[i], exclude(i));
    });
    std::vector<uint32_t> needed;
    for (int64_t u : nearest)
      if (u >= 0) needed.push_back(uint32_t(u));
    prepare(needed);
    for (size_t k = 0; k < n; ++k) best[k].distance = max_distance;
    tbb::parallel_for(size_t(0), n, [&](size_t k) {
      if (nearest[k] < 0) return;
      const uint32_t u = uint32_t(nearest[k]);
      if (const UnitBvh* bvh = scene.find(u))
        query_unit(*bvh, transforms.at(u), units.object(u), points[order[first + k].second], best[k]);
    });
    stats.unit_queries += needed.empty() ? 0 : n;
    // Round 2: every other unit whose box is within the bound.
    std::vector<std::vector<uint32_t>> candidates(n);
    tbb::parallel_for(size_t(0), n, [&](size_t k) {
      if (nearest[k] < 0) return;
      const uint32_t i = order[first + k].second;
      index.within(points[i], best[k].distance, exclude(i), candidates[k]);
      std::sort(candidates[k].begin(), candidates[k].end(), [&](uint32_t a, uint32_t b) {
        const glm::vec3& p = points[order[first + k].second];
        const float da = index.box_distance(a, p), db = index.box_distance(b, p);
        return da != db ? da < db : a < b;
      });
      candidates[k].erase(std::remove(candidates[k].begin(), candidates[k].end(), uint32_t(nearest[k])),
                          candidates[k].end());
    });
    needed.clear();
    for (const auto& c : candidates) needed.insert(needed.end(), c.begin(), c.end());
    prepare(needed);
    tbb::parallel_for(size_t(0), n, [&](size_t k) {
      const glm::vec3& p = points[order[first + k].second];
      for (uint32_t u : candidates[k]) {
        if (index.box_distance(u, p) > best[k].distance) break;  // sorted by box distance
        if (const UnitBvh* bvh = scene.find(u)) query_unit(*bvh, transforms.at(u), units.object(u), p, best[k]);
      }
    });
    for (const auto& c : candidates) stats.unit_queries += c.size();
    for (size_t k = 0; k < n; ++k) {
      ssdf::PointQueryResult& r = out[order[first + k].second];
      if (best[k].object_id == 0) continue;  // nothing within max_distance
      r.distance = best[k].distance;
      r.object_id = best[k].object_id;
      r.closest = best[k].closest;
    }
  }
  return out;
}

}  // namespace vgr
