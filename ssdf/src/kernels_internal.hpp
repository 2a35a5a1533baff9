// kernels_internal.hpp — private pieces of ssdf::DistanceKernels
// (kernel*.cpp): the program variants, the GL state of one kernel set, and
// the constants the parts share. Render thread only.
//
//   kernels.cpp          construction, run(), the pass loop, read-backs
//   kernel_names.cpp     kernel names <-> KernelType
//   kernel_programs.cpp  programs, fixed GL state, output images, pool views
//   kernel_grid.cpp      the hashed cell grid (count -> prefix sum -> scatter)
//   kernel_grid_tree.cpp the octree's GPU side (points out, texels in);
//                        the CPU builder is grid_octree.cpp
//   kernel_subpixel.cpp  sub-pixel refinement and the witness points
#pragma once

#include <ssdf/stopwatch.hpp>

#include <ssdf/kernels.hpp>
#include <ssdf/shader_interface.hpp>

#include "prefix_sum.hpp"

#include <array>
#include <chrono>
#include <string>
#include <string_view>
#include <vector>

namespace ssdf {

namespace detail {

inline void delete_sampler(GLuint id) { glDeleteSamplers(1, &id); }
using Sampler = gl::Handle<delete_sampler>;

// The triangle variant of kernel_subpixel.comp binds 16 storage blocks.
inline constexpr GLint kTriangleSubpixelBlocks = 16;
// The grid entries' blocks from kBindingGridEntries0 (kernel_grid_common.glsl).
inline constexpr int kGridEntryBindings = kSplitBlocks;

// Default grid cell edge as a fraction of D. Measured (bench_kernels
// --cell-sweep, 100^2 dense scene, llvmpipe): D 1492 ms, D/2 660, D/4 456,
// D/8 1307 — larger cells read more fragments, smaller ones visit more cells.
inline constexpr float kDefaultCellFraction = 0.25f;

gl::Texture make_image(GLenum format, int w, int h);

// A kernel that reads the fragment pool, in its two variants (common.glsl):
// through texture-buffer views (FRAG_TEXTURES, compiled up front: every pool
// of one binding) and through the SSBOs (compiled when a pool first needs
// more than one binding).
class PoolProgram {
 public:
  PoolProgram() = default;
  PoolProgram(std::string name, std::vector<std::string_view> sources, std::string defines = {});
  explicit operator bool() const { return bool(textures_); }
  const gl::Program& pick(bool textures);
  // Both variants, compiling the SSBO one if needed (ProgramCatalog).
  void collect(std::vector<const gl::Program*>& out) {
    out.push_back(&pick(true));
    out.push_back(&pick(false));
  }

 private:
  std::string name_;
  std::vector<std::string_view> sources_;
  std::string defines_;
  gl::Program textures_, ssbo_;
};

}  // namespace detail

struct DistanceKernels::Impl {
  using PoolProgram = detail::PoolProgram;
  PoolProgram random, halton, exact, grid, grid_points, grid_naive, directed, directed_cone, xray, xray_back;
  PoolProgram grid_count, grid_scatter;
  PoolProgram subpixel, subpixel_tri;  // fragment mesh / true triangles (SUBPIXEL_TRIANGLES)
  gl::Program grid_tree;
  detail::PrefixSum prefix_sum;  // the hashed grid's bucket offsets
  // Texture-buffer views of the current pool (kUnitPoolOffsets,
  // kUnitPoolFragments: common.glsl) and whether this run reads through
  // them (bind_pool).
  gl::Texture pool_offsets_view, pool_fragments_view, tri_refs_view, tris_view;
  GLint max_texture_buffer_texels = 0;
  bool pool_textures = false;
  gl::Texture point, witness;  // kImageNearestPoint (kernel_common.glsl); kImageWitness (kernel_subpixel.comp)
  gl::Buffer subpixel_counters;
  detail::Sampler nearest;
  gl::Texture dir_lut;
  gl::Texture distance, nearest_id, state;
  gl::Texture solid_state;  // kImageResumeSolid (kernel_directed.comp)
  gl::Buffer counters;  // PassCounters (kernel_common.glsl)
  // Loop iterations per invocation per pass. gallivm's cap of 65535
  // (LP_MAX_TGSI_LOOP_ITERATIONS) is a counter initialised once per jitted
  // compute function, and llvmpipe runs all the SIMD batches of a work group
  // in one call, so the batches of an 8x8 group share it: measured on the
  // 200^2 factory view, exact-image with 60000 per invocation tripped the
  // canary on 1744 invocations, with 8000 it ran clean (= grid bit for
  // bit). 64 invocations in batches of >= 4 lanes are <= 16 batches:
  // 16 * (4000 + canary) < 65535. Other drivers have no such cap.
  uint32_t budget = 60000;
  int out_w = 0, out_h = 0;
  bool have_previous = false;
  KernelStats stats;
  long long max_block_bytes = 1ll << 27;

