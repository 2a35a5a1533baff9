// ssdf::ABuffer (ssdf/abuffer.hpp): the capture sequence shared by the three
// capture modes of docs/architecture.md §3 — validation, the visible pass,
// the triangle table, then the mode (abuffer_capture.hpp lists the parts).
#include <ssdf/abuffer.hpp>

#include "abuffer_capture.hpp"
#include "program_catalog.hpp"

#include <stdexcept>
#include <string>

namespace ssdf {

using namespace detail;

const char* to_string(ABufferMode mode) {
  switch (mode) {
    case ABufferMode::StencilRouted: return "stencil";
    case ABufferMode::LinkedList: return "list";
    case ABufferMode::TwoPass: return "two-pass";
  }
  return "?";
}

ABufferMode abuffer_mode_from_string(const std::string& name) {
  if (name == "stencil") return ABufferMode::StencilRouted;
  if (name == "list") return ABufferMode::LinkedList;
  if (name == "two-pass") return ABufferMode::TwoPass;
  throw std::invalid_argument("unknown A-buffer mode '" + name + "' (expected stencil, list or two-pass)");
}

ABufferMode preferred_abuffer_mode(const GlContext& context) {
  return context.is_software() ? ABufferMode::TwoPass : ABufferMode::LinkedList;
}

struct ABuffer::Impl {
  CaptureCore core;
  std::unique_ptr<CaptureMode> mode;
  std::string self_test;

  Impl(const GlContext& ctx, ABufferOptions opt) : core(ctx, opt) {
    switch (core.options.mode) {
      case ABufferMode::TwoPass: mode = make_two_pass_capture(core); break;
      case ABufferMode::LinkedList: mode = make_linked_list_capture(core); break;
      case ABufferMode::StencilRouted: mode = make_stencil_capture(core); break;
    }
    if (!mode) throw std::invalid_argument("A-buffer: unknown capture mode");
    gl::check_error("A-buffer programs");
    self_test = mode->self_test(core, [this](const ViewParams& view, DrawList draws) { capture(view, draws); });
  }
  void validate(const ViewParams& view, DrawList draws) const;
  void capture(const ViewParams& view, DrawList draws);
};

void ABuffer::Impl::validate(const ViewParams& view, DrawList draws) const {
  const GlContext* context = core.context;
  int w = view.buffer_width(), h = view.buffer_height();
  if (view.width <= 0 || view.height <= 0 || view.guard_px < 0)
    throw std::invalid_argument("A-buffer: view of " + std::to_string(view.width) + "x" + std::to_string(view.height) +
                                " (guard " + std::to_string(view.guard_px) + ") pixels");
  int max_size = context->limits().max_texture_size;
  if (w > max_size || h > max_size)
    throw std::invalid_argument("A-buffer: buffer " + std::to_string(w) + "x" + std::to_string(h) +
                                " exceeds GL_MAX_TEXTURE_SIZE " + std::to_string(max_size));
  for (size_t i = 0; i < draws.size(); ++i) {
    if (!draws[i].mesh) throw std::invalid_argument("A-buffer: draw " + std::to_string(i) + " has no mesh");
    if (draws[i].object_id == 0 || draws[i].object_id > kObjectIdMask)
      throw std::invalid_argument("A-buffer: draw " + std::to_string(i) + " has object id " +
                                  std::to_string(draws[i].object_id) + " (must be 1..2^31-1)");
  }
}

void ABuffer::Impl::capture(const ViewParams& view, DrawList draws) {
  validate(view, draws);
  gl::check_error("A-buffer capture (GL error pending on entry)");
  if (core.resize(view.buffer_width(), view.buffer_height())) mode->resize(core);
  ABufferStats& stats = core.stats;
  const FragmentBuffer& result = core.result;
  stats = {};
  stats.mode = core.options.mode;
  stats.stencil_exact = mode->exact();
  stats.samples_per_pass = mode->samples_per_pass();
  core.visible_pass(view, draws);
  FinishTimer t;
  if (core.options.triangle_refs) core.build_triangle_table(view, draws);
  mode->capture(core, view, draws);
  stats.capture_ms = t.ms();
  stats.fragments = result.fragment_count;
  stats.max_depth_complexity = result.max_depth_complexity;
  stats.node_bytes = mode->node_bytes();
  if (core.options.triangle_refs) {
    stats.triangle_refs = true;
    stats.triangles = result.triangle_count;
    stats.triangle_table_bytes = result.triangle_count * kTriangleFloats * sizeof(float);
    stats.ref_bytes_per_fragment = kTriangleRefBytes;
    stats.triangle_ref_bytes = result.fragment_count * kTriangleRefBytes;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glBindVertexArray(0);
  glUseProgram(0);
  reset_state(core.width, core.height);
  gl::check_error("A-buffer capture");
}

// ---------------------------------------------------------------- ABuffer

ABuffer::ABuffer(const GlContext& context, ABufferOptions options)
    : impl_(std::make_unique<Impl>(context, options)) {}
ABuffer::~ABuffer() = default;
ABuffer::ABuffer(ABuffer&&) noexcept = default;
ABuffer& ABuffer::operator=(ABuffer&&) noexcept = default;

const FragmentBuffer& ABuffer::capture(const ViewParams& view, DrawList draws) {
  impl_->capture(view, draws);
  return impl_->core.result;
}
const FragmentBuffer& ABuffer::result() const { return impl_->core.result; }
const ABufferStats& ABuffer::stats() const { return impl_->core.stats; }
const std::string& ABuffer::self_test_report() const { return impl_->self_test; }

std::vector<const gl::Program*> detail::ProgramCatalog::of(ABuffer& abuffer) {
  std::vector<const gl::Program*> out;
  abuffer.impl_->core.collect_programs(out);
  abuffer.impl_->mode->collect_programs(out);
  return out;
}

}  // namespace ssdf
