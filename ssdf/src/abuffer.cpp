// ssdf::ABuffer (ssdf/abuffer.hpp): the three capture modes of docs/architecture.md §3.
//
// [SECTION] index
//   helpers           timers, programs with cached uniforms, fixed GL state
//   Impl              resources sized per buffer (W x H guarded pixels)
//   visible pass      depth-tested nearest surface (R32F depth, R32UI id, RGBA32F normal)
//   two-pass          count -> prefix sum -> fill (contiguous, exact memory)
//   linked lists      Yang et al. 2010; pool grown and pass re-drawn on overflow
//   stencil routing   Myers & Bavoil 2007 + exact-count verification + self-test
//   compaction        lists -> FragmentBuffer layout (count, scan, copy)
//
// Every mode rasterises with the same vertex stage (visible.vert) and the same
// fragment-side depth expression (abuffer_common.glsl) so that the per-pixel
// fragment multisets {depth bits, id_flags} agree between modes; the tests in
// tests/ssdf/test_abuffer.cpp compare them bit for bit.
#include <ssdf/abuffer.hpp>

#include "abuffer_internal.hpp"
#include "ssdf_embedded.hpp"

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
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

namespace {

// ---------------------------------------------------------------- helpers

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
  GeometryProgram(std::string name, std::string_view fragment, std::string_view defines) {
    program = gl::Program::graphics(std::move(name), {shaders::visible_vert},
                                    {shaders::abuffer_common_glsl, fragment},
                                    std::string("#define ABUF_FRAGMENT_STAGE\n") + std::string(defines));
    model = program.uniform("u_model");
    object_id = program.uniform("u_object_id");
    view = program.uniform("u_view");
    projection = program.uniform("u_projection");
    size = program.uniform("u_abuf_size");
    tri_base = glGetUniformLocation(program.id(), "u_tri_base");
  }
  explicit operator bool() const { return bool(program); }

  void set_view(const ViewParams& v) const {
    glProgramUniformMatrix4fv(program.id(), view, 1, GL_FALSE, glm::value_ptr(v.view));
    glProgramUniformMatrix4fv(program.id(), projection, 1, GL_FALSE, glm::value_ptr(v.projection));
    glProgramUniform2i(program.id(), size, v.buffer_width(), v.buffer_height());
    GLuint id = program.id();
    glProgramUniform2i(id, program.uniform("u_cam_size"), v.width, v.height);
    glProgramUniform1i(id, program.uniform("u_cam_guard"), v.guard_px);
    glProgramUniform1f(id, program.uniform("u_cam_tan_half_fov_y"), v.tan_half_fov_y);
    glProgramUniform1f(id, program.uniform("u_cam_aspect"), v.aspect);
  }
  // Replays the draw list in order (identical every pass: stencil routing
  // relies on the order, docs/architecture.md §3).
  // Vertex pulling (visible.vert): no attributes, the mesh buffers as SSBOs.
  // With triangle references, u_tri_base = the draw's first entry of the
  // triangle table: the running triangle count in draw order, exactly as
  // build_triangle_table() lays the table out.
  void draw(DrawList draws, GLuint empty_vao) const {
    program.use();
    glBindVertexArray(empty_vao);
    uint32_t first_triangle = 0;
    for (const DrawItem& d : draws) {
      const uint32_t base = first_triangle;
      first_triangle += d.mesh->triangle_count();
      if (d.mesh->index_count() == 0) continue;
      if (tri_base >= 0) glProgramUniform1ui(program.id(), tri_base, base);
      glProgramUniformMatrix4fv(program.id(), model, 1, GL_FALSE, glm::value_ptr(d.model));
      glProgramUniform1ui(program.id(), object_id, d.object_id);
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingMeshPositions, d.mesh->position_buffer());
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingMeshIndices, d.mesh->index_buffer());
      glDrawArrays(GL_TRIANGLES, 0, GLsizei(d.mesh->index_count()));
    }
  }
};

gl::Program make_compute(const char* name, std::string_view source, std::string_view defines) {
  return gl::Program::compute(name, {shaders::abuffer_common_glsl, source}, defines);
}

void set_size(const gl::Program& p, int w, int h) { glProgramUniform2i(p.id(), p.uniform("u_abuf_size"), w, h); }
void set_pool(const gl::Program& p, const NodePool& pool) {
  glProgramUniform1ui(p.id(), p.uniform("u_pool_shift"), pool.shift());
  glProgramUniform1ui(p.id(), p.uniform("u_pool_capacity"), GLuint(pool.capacity()));
}

