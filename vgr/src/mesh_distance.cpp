// Exact triangle-triangle distance, a triangle BVH and the dual-tree descent
// (vgr/mesh_distance.hpp).
#include <vgr/mesh_distance.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace vgr {

namespace {

using glm::dvec3;

// Closest point of triangle abc to p (Ericson §5.1.5, Voronoi regions).
dvec3 closest_on_triangle(const dvec3& p, const dvec3& a, const dvec3& b, const dvec3& c) {
  const dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double den = d1 - d3;
    return den > 0.0 ? a + ab * (d1 / den) : a;
  }
  const dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double den = d2 - d6;
    return den > 0.0 ? a + ac * (d2 / den) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double den = (d4 - d3) + (d5 - d6);
    return den > 0.0 ? b + (c - b) * ((d4 - d3) / den) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {  // degenerate triangle: the closest of its three edges
    // (reached only for zero-area triangles, where the regions above can all
    // fail by rounding)
    dvec3 best = a;
    double bd = glm::dot(p - a, p - a);
    for (const dvec3& q : {b, c}) {
      const double d = glm::dot(p - q, p - q);
      if (d < bd) bd = d, best = q;
    }
    return best;
  }
  const double denom = 1.0 / sum;
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Closest points of segments p1q1 and p2q2 (Ericson §5.1.9).
void closest_segments(const dvec3& p1, const dvec3& q1, const dvec3& p2, const dvec3& q2, dvec3& c1, dvec3& c2) {
  const dvec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = glm::dot(d1, d1), e = glm::dot(d2, d2), f = glm::dot(d2, r);
  double s = 0.0, t = 0.0;
  constexpr double kTiny = 1e-300;
  if (a <= kTiny && e <= kTiny) {
    c1 = p1, c2 = p2;
    return;
  }
  if (a <= kTiny) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = glm::dot(d1, r);
    if (e <= kTiny) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = glm::dot(d1, d2), denom = a * e - b * b;
      s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + d1 * s;
  c2 = p2 + d2 * t;
}

// Where segment pq passes through the interior or boundary of triangle abc
// (not parallel to it): Moller-Trumbore with the parameter limited to the
// segment.
bool segment_crosses_triangle(const dvec3& p, const dvec3& q, const dvec3& a, const dvec3& b, const dvec3& c,
                              dvec3& hit) {
  const dvec3 dir = q - p, e1 = b - a, e2 = c - a;
  const dvec3 h = glm::cross(dir, e2);
  const double det = glm::dot(e1, h);
  const double scale = glm::length(dir) * glm::length(e1) * glm::length(e2);
  if (!(std::abs(det) > 1e-12 * scale)) return false;  // parallel (coplanar contact is found by the distances)
  const double inv = 1.0 / det;
  const dvec3 s = p - a;
  const double u = glm::dot(s, h) * inv;
  if (u < 0.0 || u > 1.0) return false;
  const dvec3 qv = glm::cross(s, e1);
  const double v = glm::dot(dir, qv) * inv;
  if (v < 0.0 || u + v > 1.0) return false;
  const double t = glm::dot(e2, qv) * inv;
  if (t < 0.0 || t > 1.0) return false;
  hit = p + dir * t;
  return true;
}

struct Candidate {
  double d2;
  dvec3 on_a, on_b;
};

}  // namespace

TrianglePairDistance triangle_distance(const dvec3 a[3], const dvec3 b[3]) {
  TrianglePairDistance out;
  dvec3 hit;
  for (int i = 0; i < 3; ++i) {
    if (segment_crosses_triangle(a[i], a[(i + 1) % 3], b[0], b[1], b[2], hit) ||
        segment_crosses_triangle(b[i], b[(i + 1) % 3], a[0], a[1], a[2], hit)) {
      out.distance = 0.0;
      out.on_a = out.on_b = hit;
      out.crossing = true;
      return out;
    }
  }
  Candidate best{std::numeric_limits<double>::infinity(), dvec3(0.0), dvec3(0.0)};
  auto consider = [&](const dvec3& pa, const dvec3& pb) {
    const dvec3 d = pa - pb;
    const double d2 = glm::dot(d, d);
    if (d2 < best.d2) best = {d2, pa, pb};
  };
  for (int i = 0; i < 3; ++i) {
    consider(a[i], closest_on_triangle(a[i], b[0], b[1], b[2]));
    consider(closest_on_triangle(b[i], a[0], a[1], a[2]), b[i]);
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      dvec3 ca, cb;
      closest_segments(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3], ca, cb);
      consider(ca, cb);
    }
  out.distance = std::sqrt(best.d2);
  out.on_a = best.on_a;
  out.on_b = best.on_b;
  return out;
}

