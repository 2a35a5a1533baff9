// The visibility / relevance passes (see visibility_pass.hpp).
#include "visibility_pass.hpp"

#include "vgr_embedded.hpp"

#include <ssdf/shader_interface.hpp>

#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace vgr::glseam {

namespace {

// The camera's projection with its z row replaced: clip z = near, so with
// ZERO_TO_ONE clipping window z = near / w = near / linear depth (1 at the
// near plane, -> 0 at infinity). Rows x, y, w are untouched.
glm::mat4 reversed_z(const ssdf::ViewParams& v) {
  glm::mat4 p = v.projection;
  p[0][2] = 0.0f;
  p[1][2] = 0.0f;
  p[2][2] = 0.0f;
  p[3][2] = v.near;
  return p;
}

}  // namespace

VisibilityPass::VisibilityPass() {
  // vgr/shaders/ (embedded at build time and validated there, vgr/CMakeLists.txt).
  mesh_program_ = ssdf::gl::Program::graphics("vgr visibility mesh", {shaders::visibility_mesh_vert},
                                              {shaders::visibility_empty_frag});
  box_program_ = ssdf::gl::Program::graphics("vgr visibility box", {shaders::visibility_box_vert},
                                             {shaders::visibility_empty_frag});
  mesh_model_ = mesh_program_.uniform("u_model");
  mesh_view_ = mesh_program_.uniform("u_view");
  mesh_proj_ = mesh_program_.uniform("u_projection");
  mesh_far_ = mesh_program_.uniform("u_far_clip");
  box_min_ = box_program_.uniform("u_min");
  box_max_ = box_program_.uniform("u_max");
  box_view_ = box_program_.uniform("u_view");
  box_proj_ = box_program_.uniform("u_projection");
  empty_vao_ = ssdf::gl::make_vertex_array();
  ssdf::gl::check_error("vgr visibility pass: programs");
}

void VisibilityPass::ensure_target(int w, int h) {
  if (w == width_ && h == height_ && fbo_) return;
  depth_stencil_ = ssdf::gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(depth_stencil_.id(), 1, GL_DEPTH32F_STENCIL8, w, h);
  fbo_ = ssdf::gl::make_framebuffer();
  glNamedFramebufferTexture(fbo_.id(), GL_DEPTH_STENCIL_ATTACHMENT, depth_stencil_.id(), 0);
  glNamedFramebufferDrawBuffer(fbo_.id(), GL_NONE);
  glNamedFramebufferReadBuffer(fbo_.id(), GL_NONE);
  GLenum status = glCheckNamedFramebufferStatus(fbo_.id(), GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("vgr visibility pass: depth/stencil framebuffer incomplete (status 0x" +
                             std::to_string(status) + ")");
  width_ = w;
  height_ = h;
  ssdf::gl::check_error("vgr visibility pass: target");
}

void VisibilityPass::ensure_queries(size_t n) {
  while (queries_pool_.size() < n) queries_pool_.push_back(ssdf::gl::make_query(GL_ANY_SAMPLES_PASSED));
}

void VisibilityPass::begin(const ssdf::ViewParams& view) {
  ensure_target(view.buffer_width(), view.buffer_height());
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  glViewport(0, 0, width_, height_);
  glDisable(GL_BLEND);
  glDisable(GL_SCISSOR_TEST);
  glDisable(GL_SAMPLE_MASK);
  glDisable(GL_RASTERIZER_DISCARD);
  glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  const float far_depth = 0.0f;  // reversed: 0 = infinitely far
  glClearNamedFramebufferfi(fbo_.id(), GL_DEPTH_STENCIL, 0, far_depth, 0);
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_STENCIL_TEST);
  const glm::mat4 proj = reversed_z(view);
  glProgramUniformMatrix4fv(mesh_program_.id(), mesh_view_, 1, GL_FALSE, glm::value_ptr(view.view));
  glProgramUniformMatrix4fv(mesh_program_.id(), mesh_proj_, 1, GL_FALSE, glm::value_ptr(proj));
  // A hair beyond the camera's far plane: surfaces the A-buffer clips may
  // appear here, never the reverse (conservative, see the header).
  glProgramUniform1f(mesh_program_.id(), mesh_far_, view.far * (1.0f + 1e-4f));
  glProgramUniformMatrix4fv(box_program_.id(), box_view_, 1, GL_FALSE, glm::value_ptr(view.view));
  glProgramUniformMatrix4fv(box_program_.id(), box_proj_, 1, GL_FALSE, glm::value_ptr(proj));
  glBindVertexArray(empty_vao_.id());
  active_ = true;
  ssdf::gl::check_error("vgr visibility pass: begin");
}