void zero_buffer(GLuint buffer) {
  const GLuint zero = 0;
  glClearNamedBufferData(buffer, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
}

gl::Texture make_texture_2d(GLenum format, int w, int h) {
  gl::Texture t = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(t.id(), 1, format, w, h);
  glTextureParameteri(t.id(), GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(t.id(), GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  return t;
}

void check_framebuffer(GLuint fbo, const char* what) {
  GLenum s = glCheckNamedFramebufferStatus(fbo, GL_FRAMEBUFFER);
  if (s != GL_FRAMEBUFFER_COMPLETE) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s: framebuffer incomplete (0x%04x)", what, unsigned(s));
    throw std::runtime_error(buf);
  }
}

// Capture state shared by all passes: no culling (both faces are fragments),
// no blending, no scissor, no depth test unless a pass enables it.
void reset_state(int w, int h) {
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glDisable(GL_SCISSOR_TEST);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_STENCIL_TEST);
  glDisable(GL_SAMPLE_MASK);
  glDisable(GL_RASTERIZER_DISCARD);
  glEnable(GL_MULTISAMPLE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  glViewport(0, 0, w, h);
}

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

}  // namespace

// ---------------------------------------------------------------- Impl

struct ABuffer::Impl {
  const GlContext* context = nullptr;
  ABufferOptions options;
  long long max_binding_bytes = 0;
  int samples = 0;  // stencil K

  GeometryProgram visible, count, count_hash, fill, list, stencil;
  gl::Program fullscreen, gather, list_count, list_verify, list_copy;
  gl::Program triangles;  // abuffer_triangles.comp (triangle_refs only)
  PrefixSum scan;

  // Sized per buffer.
  int width = 0, height = 0;
  FragmentBuffer result;
  gl::Framebuffer visible_fbo, empty_fbo, ms_fbo;
  gl::Renderbuffer visible_depth, ms_stencil;
  gl::Texture heads, ms_color;
  gl::Buffer status, cursor, exact;
  gl::VertexArray empty_vao;
  NodePool pool;
  // Fragment buffer allocation plan currently held by `result`.
  SplitPlan frag_plan;
  uint64_t frag_sizes[kMaxFragmentBindings] = {};
  uint64_t ref_sizes[kMaxFragmentBindings] = {};    // result.triangle_refs[b] bytes
  uint64_t table_sizes[kMaxFragmentBindings] = {};  // result.triangles[b] bytes

  ABufferStats stats;
  bool stencil_exact = true;
  bool stencil_multisample_capture = true;  // chosen by the self-test
  std::string self_test;

  Impl(const GlContext& ctx, ABufferOptions opt);
  void validate(const ViewParams& view, DrawList draws) const;
  void ensure_size(int w, int h);
  void visible_pass(const ViewParams& view, DrawList draws);
  void capture_two_pass(const ViewParams& view, DrawList draws);
  void capture_list(const ViewParams& view, DrawList draws);
  void capture_stencil(const ViewParams& view, DrawList draws);
  void compact(bool verify, uint32_t cap);
  void allocate_fragments(uint64_t total);
  void bind_fragments_for_write(const gl::Program& p, GLuint refs_binding) const;
  void build_triangle_table(const ViewParams& view, DrawList draws);
  std::array<uint32_t, kStatusWords> read_status() const {
    std::array<uint32_t, kStatusWords> s{};
    read_u32(status.id(), 0, kStatusWords, s.data());
    return s;
  }
  void self_test_stencil();
  void capture(const ViewParams& view, DrawList draws);
};

ABuffer::Impl::Impl(const GlContext& ctx, ABufferOptions opt) : context(&ctx), options(opt) {
  const GlLimits& lim = ctx.limits();
  max_binding_bytes = lim.max_ssbo_block_bytes;
  if (options.max_binding_bytes > 0) max_binding_bytes = std::min(max_binding_bytes, options.max_binding_bytes);
  GLint frag_blocks = 0, comp_blocks = 0, vert_blocks = 0;
  glGetIntegerv(GL_MAX_FRAGMENT_SHADER_STORAGE_BLOCKS, &frag_blocks);
  glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &comp_blocks);
  glGetIntegerv(GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS, &vert_blocks);
  if (vert_blocks < 2)
    throw std::runtime_error("A-buffer: vertex pulling needs 2 vertex-shader SSBO blocks, the driver allows " +
                             std::to_string(vert_blocks));
  if (frag_blocks < kSsboBlocksNeeded || comp_blocks < kSsboBlocksNeeded)
    throw std::runtime_error("A-buffer: the driver allows " + std::to_string(frag_blocks) + " fragment / " +
                             std::to_string(comp_blocks) + " compute SSBO blocks, " +
                             std::to_string(kSsboBlocksNeeded) + " needed");
  if (options.initial_pool_fragments == 0) options.initial_pool_fragments = 1;
  const bool refs = options.triangle_refs;
  if (refs) {
    // Worst stage: the list copy (offsets, 4 fragment, 4 pool, 4 ref blocks).
    const int need = 13;
    if (frag_blocks < need - 2 || comp_blocks < need)
      throw std::runtime_error("A-buffer triangle references: the driver allows " + std::to_string(frag_blocks) +
                               " fragment / " + std::to_string(comp_blocks) + " compute SSBO blocks, " +
                               std::to_string(need - 2) + " / " + std::to_string(need) + " needed");
    pool = NodePool(kNodeBytesWithTriangle);
    triangles = make_compute("abuffer triangle table", shaders::abuffer_triangles_comp, "");
  }
  // ABUF_TRIANGLES changes the node layout, so every program touching nodes
  // or writing fragments gets it; the count and visible passes do not.
  const std::string tri = refs ? "#define ABUF_TRIANGLES\n" : "";
  const std::string fill_refs = refs ? tri + "#define ABUF_REFS0 " + std::to_string(kBindingFillRefs0) + "\n" : "";
  const std::string copy_refs = refs ? tri + "#define ABUF_REFS0 " + std::to_string(kBindingCopyRefs0) + "\n" : "";

  visible = GeometryProgram("visible", shaders::visible_frag, "");
  scan = PrefixSum(lim);
  status = gl::make_buffer(kStatusWords * 4, nullptr, GL_DYNAMIC_STORAGE_BIT);
  empty_fbo = gl::make_framebuffer();
  empty_vao = gl::make_vertex_array();
  switch (options.mode) {
    case ABufferMode::TwoPass:
      count = GeometryProgram("abuffer capture (count)", shaders::abuffer_capture_frag, "#define CAPTURE_COUNT\n");
      fill = GeometryProgram("abuffer capture (fill)", shaders::abuffer_capture_frag,
                             "#define CAPTURE_FILL\n#define ABUF_STATUS\n#define ABUF_WRITE_FRAGMENTS\n" + fill_refs);
      break;
    case ABufferMode::LinkedList:
      list = GeometryProgram("abuffer capture (list)", shaders::abuffer_capture_frag,
                             "#define CAPTURE_LIST\n#define ABUF_STATUS\n#define ABUF_POOL\n" + tri);
      break;
    case ABufferMode::StencilRouted:
      count_hash = GeometryProgram("abuffer capture (exact count)", shaders::abuffer_capture_frag,
                                   "#define CAPTURE_COUNT_HASH\n");
      stencil = GeometryProgram("abuffer capture (stencil)", shaders::abuffer_capture_frag,
                                "#define CAPTURE_STENCIL\n" + tri);
      fullscreen = gl::Program::graphics("abuffer fullscreen", {shaders::abuffer_fullscreen_vert},
                                         {shaders::abuffer_fullscreen_frag});
      gather = make_compute("abuffer stencil gather", shaders::abuffer_stencil_gather_comp,
                            "#define ABUF_POOL\n#define ABUF_STATUS\n" + tri);
      list_verify = make_compute("abuffer list count (verify)", shaders::abuffer_list_count_comp,
                                 "#define ABUF_POOL\n#define ABUF_STATUS\n#define VERIFY\n" + tri);
      // K = min(8, GL_MAX_SAMPLES), also bounded by the integer-format limit
      // (the RG32UI attachment).
      {
        GLint int_samples = 0;
        glGetIntegerv(GL_MAX_INTEGER_SAMPLES, &int_samples);
        samples = std::min({8, lim.max_samples, int(int_samples)});
        if (samples < 2) throw std::runtime_error("A-buffer stencil mode: the driver has no multisampling");
      }
      break;
  }
  if (options.mode != ABufferMode::TwoPass) {
    list_count = make_compute("abuffer list count", shaders::abuffer_list_count_comp,
                              "#define ABUF_POOL\n#define ABUF_STATUS\n" + tri);
    list_copy = make_compute("abuffer list copy", shaders::abuffer_list_copy_comp,
                             "#define ABUF_POOL\n#define ABUF_WRITE_FRAGMENTS\n" + copy_refs);
  }
  gl::check_error("A-buffer programs");
  if (options.mode == ABufferMode::StencilRouted) self_test_stencil();
}

