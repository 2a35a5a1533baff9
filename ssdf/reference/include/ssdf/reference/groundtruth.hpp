// ssdf/reference/groundtruth.hpp — geometric ground truth on the CPU with Embree 3
// (docs/architecture.md §2 "Geometric exact", §4).
//
// The same quantities the screen-space kernels approximate, computed over the
// true triangles instead of the A-buffer's fragments:
//   * the visible point p(x) and its object A(x) come from a primary ray
//     through the pixel centre of the same camera model (ViewParams::
//     view_position(), pixel (x + guard, y + guard) of the guarded buffer),
//     clipped to [near, far] in linear view depth like the rasteriser;
//   * distance  d(x) = min |q - p(x)| over points q on triangles of objects
//     != A(x) (and in the environment set, if one is given): rtcPointQuery
//     with a closest-point callback (Ericson, Real-Time Collision Detection,
//     §5.1.5) that skips A's primitives and shrinks the radius;
//   * directed  the first hit of another object along the face normal of the
//     visible triangle turned towards the camera (or the minimum over Halton
//     directions in a cone around it);
//   * xray      the first hit of another object on the continued view ray,
//     measured from p; xray-back measures from the point where the ray leaves
//     A (its next back-facing hit behind p), or from p if A has no back face
//     on that ray (an open sheet is its own back side).
// Results >= D are clear (+inf, id 0); no surface, or a visible object outside
// the query set, is NaN (id 0) — the conventions of ssdf/kernels.hpp.
//
// Units: metres; world space is right-handed, +Y up. Images are width x
// height camera pixels in GL row order (row 0 = bottom), the layout of
// DistanceKernels::read_distance()/read_nearest_id(), so tests compare pixel by
// pixel. No GL: this header needs neither a context nor a GPU.
//
// Threading: build (add_mesh/commit) on one thread; after commit() every const
// member may be called from any number of threads. render() and
// query_points() parallelise internally (Embree's BVH build uses its own TBB
// pool on all cores; the per-pixel work runs on std::threads over rows).
#pragma once

#include <ssdf/camera.hpp>
#include <ssdf/kernels.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <vector>

