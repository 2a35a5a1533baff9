// abuffer_core.cpp — what every capture mode of ssdf::ABuffer shares
// (abuffer_capture.hpp): the GL helpers, the visible-surface pass, the
// FragmentBuffer's allocation and the per-frame triangle table.
#include "abuffer_capture.hpp"

#include "ssdf_embedded.hpp"

#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

namespace ssdf::detail {

// ---------------------------------------------------------------- helpers

GeometryProgram::GeometryProgram(std::string name, std::string_view fragment, std::string_view defines) {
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

void GeometryProgram::set_view(const ViewParams& v) const {
  glProgramUniformMatrix4fv(program.id(), view, 1, GL_FALSE, glm::value_ptr(v.view));
  glProgramUniformMatrix4fv(program.id(), projection, 1, GL_FALSE, glm::value_ptr(v.projection));
  glProgramUniform2i(program.id(), size, v.buffer_width(), v.buffer_height());
  GLuint id = program.id();
  glProgramUniform2i(id, program.uniform("u_cam_size"), v.width, v.height);
  glProgramUniform1i(id, program.uniform("u_cam_guard"), v.guard_px);
  glProgramUniform1f(id, program.uniform("u_cam_tan_half_fov_y"), v.tan_half_fov_y);
  glProgramUniform1f(id, program.uniform("u_cam_aspect"), v.aspect);
}

// Vertex pulling (visible.vert): no attributes, the mesh buffers as SSBOs.
// With triangle references, u_tri_base = the draw's first entry of the
// triangle table: the running triangle count in draw order, exactly as
// build_triangle_table() lays the table out.
void GeometryProgram::draw(DrawList draws, GLuint empty_vao) const {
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


// ---------------------------------------------------------------- CaptureCore

CaptureCore::CaptureCore(const GlContext& ctx, ABufferOptions opt) : context(&ctx), options(opt) {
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
  if (options.triangle_refs) {
    // Worst stage: the list copy (offsets, 4 fragment, 4 pool, 4 ref blocks).
    const int need = 13;
    if (frag_blocks < need - 2 || comp_blocks < need)
      throw std::runtime_error("A-buffer triangle references: the driver allows " + std::to_string(frag_blocks) +
                               " fragment / " + std::to_string(comp_blocks) + " compute SSBO blocks, " +
                               std::to_string(need - 2) + " / " + std::to_string(need) + " needed");
    triangles = make_compute("abuffer triangle table", shaders::abuffer_triangles_comp, "");
  }
  visible = GeometryProgram("visible", shaders::visible_frag, "");
  scan = PrefixSum(lim);
  status = gl::make_buffer(kStatusWords * sizeof(uint32_t), nullptr, GL_DYNAMIC_STORAGE_BIT);
  empty_fbo = gl::make_framebuffer();
  empty_vao = gl::make_vertex_array();
}

void CaptureCore::collect_programs(std::vector<const gl::Program*>& out) const {
  out.push_back(&visible.program);
  if (triangles) out.push_back(&triangles);
  scan.collect_programs(out);
}

bool CaptureCore::resize(int w, int h) {
  if (w == width && h == height) return false;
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

  gl::check_error("A-buffer resources");
  return true;
}

void CaptureCore::allocate_fragments(uint64_t total) {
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

void CaptureCore::bind_fragments_for_write(const gl::Program& p, GLuint refs_binding) const {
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
void CaptureCore::build_triangle_table(const ViewParams& view, DrawList draws) {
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

void CaptureCore::visible_pass(const ViewParams& view, DrawList draws) {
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

}  // namespace ssdf::detail