void ABuffer::Impl::validate(const ViewParams& view, DrawList draws) const {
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

void ABuffer::Impl::ensure_size(int w, int h) {
  if (w == width && h == height) return;
  width = w;
  height = h;
  uint64_t n = uint64_t(w) * uint64_t(h);
  result.width = w;
  result.height = h;
  result.visible_depth = make_texture_2d(GL_R32F, w, h);
  result.visible_id = make_texture_2d(GL_R32UI, w, h);
  result.visible_normal = make_texture_2d(GL_RGBA32F, w, h);
  result.offsets = gl::make_buffer(GLsizeiptr((n + 1) * 4), nullptr, GL_DYNAMIC_STORAGE_BIT);

  visible_fbo = gl::make_framebuffer();
  visible_depth = gl::make_renderbuffer();
  glNamedRenderbufferStorage(visible_depth.id(), GL_DEPTH_COMPONENT32F, w, h);
  glNamedFramebufferTexture(visible_fbo.id(), GL_COLOR_ATTACHMENT0, result.visible_depth.id(), 0);
  glNamedFramebufferTexture(visible_fbo.id(), GL_COLOR_ATTACHMENT1, result.visible_id.id(), 0);
  glNamedFramebufferTexture(visible_fbo.id(), GL_COLOR_ATTACHMENT2, result.visible_normal.id(), 0);
  glNamedFramebufferRenderbuffer(visible_fbo.id(), GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, visible_depth.id());
  const GLenum bufs[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
  glNamedFramebufferDrawBuffers(visible_fbo.id(), 3, bufs);
  check_framebuffer(visible_fbo.id(), "A-buffer visible-surface pass");

  // Attachment-less single-sample framebuffer: the count/fill/list passes
  // only write SSBOs and images (ARB_framebuffer_no_attachments, GL 4.3).
  glNamedFramebufferParameteri(empty_fbo.id(), GL_FRAMEBUFFER_DEFAULT_WIDTH, w);
  glNamedFramebufferParameteri(empty_fbo.id(), GL_FRAMEBUFFER_DEFAULT_HEIGHT, h);
  glNamedFramebufferParameteri(empty_fbo.id(), GL_FRAMEBUFFER_DEFAULT_SAMPLES, 0);
  check_framebuffer(empty_fbo.id(), "A-buffer capture (no attachments)");

  if (options.mode == ABufferMode::TwoPass) {
    cursor = gl::make_buffer(GLsizeiptr(n * 4), nullptr, 0);
  } else {
    heads = make_texture_2d(GL_R32UI, w, h);
  }
  if (options.mode == ABufferMode::StencilRouted) {
    exact = gl::make_buffer(GLsizeiptr(2 * n * 4), nullptr, 0);
    // Fixed sample locations: required when textures and renderbuffers are
    // mixed in one framebuffer (GL 4.5 §9.4.2).
    ms_color = gl::make_texture(GL_TEXTURE_2D_MULTISAMPLE);
    // RGBA32UI with triangle references: (depth bits, id_flags, triangle, 0).
    glTextureStorage2DMultisample(ms_color.id(), samples, options.triangle_refs ? GL_RGBA32UI : GL_RG32UI, w, h,
                                  GL_TRUE);
    ms_stencil = gl::make_renderbuffer();
    glNamedRenderbufferStorageMultisample(ms_stencil.id(), samples, GL_DEPTH24_STENCIL8, w, h);
    GLint tex_samples = 0, rb_samples = 0;
    glGetTextureLevelParameteriv(ms_color.id(), 0, GL_TEXTURE_SAMPLES, &tex_samples);
    glGetNamedRenderbufferParameteriv(ms_stencil.id(), GL_RENDERBUFFER_SAMPLES, &rb_samples);
    if (tex_samples != samples || rb_samples != samples)
      throw std::runtime_error("A-buffer stencil mode: asked for " + std::to_string(samples) +
                               " samples, got colour " + std::to_string(tex_samples) + " / stencil " +
                               std::to_string(rb_samples));
    ms_fbo = gl::make_framebuffer();
    glNamedFramebufferTexture(ms_fbo.id(), GL_COLOR_ATTACHMENT0, ms_color.id(), 0);
    glNamedFramebufferRenderbuffer(ms_fbo.id(), GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, ms_stencil.id());
    check_framebuffer(ms_fbo.id(), "A-buffer stencil-routed FBO");
  }
  gl::check_error("A-buffer resources");
}

void ABuffer::Impl::allocate_fragments(uint64_t total) {
  SplitPlan plan = plan_split(total, sizeof(Fragment), max_binding_bytes, kMaxFragmentBindings, "fragment buffer");
  bool reuse = result.fragment_bindings == plan.bindings && frag_plan.per_binding == plan.per_binding;
  for (int b = 0; reuse && b < plan.bindings; ++b) {
    uint64_t count = std::min<uint64_t>(plan.per_binding, std::max<uint64_t>(total, 1) - uint64_t(b) * plan.per_binding);
    if (frag_sizes[b] < count * sizeof(Fragment)) reuse = false;
  }
  if (!reuse) {
    for (int b = 0; b < kMaxFragmentBindings; ++b) {
      result.fragments[b].reset();
      frag_sizes[b] = 0;
    }
    for (int b = 0; b < plan.bindings; ++b) {
      uint64_t count = std::min<uint64_t>(plan.per_binding, std::max<uint64_t>(total, 1) - uint64_t(b) * plan.per_binding);
      frag_sizes[b] = count * sizeof(Fragment);
      result.fragments[b] = gl::make_buffer(GLsizeiptr(frag_sizes[b]), nullptr, GL_DYNAMIC_STORAGE_BIT);
    }
    frag_plan = plan;
  }
  result.fragment_bindings = plan.bindings;
  result.fragments_per_binding = plan.per_binding;
  result.fragment_count = total;
  if (options.triangle_refs) {
    // One uint32 per fragment, split like the fragments (same records per
    // binding, so the shaders index both with u_out_shift / the fragment shift).
    for (int b = 0; b < plan.bindings; ++b) {
      uint64_t count = std::min<uint64_t>(plan.per_binding, std::max<uint64_t>(total, 1) - uint64_t(b) * plan.per_binding);
      uint64_t bytes = count * kTriangleRefBytes;
      if (!result.triangle_refs[b] || ref_sizes[b] < bytes || !reuse) {
        result.triangle_refs[b] = gl::make_buffer(GLsizeiptr(bytes), nullptr, GL_DYNAMIC_STORAGE_BIT);
        ref_sizes[b] = bytes;
      }
    }
    for (int b = plan.bindings; b < kMaxFragmentBindings; ++b) {
      result.triangle_refs[b].reset();
      ref_sizes[b] = 0;
    }
    result.triangle_ref_bindings = plan.bindings;
  }
  gl::check_error("fragment buffer allocation");
}

void ABuffer::Impl::bind_fragments_for_write(const gl::Program& p, GLuint refs_binding) const {
  for (int b = 0; b < kMaxFragmentBindings; ++b) {
    const gl::Buffer& buf = b < result.fragment_bindings ? result.fragments[b] : result.fragments[0];
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingFragments0 + GLuint(b), buf.id());
    if (options.triangle_refs) {
      const gl::Buffer& r = b < result.triangle_ref_bindings ? result.triangle_refs[b] : result.triangle_refs[0];
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, refs_binding + GLuint(b), r.id());
    }
  }
  glProgramUniform1ui(p.id(), p.uniform("u_out_shift"), frag_plan.shift);
}