namespace ssdf {

class GroundTruthError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Closest point on triangle (a, b, c) to p (Ericson 2005, §5.1.5: Voronoi
// regions of vertices, edges, face, in that order). Exact up to float
// rounding; degenerate triangles return a point on their segment/vertex.
glm::vec3 closest_point_on_triangle(const glm::vec3& p, const glm::vec3& a, const glm::vec3& b,
                                    const glm::vec3& c);

// The directed truth's ray directions in the frame of the face normal
// (z = the normal turned towards the camera): the normal alone, or with
// params.directed_cone params.samples Halton(2,3) directions spread
// uniformly over the spherical cap of params.cone_half_angle_deg, index 0
// the axis itself (so the cone is never worse than the normal alone).
std::vector<glm::vec3> directed_directions(const KernelParams& params);

// Orthonormal basis (t, b) completing unit n (Duff et al. 2017, "Building an
// Orthonormal Basis, Revisited", JCGT 6(1)): a local direction l maps to
// l.x t + l.y b + l.z n.
void orthonormal_basis(const glm::vec3& n, glm::vec3& t, glm::vec3& b);

struct PointQueryResult {
  float distance = std::numeric_limits<float>::infinity();  // metres; +inf: nothing within max_distance
  uint32_t object_id = 0;                                   // 0 = none
  glm::vec3 closest{std::numeric_limits<float>::quiet_NaN()};  // world space
};

struct GroundTruthImage {
  int width = 0, height = 0;        // camera pixels
  std::vector<float> distance;      // metres; +inf clear; NaN no surface / not queried
  std::vector<uint32_t> nearest_id; // 0 = none
  std::vector<float> visible_depth; // linear view depth of p(x); +inf no surface
  std::vector<uint32_t> visible_id; // A(x); 0 = no surface
  double ms = 0.0;                  // wall time of render()
};

// Move-only owner of an Embree device + scene. Destroy from any thread once
// no query is running.
class GroundTruthScene {
 public:
  // threads: Embree build threads (0 = all cores). dynamic: a two-level BVH
  // (Embree scene quality LOW, one BVH per mesh) so that update_mesh() +
  // commit() redo only the meshes that changed — a refit for meshes added
  // refittable — instead of the whole scene; static scenes keep the single
  // high-quality BVH (faster queries).
  explicit GroundTruthScene(int threads = 0, bool dynamic = false);
  ~GroundTruthScene();
  GroundTruthScene(GroundTruthScene&&) noexcept;
  GroundTruthScene& operator=(GroundTruthScene&&) noexcept;
  GroundTruthScene(const GroundTruthScene&) = delete;
  GroundTruthScene& operator=(const GroundTruthScene&) = delete;

  // Adds a triangle mesh of object `object_id` (>= 1): positions xyz in object
  // space, triangle-list indices, `model` object -> world (applied now; the
  // scene stores world-space vertices). Several meshes (chunks) may share an
  // id. Throws std::invalid_argument (id 0, index out of range, indices not a
  // multiple of 3, non-finite position) and GroundTruthError after commit().
  // Returns the mesh's handle for update_mesh (kNoMesh for a mesh without
  // triangles, which is skipped). refittable: its vertices will move with a
  // fixed topology (rigidly moving or deforming objects): Embree refits its
  // BVH on update (RTC_BUILD_QUALITY_REFIT; dynamic scenes only).
  static constexpr uint32_t kNoMesh = 0xffffffffu;
  uint32_t add_mesh(uint32_t object_id, std::span<const float> positions, std::span<const uint32_t> indices,
                    const glm::mat4& model = glm::mat4(1.0f), bool refittable = false);
  // Dynamic scenes, after commit(): new object-space positions (same vertex
  // count: the topology is unchanged) and object -> world transform of mesh
  // `mesh`. Queries need commit() again, which refits (refittable meshes) or
  // rebuilds only the updated meshes' BVHs and the top level. Throws
  // GroundTruthError on a static scene, std::invalid_argument for an unknown
  // mesh, a different vertex count or a non-finite position (the mesh is
  // left unchanged).
  void update_mesh(uint32_t mesh, std::span<const float> positions, const glm::mat4& model);
  bool dynamic() const;
  // Builds the BVH. Throws GroundTruthError with Embree's message on failure.
  void commit();
  bool committed() const;

  uint64_t triangle_count() const;
  size_t mesh_count() const;

  // Per-pixel ground truth for `params.kernel`: Random, Halton, ExactImage
  // and Grid all estimate the distance d(x); Directed uses
  // params.directed_cone / samples (cone directions) / cone_half_angle_deg;
  // XRay, XRayBack as above. params.radius_m is D; query_set and
  // environment_set as in the kernels. threads 0 = all cores.
  GroundTruthImage render(const ViewParams& view, const KernelParams& params, int threads = 0) const;

  // World-space closest points: for each point the nearest point on any
  // triangle within max_distance (+inf = unbounded), skipping object
  // `exclude_object` (0 = none) and, if `environment` is non-empty, every
  // object not in it. Exact (closest point on triangle in float).
  std::vector<PointQueryResult> query_points(std::span<const glm::vec3> points,
                                             float max_distance = std::numeric_limits<float>::infinity(),
                                             uint32_t exclude_object = 0,
                                             std::span<const uint32_t> environment = {}, int threads = 0) const;

  // The primary ray of camera pixel (x, y) (GL row order): the first surface
  // with linear view depth in [near, far]. Returns false if none. depth is the
  // linear view depth, point the world-space hit, normal the unit face normal
  // turned towards the camera (world space).
  bool trace_visible(const ViewParams& view, int x, int y, float& depth, uint32_t& object_id, glm::vec3& point,
                     glm::vec3& normal) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ssdf
