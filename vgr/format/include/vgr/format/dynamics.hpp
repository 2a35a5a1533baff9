// vgr/format/dynamics.hpp — dynamic (rigid motion) and deformable (OpenSubdiv)
// objects of a scene package (docs/architecture.md §5 "Dynamic content", §6).
//
// Two file formats live beside scene.json (documented in docs/package-format.md):
//
//   motion/<name>.json      {"format":"ssdf-motion","version":1, ...}
//     A rigid path for an object of kind "dynamic": keyframes of
//     (time, translation, rotation quaternion), linearly interpolated in
//     translation and slerped in rotation; after the last key the motion
//     repeats ("wrap":"repeat", period = last key time) or holds
//     ("wrap":"clamp"). The keys give the object -> world transform at time
//     t, replacing the manifest's `transform` (the generator writes the first
//     key equal to it, so t = 0 is the package's rest pose).
//
//   deformable/<name>.json  {"format":"ssdf-deformable","version":1, ...}
//     An OpenSubdiv control cage (Catmull-Clark, "catmark"; polygons of any
//     valence, optional semi-sharp creases), a uniform refinement level and
//     an animation of the cage: every control vertex i is displaced by
//       d_i(t) = w_i * sum_j A_j * (sin(2*pi*f_j*t + k_j . P_i + phi_j)
//                                   - sin(k_j . P_i + phi_j))
//     (P_i the rest position, w_i a per-vertex weight, A_j a vector
//     amplitude in metres, f_j in Hz, k_j a wave vector in rad/m). The second
//     sine makes d_i(0) = 0 exactly, so the refined mesh at t = 0 is the
//     surface stored in the object's chunks.
//
// Spaces: cage vertices, refined positions and motion keys' effect are all
// in the object's space; the object's manifest `transform` maps a deformable
// object to the world (deformables do not move rigidly). motion_transform()
// returns the object -> world matrix directly.
//
// Errors: parse_* throw vgr::PackageError "<file>: <field>: <defect>"; they
// never assert or crash on file bytes (CONTRIBUTING.md).
#pragma once

#include <vgr/format/package.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vgr {

// ---------------------------------------------------------------------------
// Rigid motion
// ---------------------------------------------------------------------------

struct MotionKey {
  double t = 0.0;                           // seconds, strictly increasing over keys
  glm::vec3 translation{0.0f};              // metres (world)
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // object -> world rotation (w, x, y, z), unit
};

enum class MotionWrap : uint8_t { Repeat, Clamp };

struct Motion {
  std::string object;                       // object name (informative)
  MotionWrap wrap = MotionWrap::Repeat;
  std::vector<MotionKey> keys;              // at least 2
  double period() const { return keys.empty() ? 0.0 : keys.back().t - keys.front().t; }
};

// Validates keys (>= 2, finite, times strictly increasing, unit quaternions
// within 1e-3). Throws PackageError naming `file` and the field.
Motion parse_motion(const std::string& json_text, const std::string& file);
std::string serialize_motion(const Motion& motion);

// Object -> world at time t (seconds). t before the first key holds the first
// key; after the last it repeats with the period or clamps per `wrap`.
glm::mat4 motion_transform(const Motion& motion, double t);

// World box that contains the object (object-space `bounds`) at every time:
// the union over the keys and 32 samples per segment, dilated by the chord
// error of the rotation between samples. Exact for translation-only segments.
Aabb motion_swept_bounds(const Motion& motion, const Aabb& object_bounds);

// ---------------------------------------------------------------------------
// Subdivision cages (OpenSubdiv Far, Catmull-Clark)
// ---------------------------------------------------------------------------

struct SubdivCrease {
  uint32_t a = 0, b = 0;                    // cage vertex indices of the edge
  float sharpness = 0.0f;                   // OpenSubdiv semi-sharp crease weight (>= 0)
};

struct SubdivCage {
  std::vector<glm::vec3> vertices;          // object space, metres
  std::vector<uint32_t> face_sizes;         // vertices per face (>= 3)
  std::vector<uint32_t> face_indices;       // concatenated, counter-clockwise seen from outside
  std::vector<SubdivCrease> creases;
  bool corners_sharp = false;               // boundary: false = EDGE_ONLY, true = EDGE_AND_CORNER
};

// Checks the cage (indices in range, face sizes >= 3, sum matches, creases
// name cage edges' vertices, finite values). Returns an empty string if it is
// fine, else a description of the first defect ("face_indices[12]: ...").
std::string validate_cage(const SubdivCage& cage);

// Triangles after `level` uniform Catmark refinements: every face of valence
// n becomes n quads at level 1, each quad 4 at each further level, 2
// triangles per quad.
uint64_t refined_triangle_count(const SubdivCage& cage, int level);

// One-shot uniform refinement with Far::PrimvarRefiner (no stencil table:
// the cheap path for static parts). Positions xyz of the level-`level`
// vertices in OpenSubdiv's vertex order, every quad split into 2 triangles
// along the same diagonal. Throws std::invalid_argument on a bad cage or
// level outside 0..8.
ChunkMesh refine_cage(const SubdivCage& cage, int level);

// ---------------------------------------------------------------------------
// Deformable objects
// ---------------------------------------------------------------------------

struct DeformWave {
  glm::vec3 amplitude{0.0f};                // metres
  double frequency_hz = 0.0;
  glm::vec3 wave_vector{0.0f};              // rad/m, dotted with the rest position
  double phase = 0.0;                       // radians
};

struct DeformableSpec {
  std::string object;                       // object name (informative)
  SubdivCage cage;
  int level = 2;                            // uniform refinement level, 0..8
  std::vector<float> weights;               // one per cage vertex (0 pins a vertex)
  std::vector<DeformWave> waves;
};

DeformableSpec parse_deformable(const std::string& json_text, const std::string& file);
std::string serialize_deformable(const DeformableSpec& spec);

// Cage vertex positions at time t (the animation above).
std::vector<glm::vec3> animate_cage(const DeformableSpec& spec, double t);

// The per-frame evaluator: builds the TopologyRefiner and a factorised
// Far::StencilTable for the finest level once (constructor), then every
// evaluate() animates the cage and applies the stencils — a flat weighted
// sum per refined vertex, O(refined vertices x stencil size), no topology
// work per frame (docs/architecture.md §5: refined on the CPU each frame, no
// precomputation of the animation). Object space; same vertex order and
// triangles as refine_cage(spec.cage, spec.level).
//
// Thread safety: const methods may be called concurrently (evaluate writes
// only its output argument).
class DeformableModel {
 public:
  explicit DeformableModel(DeformableSpec spec);  // throws std::invalid_argument on a bad spec

  const DeformableSpec& spec() const { return spec_; }
  size_t vertex_count() const { return vertex_count_; }
  // Triangle list over the refined vertices (constant over time).
  const std::vector<uint32_t>& indices() const { return indices_; }
  // Refined positions at time t, xyz per vertex (resized to 3 * vertex_count()).
  void evaluate(double t, std::vector<float>& positions) const;
  ChunkMesh mesh_at(double t) const;

 private:
  DeformableSpec spec_;
  size_t vertex_count_ = 0;
  std::vector<uint32_t> indices_;
  // Stencils copied out of Far::StencilTable (sizes, offsets, control
  // indices, weights): a plain loop over them is all evaluate() does.
  std::vector<int> stencil_sizes_;
  std::vector<uint32_t> stencil_offsets_;
  std::vector<int> stencil_indices_;
  std::vector<float> stencil_weights_;
};

}  // namespace vgr