// The per-frame triangle table (ABufferOptions::triangle_refs): entry
// base(draw) + t = view-space corners of the draw's triangle t, base(draw) =
// the triangles of the draws before it (GeometryProgram::draw sets the same
// u_tri_base). One dispatch per draw (abuffer_triangles.comp).
void ABuffer::Impl::build_triangle_table(const ViewParams& view, DrawList draws) {
  FinishTimer t;
  uint64_t total = 0;
  for (const DrawItem& d : draws) total += d.mesh->triangle_count();
  if (total >= (uint64_t(1) << 32))
    throw std::runtime_error("A-buffer triangle table: " + std::to_string(total) +
                             " triangles in one frame exceed the 32-bit triangle reference");
  const size_t record = kTriangleFloats * sizeof(float);
  SplitPlan plan = plan_split(total, record, max_binding_bytes, kMaxFragmentBindings, "A-buffer triangle table");
  for (int b = 0; b < kMaxFragmentBindings; ++b) {
    if (b >= plan.bindings) {
      result.triangles[b].reset();
      table_sizes[b] = 0;
      continue;
    }
    uint64_t count = std::min<uint64_t>(plan.per_binding, std::max<uint64_t>(total, 1) - uint64_t(b) * plan.per_binding);
    uint64_t bytes = count * record;
    if (!result.triangles[b] || table_sizes[b] < bytes) {
      // Headroom: the drawn set changes from frame to frame.
      bytes = std::min<uint64_t>(uint64_t(plan.per_binding) * record, bytes + bytes / 4);
      result.triangles[b] = gl::make_buffer(GLsizeiptr(bytes), nullptr, 0);
      table_sizes[b] = bytes;
    }
  }
  result.triangle_bindings = plan.bindings;
  result.triangles_per_binding = plan.per_binding;
  result.triangle_count = total;
  for (int b = 0; b < kMaxFragmentBindings; ++b) {
    const gl::Buffer& buf = b < plan.bindings ? result.triangles[b] : result.triangles[0];
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingTableOut0 + GLuint(b), buf.id());
  }
  const GLuint id = triangles.id();
  glProgramUniformMatrix4fv(id, triangles.uniform("u_view"), 1, GL_FALSE, glm::value_ptr(view.view));
  glProgramUniform1ui(id, triangles.uniform("u_tri_shift"), plan.shift);
  triangles.use();
  const uint64_t max_groups = uint64_t(std::max(1, context->limits().max_work_groups[0]));
  uint64_t base = 0;
  for (const DrawItem& d : draws) {
    const uint32_t n = d.mesh->triangle_count();
    if (n > 0) {
      glProgramUniformMatrix4fv(id, triangles.uniform("u_model"), 1, GL_FALSE, glm::value_ptr(d.model));
      glProgramUniform1ui(id, triangles.uniform("u_tri_base"), GLuint(base));
      glProgramUniform1ui(id, triangles.uniform("u_count"), n);
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingMeshPositions, d.mesh->position_buffer());
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingMeshIndices, d.mesh->index_buffer());
      for (uint64_t first = 0; first < n; first += 64 * max_groups) {
        glProgramUniform1ui(id, triangles.uniform("u_first"), GLuint(first));
        glDispatchCompute(GLuint(std::min<uint64_t>(max_groups, div_up(n - first, 64))), 1, 1);
      }
    }
    base += n;
  }
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  gl::check_error("A-buffer triangle table");
  stats.triangle_table_ms = t.ms();
}