bool triangles_penetrate(const dvec3 a[3], const dvec3 b[3], double depth) {
  // Each triangle reaches beyond the other's plane by more than depth on both
  // sides; then they must actually meet.
  auto straddles = [depth](const dvec3 t[3], const dvec3 o[3]) {
    const dvec3 n = glm::cross(o[1] - o[0], o[2] - o[0]);
    const double len = glm::length(n);
    if (!(len > 0.0)) return false;
    const dvec3 u = n / len;
    double lo = 0.0, hi = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double s = glm::dot(t[k] - o[0], u);
      lo = std::min(lo, s);
      hi = std::max(hi, s);
    }
    return lo < -depth && hi > depth;
  };
  if (!straddles(a, b) || !straddles(b, a)) return false;
  return triangle_distance(a, b).crossing;
}

double box_distance_squared(const glm::vec3& amin, const glm::vec3& amax, const glm::vec3& bmin,
                            const glm::vec3& bmax) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double gap = std::max({0.0, double(bmin[k]) - double(amax[k]), double(amin[k]) - double(bmax[k])});
    d2 += gap * gap;
  }
  return d2;
}

// ---- TriangleBvh -------------------------------------------------------------

TriangleBvh::TriangleBvh(std::span<const float> positions, std::span<const uint32_t> indices) {
  const size_t vertices = positions.size() / 3, tris = indices.size() / 3;
  if (tris == 0) return;
  std::vector<glm::vec3> centroid(tris);
  std::vector<Aabb> box(tris);
  for (size_t t = 0; t < tris; ++t) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = indices[t * 3 + size_t(k)];
      if (v >= vertices)
        throw std::invalid_argument("TriangleBvh: triangle " + std::to_string(t) + " names vertex " +
                                    std::to_string(v) + " of " + std::to_string(vertices));
      box[t].add(glm::vec3(positions[size_t(v) * 3], positions[size_t(v) * 3 + 1], positions[size_t(v) * 3 + 2]));
    }
    centroid[t] = box[t].center();
  }
  std::vector<uint32_t> order(tris);
  std::iota(order.begin(), order.end(), 0u);
  nodes_.reserve(2 * (tris / kLeafTriangles + 1));
  nodes_.emplace_back();
  // Median split on the longest axis of the centroid box: O(n log n), and a
  // tree that only depends on the input (deterministic witnesses).
  struct Work {
    uint32_t node, begin, end;
  };
  std::vector<Work> stack{{0, 0, uint32_t(tris)}};
  while (!stack.empty()) {
    const Work w = stack.back();
    stack.pop_back();
    Aabb bounds, cbox;
    for (uint32_t i = w.begin; i < w.end; ++i) {
      bounds.add(box[order[i]]);
      cbox.add(centroid[order[i]]);
    }
    nodes_[w.node].min = bounds.min;
    nodes_[w.node].max = bounds.max;
    const uint32_t n = w.end - w.begin;
    const glm::vec3 ext = cbox.extent();
    if (n <= kLeafTriangles || (ext.x <= 0.0f && ext.y <= 0.0f && ext.z <= 0.0f)) {
      nodes_[w.node].first = w.begin;
      nodes_[w.node].count = n;
      continue;
    }
    const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    const uint32_t mid = w.begin + n / 2;
    std::nth_element(order.begin() + w.begin, order.begin() + mid, order.begin() + w.end,
                     [&](uint32_t l, uint32_t r) {
                       return centroid[l][axis] < centroid[r][axis] || (centroid[l][axis] == centroid[r][axis] && l < r);
                     });
    const uint32_t left = uint32_t(nodes_.size());
    nodes_.emplace_back();
    nodes_.emplace_back();
    nodes_[w.node].first = left;
    nodes_[w.node].count = 0;
    stack.push_back({left + 1, mid, w.end});
    stack.push_back({left, w.begin, mid});
  }
  corners_.resize(tris * 9);
  original_.resize(tris);
  for (size_t s = 0; s < tris; ++s) {
    const uint32_t t = order[s];
    original_[s] = t;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = indices[size_t(t) * 3 + size_t(k)];
      for (int c = 0; c < 3; ++c) corners_[s * 9 + size_t(k) * 3 + size_t(c)] = positions[size_t(v) * 3 + size_t(c)];
    }
  }
  nodes_.shrink_to_fit();
}