std::vector<uint8_t> VisibilityPass::draw(std::span<const MeshDraw> draws, DrawMode mode) {
  if (!active_) throw std::logic_error("VisibilityPass::draw outside begin()/end()");
  std::vector<uint8_t> out;
  if (draws.empty()) return out;
  const bool query_each = mode != DrawMode::Write;
  mesh_program_.use();
  glEnable(GL_CLIP_DISTANCE0);
  glDisable(GL_CULL_FACE);  // both sides: the A-buffer's visible pass culls nothing either
  glDepthFunc(GL_GREATER);  // reversed Z: nearer is greater
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  glStencilFunc(GL_ALWAYS, 1, 0xff);
  glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
  if (query_each) ensure_queries(draws.size());
  for (size_t i = 0; i < draws.size(); ++i) {
    const MeshDraw& d = draws[i];
    if (!d.mesh || d.mesh->index_count() == 0) continue;
    glProgramUniformMatrix4fv(mesh_program_.id(), mesh_model_, 1, GL_FALSE, glm::value_ptr(d.model));
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, ssdf::kBindingMeshPositions, d.mesh->position_buffer());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, ssdf::kBindingMeshIndices, d.mesh->index_buffer());
    if (query_each) glBeginQuery(GL_ANY_SAMPLES_PASSED, queries_pool_[i].id());
    glDrawArrays(GL_TRIANGLES, 0, GLsizei(d.mesh->index_count()));
    if (query_each) {
      glEndQuery(GL_ANY_SAMPLES_PASSED);
      ++queries_;
    }
  }
  glDisable(GL_CLIP_DISTANCE0);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  if (query_each) {
    out.assign(draws.size(), 0);
    for (size_t i = 0; i < draws.size(); ++i) {
      if (!draws[i].mesh || draws[i].mesh->index_count() == 0) continue;
      GLuint passed = 0;
      glGetQueryObjectuiv(queries_pool_[i].id(), GL_QUERY_RESULT, &passed);
      out[i] = passed != 0;
    }
  }
  // A plain Write draw has no query result to wait for: finish it here, so
  // the planner's visibility time is the GPU's work, not just its submission.
  if (!query_each) glFinish();
  ssdf::gl::check_error("vgr visibility pass: draw");
  return out;
}

std::vector<uint8_t> VisibilityPass::query_boxes(std::span<const Aabb> boxes, BoxTest test) {
  if (!active_) throw std::logic_error("VisibilityPass::query_boxes outside begin()/end()");
  std::vector<uint8_t> out(boxes.size(), 0);
  if (boxes.empty()) return out;
  box_program_.use();
  glEnable(GL_CULL_FACE);
  glCullFace(GL_BACK);
  glFrontFace(GL_CCW);
  glDepthMask(GL_FALSE);
  glDepthFunc(GL_GEQUAL);  // reversed Z: at least as near as the stored depth
  glStencilMask(0x00);
  glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
  if (test == BoxTest::Relevance)
    glStencilFunc(GL_EQUAL, 1, 0xff);
  else
    glStencilFunc(GL_ALWAYS, 0, 0xff);
  // CHC++-style batching (Mattausch et al. 2008): issue a batch of queries,
  // then read them, so the pipeline never waits on one result.
  constexpr size_t kBatch = 512;
  ensure_queries(std::min(boxes.size(), kBatch));
  for (size_t base = 0; base < boxes.size(); base += kBatch) {
    const size_t n = std::min(kBatch, boxes.size() - base);
    for (size_t k = 0; k < n; ++k) {
      const Aabb& b = boxes[base + k];
      if (b.empty()) continue;
      glProgramUniform3fv(box_program_.id(), box_min_, 1, glm::value_ptr(b.min));
      glProgramUniform3fv(box_program_.id(), box_max_, 1, glm::value_ptr(b.max));
      glBeginQuery(GL_ANY_SAMPLES_PASSED, queries_pool_[k].id());
      glDrawArrays(GL_TRIANGLES, 0, 36);
      glEndQuery(GL_ANY_SAMPLES_PASSED);
      ++queries_;
    }
    for (size_t k = 0; k < n; ++k) {
      if (boxes[base + k].empty()) continue;
      GLuint passed = 0;
      glGetQueryObjectuiv(queries_pool_[k].id(), GL_QUERY_RESULT, &passed);
      out[base + k] = passed != 0;
    }
  }
  glDisable(GL_CULL_FACE);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  ssdf::gl::check_error("vgr visibility pass: box queries");
  return out;
}

void VisibilityPass::end() {
  if (!active_) return;
  glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_STENCIL_TEST);
  glDisable(GL_CULL_FACE);
  glDisable(GL_CLIP_DISTANCE0);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  glStencilFunc(GL_ALWAYS, 0, 0xff);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glBindVertexArray(0);
  active_ = false;
  ssdf::gl::check_error("vgr visibility pass: end");
}

}  // namespace vgr::glseam