// ---------------------------------------------------------------- visible pass

void ABuffer::Impl::visible_pass(const ViewParams& view, DrawList draws) {
  FinishTimer t;
  glBindFramebuffer(GL_FRAMEBUFFER, visible_fbo.id());
  reset_state(width, height);
  const float inf[4] = {std::numeric_limits<float>::infinity(), 0, 0, 0};
  const GLuint zero_u[4] = {0, 0, 0, 0};
  const float zero_f[4] = {0, 0, 0, 0};
  glClearNamedFramebufferfv(visible_fbo.id(), GL_COLOR, 0, inf);
  glClearNamedFramebufferuiv(visible_fbo.id(), GL_COLOR, 1, zero_u);
  glClearNamedFramebufferfv(visible_fbo.id(), GL_COLOR, 2, zero_f);
  const float one = 1.0f;
  glClearNamedFramebufferfv(visible_fbo.id(), GL_DEPTH, 0, &one);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  // gl_FragDepth = depth * 2^-k with 2^k >= 2 * far: exact and below 1.
  int k = int(std::ceil(std::log2(std::max(view.far, 1e-3f)))) + 1;
  glProgramUniform1f(visible.program.id(), visible.program.uniform("u_depth_scale"), std::ldexp(1.0f, -k));
  visible.set_view(view);
  visible.draw(draws, empty_vao.id());
  glDisable(GL_DEPTH_TEST);
  gl::check_error("A-buffer visible-surface pass");
  stats.visible_ms = t.ms();
}

// ---------------------------------------------------------------- two-pass

