// abuffer_capture.hpp — the capture modes of ssdf::ABuffer behind one
// interface (docs/architecture.md §3), and what they share.
//
//   abuffer.cpp              ABuffer: validation, the capture sequence, names
//   abuffer_core.cpp         CaptureCore: visible pass, fragment allocation,
//                            triangle table; GL helpers of every mode
//   abuffer_two_pass.cpp     count -> prefix sum -> fill (contiguous, exact memory)
//   abuffer_linked_list.cpp  Yang et al. 2010; pool grown and pass re-drawn on overflow
//   abuffer_stencil.cpp      Myers & Bavoil 2007 + exact-count verification + self-test
//   abuffer_compaction.cpp   NodeListCapture: per-pixel node lists -> FragmentBuffer
//                            layout (count, scan, copy), for the list and stencil modes
//
// Every mode rasterises with the same vertex stage (visible.vert) and the
// same fragment-side depth expression (abuffer_common.glsl) so that the
// per-pixel fragment multisets {depth bits, id_flags} agree between modes;
// the A-buffer tests compare them bit for bit.
#pragma once

#include <ssdf/abuffer.hpp>

#include "abuffer_internal.hpp"

#include <array>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace ssdf::detail {

// glFinish-bounded wall time: on llvmpipe GPU work runs on the CPU threads,
// so CPU time between two glFinish() is the GPU time.
class FinishTimer {
 public:
  FinishTimer() {
    glFinish();
    start_ = std::chrono::steady_clock::now();
  }
  double ms() const {
    glFinish();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// A geometry program (visible.vert + a fragment stage) with its per-draw
// uniform locations.
struct GeometryProgram {
  gl::Program program;
  GLint model = -1, object_id = -1, view = -1, projection = -1, size = -1;
  GLint tri_base = -1;  // ABUF_TRIANGLES: u_tri_base (-1 when the program has none)

  GeometryProgram() = default;
  GeometryProgram(std::string name, std::string_view fragment, std::string_view defines);
  explicit operator bool() const { return bool(program); }
  void set_view(const ViewParams& v) const;
  // Replays the draw list in order (identical every pass: stencil routing
  // relies on the order, docs/architecture.md §3).
  void draw(DrawList draws, GLuint empty_vao) const;
};

gl::Program make_compute(const char* name, std::string_view source, std::string_view defines);
void set_size(const gl::Program& p, int w, int h);
void set_pool(const gl::Program& p, const NodePool& pool);
void zero_buffer(GLuint buffer);
gl::Texture make_texture_2d(GLenum format, int w, int h);
void check_framebuffer(GLuint fbo, const char* what);
// Capture state shared by all passes: no culling (both faces are fragments),
// no blending, no scissor, no depth test unless a pass enables it.
void reset_state(int w, int h);
inline uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

// What every capture mode shares: limits, the visible-surface pass, the
// FragmentBuffer being filled (with its allocation), the status words, the
// optional triangle table, the prefix sum and the stats of this capture.
struct CaptureCore {
  const GlContext* context = nullptr;
  ABufferOptions options;
  long long max_binding_bytes = 0;

  GeometryProgram visible;
  gl::Program triangles;  // abuffer_triangles.comp (triangle_refs only)
  PrefixSum scan;

  // Sized per buffer (W x H guarded pixels).
  int width = 0, height = 0;
  FragmentBuffer result;
  gl::Framebuffer visible_fbo, empty_fbo;
  gl::Renderbuffer visible_depth;
  gl::Buffer status;
  gl::VertexArray empty_vao;
  // Fragment buffer allocation plan currently held by `result`.
  SplitPlan frag_plan;
  uint64_t frag_sizes[kMaxFragmentBindings] = {};
  uint64_t ref_sizes[kMaxFragmentBindings] = {};    // result.triangle_refs[b] bytes
  uint64_t table_sizes[kMaxFragmentBindings] = {};  // result.triangles[b] bytes

  ABufferStats stats;

  // Checks the driver's limits, compiles the shared programs.
  CaptureCore(const GlContext& ctx, ABufferOptions opt);
  // ABUF_TRIANGLES where the capture keeps triangle references: it changes
  // the node layout, so every program touching nodes or writing fragments
  // gets it; the count and visible passes do not. The programs writing
  // FragmentBuffer::triangle_refs pick their bindings themselves
  // (abuffer_common.glsl: SSBO_FILL_REFS0 in the fill, else SSBO_COPY_REFS0).
  std::string triangle_defines() const { return options.triangle_refs ? "#define ABUF_TRIANGLES\n" : ""; }
  // The shared per-buffer resources; true when the size changed.
  bool resize(int w, int h);
  void visible_pass(const ViewParams& view, DrawList draws);
  void build_triangle_table(const ViewParams& view, DrawList draws);
  void allocate_fragments(uint64_t total);
  void bind_fragments_for_write(const gl::Program& p, GLuint refs_binding) const;
  // Its own programs: visible, triangles (triangle_refs only), the scan (ProgramCatalog).
  void collect_programs(std::vector<const gl::Program*>& out) const;
  std::array<uint32_t, kStatusWords> read_status() const {
    std::array<uint32_t, kStatusWords> s{};
    read_u32(status.id(), 0, kStatusWords, s.data());
    return s;
  }
};

// One capture mode: fills core.result's fragment pool (offsets, fragments,
// triangle references) and its part of core.stats after the visible pass.
class CaptureMode {
 public:
  virtual ~CaptureMode() = default;
  // The mode's own per-buffer resources, after core.resize() changed the size.
  virtual void resize(CaptureCore& core) = 0;
  virtual void capture(CaptureCore& core, const ViewParams& view, DrawList draws) = 0;
  // Every program the mode compiled (ProgramCatalog).
  virtual void collect_programs(std::vector<const gl::Program*>& out) const = 0;
  virtual uint32_t node_bytes() const { return 0; }       // ABufferStats::node_bytes
  virtual int samples_per_pass() const { return 0; }      // ABufferStats::samples_per_pass
  virtual bool exact() const { return true; }             // ABufferStats::stencil_exact
  // A start-up self-test through whole captures (`capture` runs one,
  // visible pass included); returns its report (ABuffer::self_test_report).
  virtual std::string self_test(CaptureCore&, const std::function<void(const ViewParams&, DrawList)>&) {
    return {};
  }
};

// The modes that gather per-pixel linked lists of nodes (linked lists,
// stencil routing) and then compact them into the FragmentBuffer layout.
class NodeListCapture : public CaptureMode {
 public:
  explicit NodeListCapture(CaptureCore& core);
  void resize(CaptureCore& core) override;
  void collect_programs(std::vector<const gl::Program*>& out) const override {
    out.push_back(&list_count);
    out.push_back(&list_copy);
  }
  uint32_t node_bytes() const override { return uint32_t(pool.record_bytes()); }

 protected:
  // Counts every list (`counter`: list_count, or the stencil mode's
  // verifying variant with `cap` and the exact counts in `exact`), scans the
  // counts into offsets and copies the lists out.
  void compact(CaptureCore& core, const gl::Program& counter, bool verify, uint32_t cap, GLuint exact);

  NodePool pool;
  gl::Texture heads;
  gl::Program list_count, list_copy;
};

std::unique_ptr<CaptureMode> make_two_pass_capture(CaptureCore& core);
std::unique_ptr<CaptureMode> make_linked_list_capture(CaptureCore& core);
std::unique_ptr<CaptureMode> make_stencil_capture(CaptureCore& core);

}  // namespace ssdf::detail
