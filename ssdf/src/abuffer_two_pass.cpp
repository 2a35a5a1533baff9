// abuffer_two_pass.cpp — the two-pass capture of ssdf::ABuffer
// (docs/architecture.md §3; abuffer_capture.hpp): count the fragments of
// every pixel, prefix-sum the counts into offsets, then fill each fragment
// at offsets[p] + (per-pixel cursor)++: contiguous, exactly the memory needed.
#include "abuffer_capture.hpp"

#include "ssdf_embedded.hpp"

namespace ssdf::detail {

namespace {

class TwoPassCapture final : public CaptureMode {
 public:
  explicit TwoPassCapture(CaptureCore& core)
      : count("abuffer capture (count)", shaders::abuffer_capture_frag, "#define CAPTURE_COUNT\n"),
        fill("abuffer capture (fill)", shaders::abuffer_capture_frag,
             "#define CAPTURE_FILL\n#define ABUF_STATUS\n#define ABUF_WRITE_FRAGMENTS\n" +
                 core.triangle_defines()) {}
  void resize(CaptureCore& core) override {
    cursor = gl::make_buffer(GLsizeiptr(uint64_t(core.width) * uint64_t(core.height) * 4), nullptr, 0);
  }
  void capture(CaptureCore& core, const ViewParams& view, DrawList draws) override;
  void collect_programs(std::vector<const gl::Program*>& out) const override {
    out.push_back(&count.program);
    out.push_back(&fill.program);
  }

 private:
  GeometryProgram count, fill;
  gl::Buffer cursor;  // per-pixel fill cursor
};

void TwoPassCapture::capture(CaptureCore& core, const ViewParams& view, DrawList draws) {
  const int width = core.width, height = core.height;
  FragmentBuffer& result = core.result;
  ABufferStats& stats = core.stats;
  uint64_t n = uint64_t(width) * uint64_t(height);
  glBindFramebuffer(GL_FRAMEBUFFER, core.empty_fbo.id());
  reset_state(width, height);
  double pass_ms = 0;
  // Pass 1: count (per-pixel atomic add).
  {
    FinishTimer t;
    zero_buffer(result.offsets.id());
    zero_buffer(core.status.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, result.offsets.id());
    count.set_view(view);
    count.draw(draws, core.empty_vao.id());
    gl::check_error("A-buffer two-pass: count pass");
    pass_ms += t.ms();
  }
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  core.scan.run(result.offsets.id(), n + 1, true, core.status.id());
  uint32_t total = 0;
  read_u32(result.offsets.id(), n, 1, &total);
  auto st = core.read_status();
  result.max_depth_complexity = st[kStatusMaxCount];
  core.allocate_fragments(total);
  // Pass 2: fill, each fragment at offsets[p] + (per-pixel cursor)++.
  {
    FinishTimer t;
    glCopyNamedBufferSubData(result.offsets.id(), cursor.id(), 0, 0, GLsizeiptr(n * 4));
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingOffsets, result.offsets.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingFillCursor, cursor.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, core.status.id());
    core.bind_fragments_for_write(fill.program, kBindingFillRefs0);
    fill.set_view(view);
    glBindFramebuffer(GL_FRAMEBUFFER, core.empty_fbo.id());
    fill.draw(draws, core.empty_vao.id());
    gl::check_error("A-buffer two-pass: fill pass");
    pass_ms += t.ms();
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  st = core.read_status();
  // The fill pass must see exactly the fragments the count pass saw; a
  // refusal means the rasteriser was not deterministic: flagged, not hidden.
  stats.dropped_fragments = st[kStatusOverflow];
  stats.passes = 2;
  stats.ms_per_pass = pass_ms / 2;
}

}  // namespace

std::unique_ptr<CaptureMode> make_two_pass_capture(CaptureCore& core) { return std::make_unique<TwoPassCapture>(core); }

}  // namespace ssdf::detail