void ABuffer::Impl::capture_two_pass(const ViewParams& view, DrawList draws) {
  uint64_t n = uint64_t(width) * uint64_t(height);
  glBindFramebuffer(GL_FRAMEBUFFER, empty_fbo.id());
  reset_state(width, height);
  double pass_ms = 0;
  // Pass 1: count (per-pixel atomic add).
  {
    FinishTimer t;
    zero_buffer(result.offsets.id());
    zero_buffer(status.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, result.offsets.id());
    count.set_view(view);
    count.draw(draws, empty_vao.id());
    gl::check_error("A-buffer two-pass: count pass");
    pass_ms += t.ms();
  }
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  scan.run(result.offsets.id(), n + 1, true, status.id());
  uint32_t total = 0;
  read_u32(result.offsets.id(), n, 1, &total);
  auto st = read_status();
  result.max_depth_complexity = st[kMaxCount];
  allocate_fragments(total);
  // Pass 2: fill, each fragment at offsets[p] + (per-pixel cursor)++.
  {
    FinishTimer t;
    glCopyNamedBufferSubData(result.offsets.id(), cursor.id(), 0, 0, GLsizeiptr(n * 4));
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingOffsets, result.offsets.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCursor, cursor.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, status.id());
    bind_fragments_for_write(fill.program, kBindingFillRefs0);
    fill.set_view(view);
    glBindFramebuffer(GL_FRAMEBUFFER, empty_fbo.id());
    fill.draw(draws, empty_vao.id());
    gl::check_error("A-buffer two-pass: fill pass");
    pass_ms += t.ms();
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  st = read_status();
  // The fill pass must see exactly the fragments the count pass saw; a
  // refusal means the rasteriser was not deterministic: flagged, not hidden.
  stats.dropped_fragments = st[kOverflow];
  stats.passes = 2;
  stats.ms_per_pass = pass_ms / 2;
}

// ---------------------------------------------------------------- linked lists

void ABuffer::Impl::capture_list(const ViewParams& view, DrawList draws) {
  uint64_t n = uint64_t(width) * uint64_t(height);
  (void)n;
  pool.reserve(options.initial_pool_fragments, false, max_binding_bytes);
  double pass_ms = 0;
  const GLuint end = kEndOfList;
  for (int attempt = 0;; ++attempt) {
    FinishTimer t;
    glBindFramebuffer(GL_FRAMEBUFFER, empty_fbo.id());
    reset_state(width, height);
    glClearTexImage(heads.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, &end);
    zero_buffer(status.id());
    glBindImageTexture(0, heads.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, status.id());
    pool.bind();
    set_pool(list.program, pool);
    list.set_view(view);
    list.draw(draws, empty_vao.id());
    gl::check_error("A-buffer list: capture pass");
    stats.passes++;
    uint32_t used = 0;
    read_u32(status.id(), kNodeCounter, 1, &used);
    pass_ms += t.ms();
    if (used <= pool.capacity()) break;
    // Overflow: the counter kept counting past the pool, so it is the exact
    // need. Grow (25% headroom for the next frames) and re-draw — never drop.
    if (attempt >= 3) throw std::runtime_error("A-buffer list: the pool still overflows after growing 3 times");
    pool.reserve(uint64_t(used) + uint64_t(used) / 4, false, max_binding_bytes);
  }
  stats.ms_per_pass = pass_ms / stats.passes;
  compact(false, 0);
}

// ---------------------------------------------------------------- compaction

void ABuffer::Impl::compact(bool verify, uint32_t cap) {
  uint64_t n = uint64_t(width) * uint64_t(height);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  const gl::Program& counter = verify ? list_verify : list_count;
  set_size(counter, width, height);
  set_pool(counter, pool);
  if (verify) glProgramUniform1ui(counter.id(), counter.uniform("u_cap"), cap);
  glBindImageTexture(0, heads.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32UI);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, result.offsets.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, status.id());
  if (verify) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCursor, exact.id());
  pool.bind();
  counter.use();
  glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  scan.run(result.offsets.id(), n + 1, true, status.id());
  uint32_t total = 0;
  read_u32(result.offsets.id(), n, 1, &total);
  auto st = read_status();
  result.max_depth_complexity = st[kMaxCount];
  if (verify) {
    stats.misrouted_pixels = st[kMisrouted];
    stats.misrouted_fragments = st[kMisroutedFrags];
    stats.dropped_fragments += st[kDropped];
  }
  stats.dropped_fragments += st[kOverflow];
  allocate_fragments(total);
  set_size(list_copy, width, height);
  set_pool(list_copy, pool);
  bind_fragments_for_write(list_copy, kBindingCopyRefs0);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingOffsets, result.offsets.id());
  pool.bind();
  list_copy.use();
  glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl::check_error("A-buffer compaction");
}

// ---------------------------------------------------------------- stencil routing

