// abuffer_stencil.cpp — the stencil-routed capture of ssdf::ABuffer (Myers &
// Bavoil 2007; docs/architecture.md §3; abuffer_capture.hpp): K fragments
// per pixel and pass routed into the samples of a multisample target,
// verified per pixel against an exact count + checksum, and the start-up
// self-test that picks the GL_MULTISAMPLE setting this driver needs.
#include "abuffer_capture.hpp"

#include "ssdf_embedded.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <vector>

namespace ssdf::detail {

namespace {

class StencilCapture final : public NodeListCapture {
 public:
  explicit StencilCapture(CaptureCore& core);
  void resize(CaptureCore& core) override;
  void capture(CaptureCore& core, const ViewParams& view, DrawList draws) override;
  void collect_programs(std::vector<const gl::Program*>& out) const override {
    NodeListCapture::collect_programs(out);
    for (const gl::Program* p : {&count_hash.program, &stencil.program, &fullscreen, &gather, &list_verify})
      out.push_back(p);
  }
  int samples_per_pass() const override { return samples; }
  bool exact() const override { return stencil_exact; }
  std::string self_test(CaptureCore& core,
                        const std::function<void(const ViewParams&, DrawList)>& capture) override;

 private:
  int samples = 0;  // K
  bool stencil_exact = true;
  bool stencil_multisample_capture = true;  // chosen by the self-test
  GeometryProgram count_hash, stencil;
  gl::Program fullscreen, gather, list_verify;
  gl::Buffer exact_counts;  // per pixel (count, hash) of the exact count pass
  gl::Framebuffer ms_fbo;
  gl::Renderbuffer ms_stencil;
  gl::Texture ms_color;
};

StencilCapture::StencilCapture(CaptureCore& core) : NodeListCapture(core) {
  const std::string tri = core.triangle_defines();
  count_hash = GeometryProgram("abuffer capture (exact count)", shaders::abuffer_capture_frag,
                               "#define CAPTURE_COUNT_HASH\n");
  stencil = GeometryProgram("abuffer capture (stencil)", shaders::abuffer_capture_frag, "#define CAPTURE_STENCIL\n" + tri);
  fullscreen = gl::Program::graphics("abuffer fullscreen", {shaders::abuffer_fullscreen_vert},
                                     {shaders::abuffer_fullscreen_frag});
  gather = make_compute("abuffer stencil gather", shaders::abuffer_stencil_gather_comp,
                        "#define ABUF_POOL\n#define ABUF_STATUS\n" + tri);
  list_verify = make_compute("abuffer list count (verify)", shaders::abuffer_list_count_comp,
                             "#define ABUF_POOL\n#define ABUF_STATUS\n#define VERIFY\n" + tri);
  // K = min(8, GL_MAX_SAMPLES), also bounded by the integer-format limit
  // (the RG32UI attachment).
  GLint int_samples = 0;
  glGetIntegerv(GL_MAX_INTEGER_SAMPLES, &int_samples);
  samples = std::min({8, core.context->limits().max_samples, int(int_samples)});
  if (samples < 2) throw std::runtime_error("A-buffer stencil mode: the driver has no multisampling");
}

void StencilCapture::resize(CaptureCore& core) {
  NodeListCapture::resize(core);
  const int w = core.width, h = core.height;
  const uint64_t n = uint64_t(w) * uint64_t(h);
  exact_counts = gl::make_buffer(GLsizeiptr(2 * n * 4), nullptr, 0);
  // Fixed sample locations: required when textures and renderbuffers are
  // mixed in one framebuffer (GL 4.5 §9.4.2).
  ms_color = gl::make_texture(GL_TEXTURE_2D_MULTISAMPLE);
  // RGBA32UI with triangle references: (depth bits, id_flags, triangle, 0).
  glTextureStorage2DMultisample(ms_color.id(), samples, core.options.triangle_refs ? GL_RGBA32UI : GL_RG32UI, w, h,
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
  gl::check_error("A-buffer stencil resources");
}


// Myers & Bavoil 2007, "Stencil Routed A-Buffer": pass i initialises sample
// s's stencil to 2 + s + i*K; the capture tests EQUAL 2 and decrements on
// every outcome, so fragment j of a pixel lands in sample j - i*K (if that is
// in 0..K-1) and every other sample just counts down. An 8-bit stencil caps
// fragment j at 253 (init 255): 254 fragments.
void StencilCapture::capture(CaptureCore& core, const ViewParams& view, DrawList draws) {
  const int width = core.width, height = core.height;
  ABufferStats& stats = core.stats;
  const ABufferOptions& options = core.options;
  const uint64_t n = uint64_t(width) * uint64_t(height);
  const int K = samples;
  const int max_passes = std::max(1, std::min(options.max_stencil_passes, int(div_up(254, K))));

  // Exact per-pixel count + checksum (single-sample, pixel-centre
  // rasterisation, like the other modes) to verify the routing per pixel.
  {
    FinishTimer t;
    glBindFramebuffer(GL_FRAMEBUFFER, core.empty_fbo.id());
    reset_state(width, height);
    zero_buffer(exact_counts.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, exact_counts.id());
    count_hash.set_view(view);
    count_hash.draw(draws, core.empty_vao.id());
    gl::check_error("A-buffer stencil: exact count pass");
    stats.verify_ms += t.ms();
  }

  const GLuint end = kEndOfList;
  glClearTexImage(heads.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, &end);
  zero_buffer(core.status.id());
  stencil.set_view(view);
  set_size(gather, width, height);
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
      uint64_t limit = max_records(pool.record_bytes(), core.max_binding_bytes, kMaxPoolBindings);
      pool.reserve(std::max(need, std::min(limit, 2 * pool.capacity())), true, core.max_binding_bytes);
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
    glBindVertexArray(core.empty_vao.id());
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
    stencil.draw(draws, core.empty_vao.id());
    glEnable(GL_MULTISAMPLE);

    // Overflow: pixels whose last routing sample counted down to 0 received
    // more fragments than this pass could hold.
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    glStencilFunc(GL_EQUAL, 0, 0xff);
    glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
    glEnable(GL_SAMPLE_MASK);
    glSampleMaski(0, 1u << last_sample);
    fullscreen.use();
    glBindVertexArray(core.empty_vao.id());
    glBeginQuery(GL_SAMPLES_PASSED, query.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glEndQuery(GL_SAMPLES_PASSED);
    glDisable(GL_SAMPLE_MASK);
    glDisable(GL_STENCIL_TEST);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    gl::check_error("A-buffer stencil: routed pass");

    // Copy the written samples into the per-pixel staging lists.
    glBindTextureUnit(kUnitStencilSamples, ms_color.id());
    glBindImageTexture(kImageHeads, heads.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, core.status.id());
    pool.bind();
    set_pool(gather, pool);
    gather.use();
    glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    glBindTextureUnit(kUnitStencilSamples, 0);
    gl::check_error("A-buffer stencil: gather");

    GLuint64 overflowing = 0;
    glGetQueryObjectui64v(query.id(), GL_QUERY_RESULT, &overflowing);
    uint32_t counter = 0;
    read_u32(core.status.id(), kStatusNodeCounter, 1, &counter);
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
  compact(core, list_verify, true, cap, exact_counts.id());
  stats.verify_ms += t.ms();  // the compaction's comparison rides along the count walk
}

// Start-up self-test: a few full-screen triangles (every sample of every
// pixel covered) and a few random triangles (edge pixels), each compared per
// pixel against the exact count + checksum, with GL_MULTISAMPLE off (the
// paper's recipe) and on (what llvmpipe needs, docs/architecture.md §8).
std::string StencilCapture::self_test(CaptureCore& core,
                                      const std::function<void(const ViewParams&, DrawList)>& capture) {
  ABufferStats& stats = core.stats;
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
  const long long caller_limit = core.max_binding_bytes;
  core.max_binding_bytes = core.context->limits().max_ssbo_block_bytes;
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
  core.max_binding_bytes = caller_limit;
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
                core.context->renderer().c_str(), samples, cam.width, cam.height, (unsigned long long)off.full_bad,
                (unsigned long long)px, (unsigned long long)off.tri_bad, (unsigned long long)px,
                (unsigned long long)on.full_bad, (unsigned long long)px, (unsigned long long)on.tri_bad,
                (unsigned long long)px, stencil_multisample_capture ? "on" : "off",
                stencil_exact ? "exact" : "NOT exact on partially covered pixels (reported per capture)");
  stats = {};
  return buf;
}

}  // namespace

std::unique_ptr<CaptureMode> make_stencil_capture(CaptureCore& core) { return std::make_unique<StencilCapture>(core); }

}  // namespace ssdf::detail
