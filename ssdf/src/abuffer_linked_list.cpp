// abuffer_linked_list.cpp — the linked-list capture of ssdf::ABuffer
// (Yang et al. 2010; docs/architecture.md §3; abuffer_capture.hpp): one pass
// appends every fragment to its pixel's list in a node pool; on overflow the
// pool grows to the exact need and the pass is re-drawn (never drops).
#include "abuffer_capture.hpp"

#include "ssdf_embedded.hpp"

#include <stdexcept>

namespace ssdf::detail {

namespace {

class LinkedListCapture final : public NodeListCapture {
 public:
  explicit LinkedListCapture(CaptureCore& core)
      : NodeListCapture(core),
        list("abuffer capture (list)", shaders::abuffer_capture_frag,
             "#define CAPTURE_LIST\n#define ABUF_STATUS\n#define ABUF_POOL\n" + core.triangle_defines()) {}
  void capture(CaptureCore& core, const ViewParams& view, DrawList draws) override;
  void collect_programs(std::vector<const gl::Program*>& out) const override {
    NodeListCapture::collect_programs(out);
    out.push_back(&list.program);
  }

 private:
  GeometryProgram list;
};

void LinkedListCapture::capture(CaptureCore& core, const ViewParams& view, DrawList draws) {
  const int width = core.width, height = core.height;
  ABufferStats& stats = core.stats;
  pool.reserve(core.options.initial_pool_fragments, false, core.max_binding_bytes);
  double pass_ms = 0;
  const GLuint end = kEndOfList;
  for (int attempt = 0;; ++attempt) {
    FinishTimer t;
    glBindFramebuffer(GL_FRAMEBUFFER, core.empty_fbo.id());
    reset_state(width, height);
    glClearTexImage(heads.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, &end);
    zero_buffer(core.status.id());
    glBindImageTexture(kImageHeads, heads.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, core.status.id());
    pool.bind();
    set_pool(list.program, pool);
    list.set_view(view);
    list.draw(draws, core.empty_vao.id());
    gl::check_error("A-buffer list: capture pass");
    stats.passes++;
    uint32_t used = 0;
    read_u32(core.status.id(), kStatusNodeCounter, 1, &used);
    pass_ms += t.ms();
    if (used <= pool.capacity()) break;
    // Overflow: the counter kept counting past the pool, so it is the exact
    // need. Grow (25% headroom for the next frames) and re-draw — never drop.
    if (attempt >= 3) throw std::runtime_error("A-buffer list: the pool still overflows after growing 3 times");
    pool.reserve(uint64_t(used) + uint64_t(used) / 4, false, core.max_binding_bytes);
  }
  stats.ms_per_pass = pass_ms / stats.passes;
  compact(core, list_count, false, 0, 0);
}

}  // namespace

std::unique_ptr<CaptureMode> make_linked_list_capture(CaptureCore& core) {
  return std::make_unique<LinkedListCapture>(core);
}

}  // namespace ssdf::detail