// Myers & Bavoil 2007, "Stencil Routed A-Buffer": pass i initialises sample
// s's stencil to 2 + s + i*K; the capture tests EQUAL 2 and decrements on
// every outcome, so fragment j of a pixel lands in sample j - i*K (if that is
// in 0..K-1) and every other sample just counts down. An 8-bit stencil caps
// fragment j at 253 (init 255): 254 fragments.
void ABuffer::Impl::capture_stencil(const ViewParams& view, DrawList draws) {
  const uint64_t n = uint64_t(width) * uint64_t(height);
  const int K = samples;
  const int max_passes = std::max(1, std::min(options.max_stencil_passes, int(div_up(254, K))));

  // Exact per-pixel count + checksum (single-sample, pixel-centre
  // rasterisation, like the other modes) to verify the routing per pixel.
  {
    FinishTimer t;
    glBindFramebuffer(GL_FRAMEBUFFER, empty_fbo.id());
    reset_state(width, height);
    zero_buffer(exact.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, exact.id());
    count_hash.set_view(view);
    count_hash.draw(draws, empty_vao.id());
    gl::check_error("A-buffer stencil: exact count pass");
    stats.verify_ms += t.ms();
  }

  const GLuint end = kEndOfList;
  glClearTexImage(heads.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, &end);
  zero_buffer(status.id());
  stencil.set_view(view);
  set_size(gather, width, height);
  glProgramUniform1i(gather.id(), gather.uniform("u_samples"), 0);
  glProgramUniform1i(gather.id(), gather.uniform("u_sample_count"), K);
  gl::Query query = gl::make_query(GL_SAMPLES_PASSED);
  uint64_t used = 0;
  bool cap_hit = false;
  double pass_ms = 0;
  for (int i = 0; i < max_passes; ++i) {
    FinishTimer t;
    // Staging room for this pass: at most K new fragments per pixel. Grow
    // geometrically (each growth copies the pool), within the binding limit.
    uint64_t need = std::max<uint64_t>(used + uint64_t(K) * n, options.initial_pool_fragments);
    if (need > pool.capacity()) {
      uint64_t limit = max_records(pool.record_bytes(), max_binding_bytes, kMaxPoolBindings);
      pool.reserve(std::max(need, std::min(limit, 2 * pool.capacity())), true, max_binding_bytes);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, ms_fbo.id());
    reset_state(width, height);
    const GLuint zero_u[4] = {0, 0, 0, 0};
    glClearNamedFramebufferuiv(ms_fbo.id(), GL_COLOR, 0, zero_u);  // id_flags 0 = sample not written

    // Routing values, one full-screen draw per sample (sample mask needs
    // GL_MULTISAMPLE enabled). Samples past fragment 253 get 0: never routed.
    glEnable(GL_STENCIL_TEST);
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    glEnable(GL_SAMPLE_MASK);
    glStencilOp(GL_REPLACE, GL_REPLACE, GL_REPLACE);
    int last_sample = 0;
    fullscreen.use();
    glBindVertexArray(empty_vao.id());
    for (int s = 0; s < K; ++s) {
      int value = 2 + s + i * K;
      if (value <= 255) last_sample = s;
      glStencilFunc(GL_ALWAYS, value <= 255 ? value : 0, 0xff);
      glSampleMaski(0, 1u << s);
      glDrawArrays(GL_TRIANGLES, 0, 3);
    }
    glDisable(GL_SAMPLE_MASK);

    // Capture. Myers & Bavoil disable GL_MULTISAMPLE so every fragment covers
    // all samples; llvmpipe then applies sample 0's stencil result to every
    // sample (docs/architecture.md §8), so the self-test picks what this driver needs.
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glStencilFunc(GL_EQUAL, 2, 0xff);
    glStencilOp(GL_DECR, GL_DECR, GL_DECR);
    if (!stencil_multisample_capture) glDisable(GL_MULTISAMPLE);
    stencil.draw(draws, empty_vao.id());
    glEnable(GL_MULTISAMPLE);

    // Overflow: pixels whose last routing sample counted down to 0 received
    // more fragments than this pass could hold.
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    glStencilFunc(GL_EQUAL, 0, 0xff);
    glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
    glEnable(GL_SAMPLE_MASK);
    glSampleMaski(0, 1u << last_sample);
    fullscreen.use();
    glBindVertexArray(empty_vao.id());
    glBeginQuery(GL_SAMPLES_PASSED, query.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glEndQuery(GL_SAMPLES_PASSED);
    glDisable(GL_SAMPLE_MASK);
    glDisable(GL_STENCIL_TEST);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    gl::check_error("A-buffer stencil: routed pass");

    // Copy the written samples into the per-pixel staging lists.
    glBindTextureUnit(0, ms_color.id());
    glBindImageTexture(0, heads.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, status.id());
    pool.bind();
    set_pool(gather, pool);
    gather.use();
    glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    glBindTextureUnit(0, 0);
    gl::check_error("A-buffer stencil: gather");

    GLuint64 overflowing = 0;
    glGetQueryObjectui64v(query.id(), GL_QUERY_RESULT, &overflowing);
    uint32_t counter = 0;
    read_u32(status.id(), kNodeCounter, 1, &counter);
    used = counter;
    stats.passes++;
    pass_ms += t.ms();
    if (overflowing == 0) break;
    if (i + 1 == max_passes) {
      cap_hit = true;
      stats.overflow_pixels = overflowing;
    }
  }
  stats.ms_per_pass = pass_ms / stats.passes;
  FinishTimer t;
  uint32_t cap = cap_hit ? uint32_t(std::min(254, max_passes * K)) : 0xffffffffu;
  compact(true, cap);
  stats.verify_ms += t.ms();  // the compaction's comparison rides along the count walk
}

// Start-up self-test: a few full-screen triangles (every sample of every
// pixel covered) and a few random triangles (edge pixels), each compared per
// pixel against the exact count + checksum, with GL_MULTISAMPLE off (the
// paper's recipe) and on (what llvmpipe needs, docs/architecture.md §8).
void ABuffer::Impl::self_test_stencil() {
  Camera cam;
  cam.position = {0, 0, 3};
  cam.target = {0, 0, 0};
  cam.width = cam.height = 48;
  cam.near = 0.1f;
  cam.far = 20.0f;
  ViewParams view = make_view(cam, 0);
  // One triangle far larger than the frustum at z in [-1, 1]: no edges on screen.
  const float big[] = {-50, -50, 0, 50, -50, 0, 0, 60, 0};
  const uint32_t tri_idx[] = {0, 1, 2};
  GpuMesh full(big, tri_idx);
  std::mt19937 rng(20070501);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  std::vector<float> pos;
  std::vector<uint32_t> idx;
  for (int t = 0; t < 12; ++t) {
    for (int v = 0; v < 3; ++v) {
      pos.push_back(u(rng));
      pos.push_back(u(rng));
      pos.push_back(u(rng) * 0.5f);
      idx.push_back(uint32_t(idx.size()));
    }
  }
  GpuMesh random(pos, idx);
  std::vector<DrawItem> quads, tris;
  for (int i = 0; i < samples + 1; ++i)  // K + 1: two passes
    quads.push_back({&full, uint32_t(i + 1), glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.1f * float(i)))});
  tris.push_back({&random, 1, glm::mat4(1.0f)});

  struct Outcome {
    uint64_t full_bad = 0, tri_bad = 0;  // pixels whose fragments differ from the exact count
    bool full_passes_ok = false;         // K+1 layers took exactly 2 passes
    bool ok_full() const { return full_bad == 0 && full_passes_ok; }
    bool ok() const { return ok_full() && tri_bad == 0; }
  };
  // The driver is under test, not the caller's memory limits.
  const long long caller_limit = max_binding_bytes;
  max_binding_bytes = context->limits().max_ssbo_block_bytes;
  auto run = [&](bool ms) {
    stencil_multisample_capture = ms;
    Outcome o;
    capture(view, quads);
    o.full_bad = stats.misrouted_pixels;
    o.full_passes_ok = stats.passes == 2 && stats.dropped_fragments == 0;
    capture(view, tris);
    o.tri_bad = stats.misrouted_pixels;
    return o;
  };
  Outcome off = run(false);
  Outcome on = run(true);
  max_binding_bytes = caller_limit;
  pool = NodePool(pool.record_bytes());  // re-allocated under the caller's limit
  if (off.ok()) {
    stencil_multisample_capture = false;
    stencil_exact = true;
  } else if (on.ok()) {
    stencil_multisample_capture = true;
    stencil_exact = true;
  } else {
    // Neither is exact: keep the configuration that at least routes fully
    // covered pixels; every capture then reports its misrouted pixels.
    stencil_multisample_capture = !off.ok_full() && on.ok_full();
    stencil_exact = false;
  }
  const uint64_t px = uint64_t(cam.width) * uint64_t(cam.height);
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "stencil routing self-test on %s (K=%d, %dx%d): GL_MULTISAMPLE off: full-screen %llu/%llu "
                "pixels wrong, random triangles %llu/%llu; on: full-screen %llu/%llu, random triangles %llu/%llu; "
                "capturing with GL_MULTISAMPLE %s, %s",
                context->renderer().c_str(), samples, cam.width, cam.height, (unsigned long long)off.full_bad,
                (unsigned long long)px, (unsigned long long)off.tri_bad, (unsigned long long)px,
                (unsigned long long)on.full_bad, (unsigned long long)px, (unsigned long long)on.tri_bad,
                (unsigned long long)px, stencil_multisample_capture ? "on" : "off",
                stencil_exact ? "exact" : "NOT exact on partially covered pixels (reported per capture)");
  self_test = buf;
  stats = {};
}

