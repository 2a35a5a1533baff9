// ssdf/abuffer.hpp — capture of every fragment per pixel (docs/architecture.md §3).
//
// Three interchangeable modes behind one interface; each leaves the same
// per-pixel fragment sets in a FragmentBuffer (ssdf/fragment_buffer.hpp):
//   StencilRouted  Myers & Bavoil 2007 (the paper): K = min(8, GL_MAX_SAMPLES)
//                  samples per pass, routing values 2 + s + i*K, overflow by
//                  occlusion query, passes until no pixel overflows (<= 254
//                  fragments per pixel with an 8-bit stencil). Every capture
//                  also runs one exact count pass (count + checksum per
//                  pixel) and reports the pixels where routing went wrong
//                  (stats.misrouted_pixels): drivers that cannot force full
//                  sample coverage (llvmpipe, docs/architecture.md §8) mis-route partially
//                  covered pixels. A start-up self-test sets stencil_exact.
//   LinkedList     Yang et al. 2010: head pointers + node pool + atomic
//                  counter; pool grown and pass re-drawn on overflow.
//   TwoPass        count -> prefix sum -> fill: contiguous, exact memory.
//                  (Fastest on llvmpipe, where one global atomic counter is
//                  the list mode's bottleneck: bench/bench_abuffer.cpp.)
// Optionally (ABufferOptions::triangle_refs) every fragment also names its
// true triangle in a per-frame view-space triangle table.
// All modes store the same bits: each fragment's depth is the pixel-centre
// ray meeting its triangle's view-space plane (shaders/visible.vert).
// Also renders the visible surface (depth-tested: nearest depth, id, normal).
// Thread affinity: the render thread (GL).
#pragma once

#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/gpu_mesh.hpp>

#include <memory>

#include <string>

namespace ssdf {

namespace detail {
class ProgramCatalog;  // src/program_catalog.hpp
}  // namespace detail

enum class ABufferMode { StencilRouted, LinkedList, TwoPass };
const char* to_string(ABufferMode mode);
ABufferMode abuffer_mode_from_string(const std::string& name);  // "stencil" | "list" | "two-pass"
// The mode to use when none is asked for ("auto"), chosen by measurement per
// driver: two-pass on software rasterisers (llvmpipe: every linked-list
// append serialises on one atomic counter; bench_abuffer, 400^2: two-pass
// 145 vs list 240 ms on 20k random triangles, 131-141 vs 220-303 ms on the
// default factory view), linked lists elsewhere (one geometry pass suits
// out-of-core streaming, docs/architecture.md §3).
ABufferMode preferred_abuffer_mode(const GlContext& context);

struct ABufferStats {
  ABufferMode mode = ABufferMode::LinkedList;
  int passes = 0;                  // geometry passes (stencil: ceil(N/K); list: 1 + re-draws)
  int samples_per_pass = 0;        // stencil K
  uint64_t fragments = 0;
  uint32_t max_depth_complexity = 0;
  uint64_t dropped_fragments = 0;  // > 0 only if a hard cap was hit (stencil 254): result flagged
  uint64_t overflow_pixels = 0;    // pixels still overflowing after the last pass
  bool stencil_exact = true;       // start-up self-test of stencil routing on this driver
  uint64_t misrouted_pixels = 0;   // stencil: pixels whose count disagrees with an exact count
                                   // (or whose fragment checksum does: see abuffer_list_count.comp)
  uint64_t misrouted_fragments = 0;// stencil: sum over misrouted pixels of |exact - captured| count
  double visible_ms = 0.0;         // visible-surface pass
  double capture_ms = 0.0;         // all capture passes + compaction
  double ms_per_pass = 0.0;        // mean of the geometry passes (stencil: init + draw + query + gather)
  double verify_ms = 0.0;          // stencil: the exact count pass + comparison (inside capture_ms)
  // ABufferOptions::triangle_refs: what carrying the true triangles cost.
  bool triangle_refs = false;
  uint64_t triangles = 0;              // entries of the per-frame triangle table (drawn triangles)
  uint64_t triangle_table_bytes = 0;   // its size (kTriangleFloats * 4 per triangle)
  uint64_t triangle_ref_bytes = 0;     // the refs: kTriangleRefBytes per fragment (resident with the fragments)
  uint32_t ref_bytes_per_fragment = 0; // kTriangleRefBytes with the option, else 0
  uint32_t node_bytes = 0;             // list/stencil staging node (12 B, 16 B with refs)
  double triangle_table_ms = 0.0;      // building the table (inside capture_ms)
};

struct ABufferOptions {
  ABufferMode mode = ABufferMode::LinkedList;
  uint32_t initial_pool_fragments = 1u << 22;  // list mode start size; grows on overflow
  int max_stencil_passes = 64;                 // 64 * 4 >= 254 (K = 4 on llvmpipe; 8 on NVIDIA)
  // Largest SSBO the A-buffer creates for one binding (fragment buffer, node
  // pool); 0 = the driver's GL_MAX_SHADER_STORAGE_BLOCK_SIZE. Tests lower it
  // to exercise the multi-binding split.
  long long max_binding_bytes = 0;
  // Also record each fragment's true triangle (FragmentBuffer::triangle_refs
  // + the per-frame triangle table), for the sub-pixel refinement on the
  // real triangles (KernelParams::subpixel_source). Every mode carries it:
  // two-pass in the fill pass, list in the nodes (16 B instead of 12), stencil
  // in a third channel of the routed sample (RGBA32UI instead of RG32UI).
  // Depth and id_flags stay the same bits (tests/ssdf/test_subpixel_triangles.cpp).
  bool triangle_refs = false;
};

class ABuffer {
 public:
  explicit ABuffer(const GlContext& context, ABufferOptions options = {});
  ~ABuffer();
  ABuffer(ABuffer&&) noexcept;
  ABuffer& operator=(ABuffer&&) noexcept;

  // Renders `draws` (in order, each pass identically) for `view` into the
  // fragment buffer: buffer_width() x buffer_height() pixels.
  const FragmentBuffer& capture(const ViewParams& view, DrawList draws);
  const FragmentBuffer& result() const;
  const ABufferStats& stats() const;
  // Stencil mode: what the start-up self-test of stencil routing measured on
  // this driver (one line; empty in the other modes). stats().stencil_exact
  // is its verdict.
  const std::string& self_test_report() const;

 private:
  friend class detail::ProgramCatalog;  // the shader-interface test's list of programs
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ssdf