Aabb TriangleBvh::bounds() const {
  if (nodes_.empty()) return {};
  return Aabb{nodes_[0].min, nodes_[0].max};
}

uint64_t TriangleBvh::bytes() const {
  return nodes_.capacity() * sizeof(Node) + corners_.capacity() * sizeof(float) +
         original_.capacity() * sizeof(uint32_t);
}

// ---- dual-tree descent ----------------------------------------------------------

void mesh_distance(const TriangleBvh& a, const TriangleBvh& b, double penetration_depth, MeshDistance& best) {
  if (a.empty() || b.empty() || best.penetrating) return;
  const auto& na = a.nodes();
  const auto& nb = b.nodes();
  struct Pair {
    uint32_t ia, ib;
    double d2;
  };
  // Pairs whose boxes are as far as the best distance are still examined
  // (their triangles may tie, and ties are decided by triangle index): the
  // bound carries a relative slack far above the rounding of the two ways
  // the distance is computed, so the witnesses never depend on the bound a
  // caller started from.
  auto bound2 = [&] { return best.distance * best.distance * (1.0 + 1e-9); };
  auto pair_of = [&](uint32_t ia, uint32_t ib) {
    return Pair{ia, ib, box_distance_squared(na[ia].min, na[ia].max, nb[ib].min, nb[ib].max)};
  };
  std::vector<Pair> stack;
  stack.reserve(128);
  const Pair root = pair_of(0, 0);
  if (root.d2 > bound2()) return;
  stack.push_back(root);
  dvec3 ta[3], tb[3];
  while (!stack.empty()) {
    const Pair p = stack.back();
    stack.pop_back();
    if (p.d2 > bound2()) continue;  // equal stays: ties are decided by triangle index
    const TriangleBvh::Node& A = na[p.ia];
    const TriangleBvh::Node& B = nb[p.ib];
    if (A.leaf() && B.leaf()) {
      for (uint32_t i = A.first; i < A.first + A.count; ++i) {
        for (int k = 0; k < 3; ++k) ta[k] = a.vertex(i, k);
        for (uint32_t j = B.first; j < B.first + B.count; ++j) {
          for (int k = 0; k < 3; ++k) tb[k] = b.vertex(j, k);
          ++best.triangle_pairs;
          const TrianglePairDistance d = triangle_distance(ta, tb);
          const uint32_t oa = a.original_index(i), ob = b.original_index(j);
          const bool better = d.distance < best.distance ||
                              (d.distance == best.distance &&
                               (!best.found || oa < best.tri_a || (oa == best.tri_a && ob < best.tri_b)));
          if (d.crossing && penetration_depth >= 0.0 && triangles_penetrate(ta, tb, penetration_depth)) {
            best.distance = 0.0;
            best.on_a = d.on_a;
            best.on_b = d.on_b;
            best.tri_a = oa;
            best.tri_b = ob;
            best.found = true;
            best.penetrating = true;
            return;
          }
          if (better) {
            best.distance = d.distance;
            best.on_a = d.on_a;
            best.on_b = d.on_b;
            best.tri_a = oa;
            best.tri_b = ob;
            best.found = true;
          }
        }
      }
      continue;
    }
    // Descend the larger node (by box diagonal) unless it is a leaf; push the
    // farther child pair first so the nearer one is examined first and
    // tightens the bound.
    auto diag2 = [](const TriangleBvh::Node& n) {
      const glm::vec3 e = n.max - n.min;
      return double(glm::dot(e, e));
    };
    const bool split_a = !A.leaf() && (B.leaf() || diag2(A) >= diag2(B));
    Pair c0 = split_a ? pair_of(A.first, p.ib) : pair_of(p.ia, B.first);
    Pair c1 = split_a ? pair_of(A.first + 1, p.ib) : pair_of(p.ia, B.first + 1);
    if (c0.d2 > c1.d2) std::swap(c0, c1);
    if (c1.d2 <= bound2()) stack.push_back(c1);
    if (c0.d2 <= bound2()) stack.push_back(c0);
  }
}

}  // namespace vgr