// ---------------------------------------------------------------- capture

void ABuffer::Impl::capture(const ViewParams& view, DrawList draws) {
  validate(view, draws);
  gl::check_error("A-buffer capture (GL error pending on entry)");
  ensure_size(view.buffer_width(), view.buffer_height());
  stats = {};
  stats.mode = options.mode;
  stats.stencil_exact = stencil_exact;
  stats.samples_per_pass = options.mode == ABufferMode::StencilRouted ? samples : 0;
  visible_pass(view, draws);
  FinishTimer t;
  if (options.triangle_refs) build_triangle_table(view, draws);
  switch (options.mode) {
    case ABufferMode::TwoPass: capture_two_pass(view, draws); break;
    case ABufferMode::LinkedList: capture_list(view, draws); break;
    case ABufferMode::StencilRouted: capture_stencil(view, draws); break;
  }
  stats.capture_ms = t.ms();
  stats.fragments = result.fragment_count;
  stats.max_depth_complexity = result.max_depth_complexity;
  stats.node_bytes = options.mode == ABufferMode::TwoPass ? 0u : uint32_t(pool.record_bytes());
  if (options.triangle_refs) {
    stats.triangle_refs = true;
    stats.triangles = result.triangle_count;
    stats.triangle_table_bytes = result.triangle_count * kTriangleFloats * sizeof(float);
    stats.ref_bytes_per_fragment = kTriangleRefBytes;
    stats.triangle_ref_bytes = result.fragment_count * kTriangleRefBytes;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glBindVertexArray(0);
  glUseProgram(0);
  reset_state(width, height);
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
  return impl_->result;
}
const FragmentBuffer& ABuffer::result() const { return impl_->result; }
const ABufferStats& ABuffer::stats() const { return impl_->stats; }
const std::string& ABuffer::self_test_report() const { return impl_->self_test; }

}  // namespace ssdf
