#include <vgr/culling.hpp>

#include <algorithm>

namespace vgr {

Frustum::Frustum(const glm::mat4& m) {
  // Rows of the matrix (glm is column-major: m[col][row]).
  auto row = [&](int r) { return glm::vec4(m[0][r], m[1][r], m[2][r], m[3][r]); };
  const glm::vec4 r0 = row(0), r1 = row(1), r2 = row(2), r3 = row(3);
  planes_[0] = r3 + r0;  // left
  planes_[1] = r3 - r0;  // right
  planes_[2] = r3 + r1;  // bottom
  planes_[3] = r3 - r1;  // top
  planes_[4] = r3 + r2;  // near (OpenGL clip z >= -w)
  planes_[5] = r3 - r2;  // far
  for (glm::vec4& p : planes_) p /= glm::length(glm::vec3(p));
}

Frustum::Side Frustum::classify(const Aabb& box) const {
  if (box.empty()) return Side::Outside;
  bool inside = true;
  for (const glm::vec4& p : planes_) {
    const glm::vec3 n(p);
    // The box corner farthest along the plane normal (p-vertex) and nearest (n-vertex).
    const glm::vec3 far_corner = glm::mix(box.min, box.max, glm::vec3(glm::greaterThanEqual(n, glm::vec3(0.0f))));
    const glm::vec3 near_corner = glm::mix(box.max, box.min, glm::vec3(glm::greaterThanEqual(n, glm::vec3(0.0f))));
    if (glm::dot(n, far_corner) + p.w < 0.0f) return Side::Outside;
    if (glm::dot(n, near_corner) + p.w < 0.0f) inside = false;
  }
  return inside ? Side::Inside : Side::Intersects;
}

ChunkBounds rest_chunk_bounds(const Manifest& m) {
  ChunkBounds b;
  b.world.resize(m.chunks.size());
  b.moved.assign(m.chunks.size(), 0);
  for (const ChunkInfo& c : m.chunks) b.world[c.index] = c.bounds.transformed(m.objects[c.object_id - 1].transform);
  return b;
}

float distance_squared(const Aabb& box, const glm::vec3& p) {
  const glm::vec3 d = glm::max(glm::max(box.min - p, p - box.max), glm::vec3(0.0f));
  return glm::dot(d, d);
}

std::vector<uint32_t> cull_chunks(const Manifest& m, const ChunkBounds& bounds, const Frustum& frustum,
                                  const glm::vec3& eye, float dilate_m, CullStats* stats) {
  CullStats local;
  std::vector<uint32_t> out;
  auto test_chunk = [&](uint32_t c) {
    ++local.chunks_tested;
    if (frustum.classify(bounds.world[c].dilated(dilate_m)) != Frustum::Side::Outside) out.push_back(c);
  };
  if (!m.hierarchy.empty()) {
    // Rest-pose hierarchy for chunks that have not moved. Hierarchy bounds
    // are rest-pose, so moved chunks are skipped here and tested below.
    std::vector<std::pair<int32_t, bool>> stack{{0, false}};  // node, fully inside
    while (!stack.empty()) {
      auto [ni, inside] = stack.back();
      stack.pop_back();
      const HierarchyNode& n = m.hierarchy[size_t(ni)];
      ++local.nodes_visited;
      if (!inside) {
        Frustum::Side side = frustum.classify(n.bounds.dilated(dilate_m));
        if (side == Frustum::Side::Outside) continue;
        inside = side == Frustum::Side::Inside;
      }
      if (n.leaf()) {
        for (uint32_t k = n.first; k < n.first + n.count; ++k) {
          uint32_t c = m.leaf_chunks[k];
          if (bounds.moved[c]) continue;
          if (inside) {
            ++local.chunks_tested;
            out.push_back(c);
          } else {
            test_chunk(c);
          }
        }
      } else {
        stack.push_back({n.right, inside});
        stack.push_back({n.left, inside});
      }
    }
  }
  for (uint32_t c = 0; c < bounds.moved.size(); ++c)
    if (bounds.moved[c]) test_chunk(c);

  std::vector<std::pair<float, uint32_t>> keyed;
  keyed.reserve(out.size());
  for (uint32_t c : out) keyed.push_back({distance_squared(bounds.world[c], eye), c});
  std::sort(keyed.begin(), keyed.end());
  for (size_t i = 0; i < keyed.size(); ++i) out[i] = keyed[i].second;
  local.chunks_in_frustum = uint32_t(out.size());
  if (stats) *stats = local;
  return out;
}

}  // namespace vgr
