// ssdf/kernels.hpp — screen-space distance kernels (docs/architecture.md §2, §4).
//
// Inputs: a FragmentBuffer (any A-buffer mode) and the ViewParams it was
// captured with. Outputs, width x height camera pixels (guard band cropped),
// GL row order (row 0 = bottom; writers flip):
//   distance  R32F  metres; +inf = clear (>= D); NaN = no surface, or the
//                   visible object is not in the query set
//   nearest   R32UI object id of the minimising fragment, 0 = none
//   nearest point RGBA32F view-space point on that object at distance d
//             (the witness: |point - p(x)| = d; w = 1), NaN where d is not
//             finite — the minimising fragment's P(f), or with the sub-pixel
//             refinement the closest point on the fragment mesh
// Definitions: d(x) = min |P(f) - p(x)| over fragments f with id(f) != A(x)
// (and id(f) in the environment set, if given), P(f) the view-space point of f.
// Sub-pixel refinement (exact-image, grid; KernelParams::subpixel, on by
// default): d(x) = min(that, the distance from p(x) to the small triangles
// spanned by the fragments of the winning object's sheet in the 3x3 pixels
// around the minimising fragment) — still >= the true distance except for
// concave curvature within a pixel (shaders/kernel_subpixel.comp).
#pragma once

#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gl_context.hpp>

#include <memory>

#include <cstdint>
#include <string>
#include <vector>

namespace ssdf {

namespace detail {
class ProgramCatalog;  // src/program_catalog.hpp
}  // namespace detail

enum class KernelType { Random, Halton, ExactImage, Grid, Directed, XRay, XRayBack };
const char* to_string(KernelType kernel);
KernelType kernel_from_string(const std::string& name);  // random halton exact-image grid directed xray xray-back

struct KernelParams {
  KernelType kernel = KernelType::Grid;
  int samples = 128;                    // random/halton: per pixel per frame; directed cone: directions
  float radius_m = 1.0f;                // domain radius D
  uint32_t frame = 0;                   // RNG seed / Halton sequence offset
  std::vector<uint32_t> query_set;      // empty = every visible object
  std::vector<uint32_t> environment_set;// empty = every other object
  bool directed_cone = false;           // false: along the normal ("1 Vector")
  float cone_half_angle_deg = 30.0f;
  float threshold_m = 0.0f;             // colour: pixels below it in the warning colour (0 = off)
  // grid only: 0 = the default, a sparse octree over the fragments
  // (kernel_grid_tree.comp); > 0 = the hashed cell grid with cells of this
  // fraction of D (kernel_grid.comp; bench_kernels --cell-sweep); and the
  // naive variant (27 cells of edge D, every fragment read, no id summary)
  // to measure against. All are exact (== exact-image bit for bit).
  float grid_cell_fraction = 0.0f;
  bool grid_naive = false;
  // exact-image and grid: refine the result on the fragment mesh of the
  // nearest object around the winning fragment (kernel_subpixel.comp;
  // docs/eval/README.md measures it). Off: the pure image-space minimum of
  // docs/architecture.md §2 (what the brute-force references of the tests compute).
  bool subpixel = true;
  // What the refinement measures to. FragmentMesh: the small triangles
  // between neighbouring fragments of the winning sheet (above; no triangle
  // references needed). Triangles: the exact distance to the true triangles
  // of the winning object referenced by its fragments in the
  // (2 r + 1)^2 pixels around the winning fragment (r = subpixel_radius_px)
  // — needs a FragmentBuffer captured with ABufferOptions::triangle_refs
  // (run() throws otherwise); an upper bound of the true distance with no
  // concave undershoot. Auto: Triangles if the buffer has references, else
  // FragmentMesh (vgr::SceneRenderer captures references for Auto wherever
  // triangle_subpixel_supported(): the default path measures to the true
  // triangles — factory 400^2 mean error vs Embree 3.75 % -> 0.98 %,
  // docs/eval/README.md).
  enum class SubpixelSource { Auto, FragmentMesh, Triangles };
  SubpixelSource subpixel_source = SubpixelSource::Auto;
  int subpixel_radius_px = 1;  // Triangles only: 1 = 3x3, 2 = 5x5 (1..3)
};

// Whether this driver can run the refinement on the true triangles (16
// compute SSBO blocks: fragments, references, triangle table).
bool triangle_subpixel_supported(const GlContext& context);

struct KernelStats {
  double ms = 0.0;                      // GPU time of the kernel (glFinish-bounded), grid build included
  double build_ms = 0.0;                // grid: binning (part of ms)
  bool grid_octree = false;             // grid: searched the octree (else the hashed cells)
  bool pool_textures = false;           // the fragment pool was read through texture-buffer views
  uint64_t accumulated_samples = 0;     // with refinement, samples per pixel so far
                                        // (deterministic kernels count 1 per frame)
  int frames_accumulated = 0;
  int passes = 0;                       // dispatches the kernel needed (iteration budget, see below)
  // Sub-pixel refinement of this frame (KernelParams::subpixel):
  bool subpixel = false;                // the pass ran
  double subpixel_ms = 0.0;             // its time (part of ms)
  uint64_t subpixel_examined = 0;       // pixels with a finite distance
  uint64_t subpixel_refined = 0;        // ... whose distance it lowered
  uint64_t subpixel_over_budget = 0;    // ... left unrefined: their 3x3 fragment lists exceed one loop's budget
  bool subpixel_triangles = false;      // the pass measured to the true triangles (else the fragment mesh)
  uint64_t subpixel_triangle_tests = 0; // point-triangle distances it evaluated (Triangles)
};

class DistanceKernels {
 public:
  explicit DistanceKernels(const GlContext& context);  // compiles every program once
  ~DistanceKernels();
  DistanceKernels(DistanceKernels&&) noexcept;
  DistanceKernels& operator=(DistanceKernels&&) noexcept;

  // Runs one frame. refine = min-combine with the previous frame's image
  // (the caller guarantees camera, scene and parameters are unchanged).
  void run(const FragmentBuffer& fragments, const ViewParams& view, const KernelParams& params, bool refine);

  const gl::Texture& distance() const;
  const gl::Texture& nearest_id() const;
  const gl::Texture& nearest_point() const;  // RGBA32F, see the header
  const KernelStats& stats() const;

  // Loop iterations one shader invocation may run per dispatch (maximum
  // 60000; default 60000, 4000 on llvmpipe). llvmpipe silently ends every
  // loop after 65535 iterations in total (gallivm LP_MAX_TGSI_LOOP_ITERATIONS),
  // a count shared by all the invocations of a work group (measured:
  // docs/driver-notes.md), so the heavy kernels stop at this budget, save
  // their state and continue in further dispatches (stats().passes); results
  // do not depend on it (tests set it tiny to exercise resumption).
  void set_iteration_budget(uint32_t iterations);
  uint32_t iteration_budget() const;
  // The most texels the kernels read through one texture-buffer view
  // (default and maximum: the driver's GL_MAX_TEXTURE_BUFFER_SIZE). Past it
  // the fragment pool is read through its SSBOs and the grid uses the hashed
  // cells instead of the octree; results do not change (tests lower it).
  void set_texture_buffer_limit(uint64_t texels);

  // Read-backs in GL row order (row 0 = bottom), width*height values.
  std::vector<float> read_distance() const;
  std::vector<uint32_t> read_nearest_id() const;
  // View-space witness point per pixel (NaN where the distance is not
  // finite); world = inverse(view.view) * (point, 1).
  std::vector<glm::vec3> read_nearest_point() const;

 private:
  friend class detail::ProgramCatalog;  // the shader-interface test's list of programs
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ssdf
