// closest_point_on_triangle (ssdf/reference/groundtruth.hpp): Ericson,
// Real-Time Collision Detection (2005) §5.1.5.
#include <ssdf/reference/groundtruth.hpp>

#include <algorithm>
#include <cmath>

namespace ssdf {

glm::vec3 closest_point_on_triangle(const glm::vec3& p, const glm::vec3& a, const glm::vec3& b,
                                    const glm::vec3& c) {
  // Ericson, Real-Time Collision Detection (2005), ClosestPtPointTriangle:
  // test the Voronoi regions of a, b, c, then of the edges, else the face.
  const glm::vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0.0f && d2 <= 0.0f) return a;
  const glm::vec3 bp = p - b;
  const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0.0f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) {
    const float v = d1 / (d1 - d3);
    return a + v * ab;
  }
  const glm::vec3 cp = p - c;
  const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0.0f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) {
    const float w = d2 / (d2 - d6);
    return a + w * ac;
  }
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) {
    const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return b + w * (c - b);
  }
  const float sum = va + vb + vc;
  if (!(sum != 0.0f) || !std::isfinite(sum)) {
    // Degenerate (zero-area) triangle that fell through every region test:
    // the nearest of its three edges.
    auto seg = [&](const glm::vec3& s0, const glm::vec3& s1) {
      glm::vec3 d = s1 - s0;
      float len2 = glm::dot(d, d);
      float t = len2 > 0.0f ? std::clamp(glm::dot(p - s0, d) / len2, 0.0f, 1.0f) : 0.0f;
      return s0 + t * d;
    };
    glm::vec3 q[3] = {seg(a, b), seg(b, c), seg(c, a)};
    int best = 0;
    float bd = glm::dot(p - q[0], p - q[0]);
    for (int i = 1; i < 3; ++i) {
      float d = glm::dot(p - q[i], p - q[i]);
      if (d < bd) { bd = d; best = i; }
    }
    return q[best];
  }
  const float denom = 1.0f / sum;
  const float v = vb * denom, w = vc * denom;
  return a + ab * v + ac * w;
}

}  // namespace ssdf
