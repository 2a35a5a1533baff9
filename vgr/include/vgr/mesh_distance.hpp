// vgr/mesh_distance.hpp — exact minimum distance between triangle meshes, with
// both witness points: the narrow phase of the model-wide clearance analysis
// (vgr/clearance.hpp, docs/architecture.md §10). Pure CPU, no GL.
//
//   triangle_distance()  closest points of two triangles (the 6 vertex-face
//                        and 9 edge-edge candidates of Ericson, "Real-Time
//                        Collision Detection" §5.1, plus an edge-face crossing
//                        test that makes crossing triangles distance 0), in
//                        double precision
//   TriangleBvh          a binary AABB tree over world-space triangles
//   mesh_distance()      dual-tree descent of two BVHs, pruned by the best
//                        distance found so far
//
// Ties are broken by the triangle indices (lowest (tri_a, tri_b) wins), so
// the witness points do not depend on traversal order or threading.
#pragma once

#include <vgr/format/package.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace vgr {

struct TrianglePairDistance {
  double distance = std::numeric_limits<double>::infinity();
  glm::dvec3 on_a{0.0}, on_b{0.0};  // closest points; equal when the triangles touch or cross
  bool crossing = false;             // an edge of one passes through the other (distance 0)
};

// Exact closest points of triangles a and b (degenerate triangles included:
// they reduce to segments or points).
TrianglePairDistance triangle_distance(const glm::dvec3 a[3], const glm::dvec3 b[3]);

// Whether a and b cross each other by more than `depth`: they intersect, and
// each has vertices farther than `depth` on both sides of the other's plane.
// Faces that only touch (coplanar contact, a face resting on another, a
// crossing shallower than the geometry's own error) do not penetrate.
bool triangles_penetrate(const glm::dvec3 a[3], const glm::dvec3 b[3], double depth);

// A BVH over triangles given in one (world) space. Leaves hold up to
// kLeafTriangles triangles; triangles are stored in leaf order with their
// original index, which is what MeshDistance reports.
class TriangleBvh {
 public:
  static constexpr uint32_t kLeafTriangles = 4;
  struct Node {
    glm::vec3 min;
    uint32_t first = 0;  // leaf: first triangle slot; inner: left child (right = left + 1)
    glm::vec3 max;
    uint32_t count = 0;  // leaf: triangles (> 0); inner: 0
    bool leaf() const { return count != 0; }
  };

  TriangleBvh() = default;
  // positions: xyz per vertex (world space); indices: 3 per triangle.
  // Triangles with an index out of range throw std::invalid_argument.
  TriangleBvh(std::span<const float> positions, std::span<const uint32_t> indices);

  bool empty() const { return nodes_.empty(); }
  size_t triangle_count() const { return original_.size(); }
  Aabb bounds() const;
  uint64_t bytes() const;  // memory held
  const std::vector<Node>& nodes() const { return nodes_; }
  // Vertex k (0..2) of stored triangle slot s, and its original index.
  glm::dvec3 vertex(uint32_t slot, int k) const {
    const float* p = &corners_[size_t(slot) * 9 + size_t(k) * 3];
    return {p[0], p[1], p[2]};
  }
  uint32_t original_index(uint32_t slot) const { return original_[slot]; }

 private:
  std::vector<Node> nodes_;         // node 0 is the root
  std::vector<float> corners_;      // 9 floats per triangle slot
  std::vector<uint32_t> original_;  // slot -> triangle index in the input
};

// The closest pair of triangles between two meshes found so far.
struct MeshDistance {
  double distance = std::numeric_limits<double>::infinity();  // also the search bound
  glm::dvec3 on_a{0.0}, on_b{0.0};
  uint32_t tri_a = 0, tri_b = 0;    // original triangle indices
  bool found = false;               // a pair at or below the initial bound was found
  bool penetrating = false;         // some triangle pair crosses deeper than the depth asked for
  uint64_t triangle_pairs = 0;      // exact tests run (a cost figure)
};

// Lowers `best` to the minimum distance between a and b if that is at most
// best.distance (pairs farther than the bound are never examined). With
// penetration_depth >= 0, a crossing deeper than it (triangles_penetrate)
// sets best.penetrating and ends the search: the pair is a hard clash, and
// its witnesses are a point of that crossing.
void mesh_distance(const TriangleBvh& a, const TriangleBvh& b, double penetration_depth, MeshDistance& best);

// Squared distance between two boxes (0 when they overlap).
double box_distance_squared(const glm::vec3& amin, const glm::vec3& amax, const glm::vec3& bmin,
                            const glm::vec3& bmax);

}  // namespace vgr
