// Private to the factory generator: a deterministic RNG, a triangle-mesh
// builder with the primitives the hall is made of, and OpenSubdiv control
// cages of its smooth parts (car bodies, rounded robot links, pipe elbows,
// hoses, hoods). Everything here is pure geometry: no package, no I/O.
#pragma once

#include <vgr/format/dynamics.hpp>
#include <vgr/format/package.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace data_tools::factory {

// splitmix64 (Steele, Lea & Flood 2014; the seeding generator of
// xoshiro): our own so that a seed gives the same scene with every standard
// library — std::uniform_*_distribution's output is implementation-defined.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  // A generator for a sub-part, independent of how many numbers the parent
  // drew before: the key is mixed into the parent's *seed*, not its state.
  static Rng derive(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0);
  uint64_t next();
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double range(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  float rangef(float lo, float hi) { return float(range(lo, hi)); }
  uint32_t below(uint32_t n) { return n ? uint32_t(next() % n) : 0; }  // bias < 2^-32: irrelevant here
  bool chance(double p) { return uniform() < p; }

 private:
  uint64_t state_;
};

// Triangle list under construction (object space, metres).
struct Mesh {
  std::vector<float> positions;    // xyz per vertex
  std::vector<uint32_t> indices;   // 3 per triangle

  uint32_t vertex(const glm::vec3& p) {
    positions.insert(positions.end(), {p.x, p.y, p.z});
    return uint32_t(positions.size() / 3 - 1);
  }
  void tri(uint32_t a, uint32_t b, uint32_t c) { indices.insert(indices.end(), {a, b, c}); }
  void quad(uint32_t a, uint32_t b, uint32_t c, uint32_t d) { tri(a, b, c); tri(a, c, d); }
  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
  void append(const Mesh& m, const glm::mat4& transform = glm::mat4(1.0f));
  void append(const vgr::ChunkMesh& m, const glm::mat4& transform = glm::mat4(1.0f));
  void clear() { positions.clear(); indices.clear(); }
};

// --- primitives (all append to `m`) ---------------------------------------

// Axis-aligned box [lo, hi]: 8 vertices, 12 triangles.
void add_box(Mesh& m, const glm::vec3& lo, const glm::vec3& hi);
// Box of half extents `half` in the frame `frame` (centre at its origin).
void add_box(Mesh& m, const glm::mat4& frame, const glm::vec3& half);
// Beam from a to b with a width x height cross-section; `up` orients the
// height (falls back to another axis if a-b is parallel to it).
void add_beam(Mesh& m, const glm::vec3& a, const glm::vec3& b, float width, float height,
              const glm::vec3& up = glm::vec3(0, 1, 0));
// I-profile (HEB-like) column standing on `base`, flanges facing +-x.
void add_i_profile(Mesh& m, const glm::vec3& base, float height, float size);
// Cylinder along a-b, `segments` around; caps closed by a fan.
void add_cylinder(Mesh& m, const glm::vec3& a, const glm::vec3& b, float radius, int segments, bool caps = true);
// Planar grid origin + i*u/nu + j*v/nv, nu x nv quads.
void add_grid(Mesh& m, const glm::vec3& origin, const glm::vec3& u, const glm::vec3& v, int nu, int nv);

// --- control cages (OpenSubdiv Catmark) -----------------------------------

struct CarShape {
  float length = 4.5f, half_width = 0.9f, roof = 1.4f, hood = 0.78f, deck = 0.95f;
  float cabin_front = 0.35f, cabin_rear = -0.95f;   // x of windscreen base / rear window base
  bool hatchback = false;
};
CarShape random_car_shape(Rng& rng);
// Closed car-body cage, x along the length (centred, front = +x), y up from
// the sill (y = 0 at the lowest point), z across. 13-14 sections at the
// styling breaks, rings of 14 vertices, two 14-gon caps (bumper faces),
// semi-sharp creases on belt line, sills, roof edges, windscreen and bumpers.
vgr::SubdivCage car_body_cage(const CarShape& shape);
// Box of half extents `half` whose corners round off with radius ~`bevel`
// after smooth refinement: a 4x4x4 lattice surface (54 quads).
vgr::SubdivCage rounded_box_cage(const glm::vec3& half, float bevel);
// Open tube along `path` (>= 2 points), radius compensated so the refined
// limit tube has radius ~`radius` (uniform cubic B-spline ring shrinkage).
vgr::SubdivCage tube_cage(const std::vector<glm::vec3>& path, float radius, int ring);
// Slightly domed sheet of size sx x sz (a car hood / door skin), 4x3 quads.
vgr::SubdivCage panel_cage(float sx, float sz, float dome);

}  // namespace data_tools::factory