  // Grid storage, grown on demand (immutable buffers are re-created).
  gl::Buffer grid_offsets, grid_meta_buf, grid_slots, grid_entries[detail::kGridEntryBindings], grid_order,
      dummy;
  // The octree's texels (kernel_grid_tree.comp) and their texture view (kUnitOctree).
  gl::Buffer tree_buf;
  gl::Texture tree_view;
  size_t tree_buf_bytes = 0;
  uint32_t tree_nodes = 0;
  std::vector<std::array<float, 4>> tree_points, tree_sorted;  // CPU side of build_tree, kept to reuse memory
  uint32_t grid_order_count = 0;
  float grid_order_radius = 0.0f, grid_order_cell = 0.0f;
  uint32_t grid_buckets_cap = 0;
  uint32_t entries_per_binding = 0;
  int entry_bindings = 0;
  uint64_t entries_cap = 0;


  explicit Impl(const GlContext& context);  // kernel_programs.cpp
  void ensure_outputs(int w, int h);
  // The pool's texture-buffer views (common.glsl, FRAG_TEXTURES) where the
  // pool is one binding within the driver's texel limit; else the SSBOs.
  void bind_pool(const FragmentBuffer& fb);

  // kernels.cpp
  // Uniforms every kernel program reads (common.glsl, kernel_common.glsl).
  void set_common(const gl::Program& p, const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params,
                  bool refine, uint32_t query_words, uint32_t env_words) const;
  // Runs a kernel in as many passes as its invocations need (see
  // kernel_common.glsl: llvmpipe's loop cap). Returns the pass count.
  int dispatch_passes(const gl::Program& prog, int w, int h);
  static void dispatch_pixels(int w, int h) { glDispatchCompute(GLuint((w + 7) / 8), GLuint((h + 7) / 8), 1); }

  // Every program, each variant compiled (ProgramCatalog; kernel_programs.cpp).
  void collect_programs(std::vector<const gl::Program*>& out);

  // kernel_subpixel.cpp
  // Compiles subpixel_tri on first use; throws where the driver lacks the blocks.
  void ensure_subpixel_tri();
  void finish_witness(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, bool applies,
                      uint32_t query_words, uint32_t env_words);

  // kernel_grid.cpp
  void ensure_grid(uint32_t buckets, uint64_t entries);
  void ensure_entries(uint64_t entries);
  void bind_grid() const;
  void bind_grid_entries() const;
  void set_grid_uniforms(const gl::Program& p, float cell, uint32_t buckets) const;
  uint32_t build_grid(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, float cell,
                      uint32_t query_words, uint32_t env_words);
  // The visiting order of kernel_grid.comp for this radius and cell (kBindingGridOrder).
  void ensure_grid_order(float radius, float cell);
  void transfer_entries(std::vector<std::array<float, 4>>& v, uint64_t n, bool upload) const;

  // kernel_grid_tree.cpp
  bool build_tree(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, uint32_t query_words,
                  uint32_t env_words);
};

}  // namespace ssdf
