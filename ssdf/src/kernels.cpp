// kernels.cpp — ssdf::DistanceKernels (docs/architecture.md §2, §4; paper §3.2):
// construction, run() and the read-backs. The parts are listed in
// kernels_internal.hpp.
//
// Every kernel is a compute shader over the camera pixels (guard band
// cropped: output (x, y) reads buffer pixel (x + guard, y + guard)). Render
// thread only.
#include "kernels_internal.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace ssdf {

using namespace detail;

namespace {

// CPU twin of pcg_hash() in kernel_common.glsl (for the grid's id mask).
uint32_t pcg_hash(uint32_t v) {
  uint32_t state = v * 747796405u + 2891336453u;
  uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}
uint32_t id_bit(uint32_t id) { return 1u << (pcg_hash(id) & 31u); }

// The visible-surface textures, sampled through the `nearest` sampler.
constexpr GLuint kVisibleUnits[] = {kUnitVisibleDepth, kUnitVisibleId, kUnitVisibleNormal};

// Id sets as bitsets (bit id of word id/32). Large ids would make the bitset
// large: refuse beyond 2^27 (16 MiB) with a message rather than allocate.
constexpr uint32_t kMaxSetId = 1u << 27;
std::vector<uint32_t> bitset_words(const std::vector<uint32_t>& ids, const char* what) {
  if (ids.empty()) return {};
  uint32_t max_id = 0;
  for (uint32_t id : ids) {
    if (id == 0 || id > kMaxSetId)
      throw std::invalid_argument(std::string(what) + ": object id " + std::to_string(id) + " out of range 1.." +
                                  std::to_string(kMaxSetId));
    max_id = std::max(max_id, id);
  }
  std::vector<uint32_t> words(max_id / 32 + 1, 0u);
  for (uint32_t id : ids) words[id / 32] |= 1u << (id % 32);
  return words;
}

}  // namespace

void DistanceKernels::Impl::set_common(const gl::Program& p, const FragmentBuffer& fb, const ViewParams& view,
                                       const KernelParams& params, bool refine, uint32_t query_words,
                                       uint32_t env_words) const {
  GLuint id = p.id();
  glProgramUniform2i(id, p.uniform("u_size"), view.width, view.height);
  glProgramUniform1i(id, p.uniform("u_guard"), view.guard_px);
  glProgramUniform2i(id, p.uniform("u_buffer_size"), view.buffer_width(), view.buffer_height());
  glProgramUniform1f(id, p.uniform("u_tan_half_fov_y"), view.tan_half_fov_y);
  glProgramUniform1f(id, p.uniform("u_aspect"), view.aspect);
  uint32_t per = fb.fragments_per_binding ? fb.fragments_per_binding : 1u;
  glProgramUniform1ui(id, p.uniform("u_frag_binding_shift"), uint32_t(std::countr_zero(per)));
  glProgramUniform1ui(id, p.uniform("u_query_words"), query_words);
  glProgramUniform1ui(id, p.uniform("u_env_words"), env_words);
  glProgramUniform1ui(id, p.uniform("u_env_base"), query_words);
  glProgramUniform1f(id, p.uniform("u_radius"), params.radius_m);
  glProgramUniform1f(id, p.uniform("u_near"), view.near);
  glProgramUniform1i(id, p.uniform("u_refine"), refine ? 1 : 0);
  glProgramUniform1ui(id, p.uniform("u_frame"), params.frame);
  glProgramUniform1i(id, p.uniform("u_samples"), params.samples);
  glProgramUniform1ui(id, p.uniform("u_budget"), budget);
  glProgramUniform1i(id, p.uniform("u_two"), 2);
  glProgramUniform1i(id, p.uniform("u_resume"), 0);
}

int DistanceKernels::Impl::dispatch_passes(const gl::Program& prog, int w, int h) {
  const uint32_t done[4] = {0u, 0u, 0u, 1u};
  glClearTexImage(state.id(), 0, GL_RGBA_INTEGER, GL_UNSIGNED_INT, done);
  glBindImageTexture(kImageResumeState, state.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32UI);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingPassCounters, counters.id());
  prog.use();
  // A pass advances every unfinished pixel by `budget` iterations; an
  // image of 800^2 pixels reading 10^9 fragments needs few passes. The cap
  // only guards against a kernel that stops making progress.
  const int kMaxPasses = 100000;
  uint32_t unfinished = 0, truncated = 0;
  int pass = 0;
  do {
    const PassCounters zero{};
    glNamedBufferSubData(counters.id(), 0, sizeof zero, &zero);
    glProgramUniform1i(prog.id(), prog.uniform("u_resume"), pass > 0 ? 1 : 0);
    dispatch_pixels(w, h);
    glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT |
                    GL_SHADER_STORAGE_BARRIER_BIT);
    PassCounters c{};
    glGetNamedBufferSubData(counters.id(), 0, sizeof c, &c);
    unfinished = c.pass_unfinished;
    truncated += c.pass_truncated;
    ++pass;
  } while (unfinished > 0 && truncated == 0 && pass < kMaxPasses);
  if (truncated > 0)
    throw std::runtime_error(prog.name() + ": " + std::to_string(truncated) +
                             " invocations hit the driver's loop-iteration cap; the result would be truncated");
  if (unfinished > 0)
    throw std::runtime_error(prog.name() + ": " + std::to_string(unfinished) + " pixels unfinished after " +
                             std::to_string(pass) + " passes");
  return pass;
}

// ---------------------------------------------------------------------------
// [SECTION] run
// ---------------------------------------------------------------------------

DistanceKernels::DistanceKernels(const GlContext& context) : impl_(std::make_unique<Impl>(context)) {}
DistanceKernels::~DistanceKernels() = default;
DistanceKernels::DistanceKernels(DistanceKernels&&) noexcept = default;
DistanceKernels& DistanceKernels::operator=(DistanceKernels&&) noexcept = default;

void DistanceKernels::run(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, bool refine) {
  Impl& m = *impl_;
  if (view.width <= 0 || view.height <= 0) throw std::invalid_argument("DistanceKernels::run: empty view");
  if (fb.width != view.buffer_width() || fb.height != view.buffer_height() || !fb.offsets || !fb.visible_depth ||
      !fb.visible_id || !fb.visible_normal)
    throw std::invalid_argument("DistanceKernels::run: fragment buffer " + std::to_string(fb.width) + "x" +
                                std::to_string(fb.height) + " does not match the view's guarded buffer " +
                                std::to_string(view.buffer_width()) + "x" + std::to_string(view.buffer_height()) +
                                " (or lacks its visible-surface textures)");
  if (!(params.radius_m > 0.0f) || !std::isfinite(params.radius_m))
    throw std::invalid_argument("DistanceKernels::run: radius_m must be a positive finite number");
  const bool sampled = params.kernel == KernelType::Random || params.kernel == KernelType::Halton ||
                       (params.kernel == KernelType::Directed && params.directed_cone);
  if (sampled && params.samples < 1) throw std::invalid_argument("DistanceKernels::run: samples must be >= 1");
  // kernel_directed.comp keeps the direction index in 28 bits of its resume state.
  if (params.kernel == KernelType::Directed && params.directed_cone && params.samples >= (1 << 28))
    throw std::invalid_argument("DistanceKernels::run: the directed cone takes fewer than 2^28 directions");
  if (params.kernel == KernelType::Directed && params.directed_cone &&
      !(params.cone_half_angle_deg > 0.0f && params.cone_half_angle_deg <= 180.0f))
    throw std::invalid_argument("DistanceKernels::run: cone_half_angle_deg must be in (0, 180]");
  if (params.kernel == KernelType::Grid && params.grid_cell_fraction < 0.0f)
    throw std::invalid_argument("DistanceKernels::run: grid_cell_fraction must be >= 0");
  if (params.subpixel && params.subpixel_source == KernelParams::SubpixelSource::Triangles &&
      !fb.has_triangle_refs())
    throw std::invalid_argument(
        "DistanceKernels::run: subpixel_source = Triangles needs a fragment buffer captured with "
        "ABufferOptions::triangle_refs; this one has no triangle references");
  if (params.subpixel_radius_px < 1 || params.subpixel_radius_px > 3)
    throw std::invalid_argument("DistanceKernels::run: subpixel_radius_px must be 1, 2 or 3 (got " +
                                std::to_string(params.subpixel_radius_px) + ")");

  if (fb.max_depth_complexity > 60000)
    throw std::invalid_argument("DistanceKernels::run: " + std::to_string(fb.max_depth_complexity) +
                                " fragments on one pixel exceed what one shader loop may run on llvmpipe");
  m.ensure_outputs(view.width, view.height);
  const bool combine = refine && m.have_previous;

  // Id sets: query bitset words, then environment bitset words, one SSBO.
  std::vector<uint32_t> qw = bitset_words(params.query_set, "query_set");
  std::vector<uint32_t> ew = bitset_words(params.environment_set, "environment_set");
  std::vector<uint32_t> sets = qw;
  sets.insert(sets.end(), ew.begin(), ew.end());
  gl::Buffer set_buf = sets.empty() ? gl::Buffer() : gl::make_buffer(GLsizeiptr(sets.size() * 4), sets.data());
  uint32_t env_mask = ew.empty() ? 0xffffffffu : 0u;
  for (uint32_t id : params.environment_set) env_mask |= id_bit(id);

  glFinish();
  auto t0 = Clock::now();
  fb.bind();
  m.bind_pool(fb);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingIdSets, set_buf ? set_buf.id() : m.dummy.id());
  glBindTextureUnit(kUnitVisibleDepth, fb.visible_depth.id());
  glBindTextureUnit(kUnitVisibleId, fb.visible_id.id());
  glBindTextureUnit(kUnitVisibleNormal, fb.visible_normal.id());
  for (GLuint u : kVisibleUnits) glBindSampler(u, m.nearest.id());
  glBindImageTexture(kImageDistance, m.distance.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32F);
  glBindImageTexture(kImageNearestId, m.nearest_id.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
  glBindImageTexture(kImageNearestPoint, m.point.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32F);

  const gl::Program* prog = nullptr;
  m.stats.build_ms = 0.0;
  m.stats.grid_octree = false;
  m.stats.pool_textures = m.pool_textures;
  switch (params.kernel) {
    case KernelType::Random: prog = &m.random.pick(m.pool_textures); break;
    case KernelType::Halton: prog = &m.halton.pick(m.pool_textures); break;
    case KernelType::ExactImage: prog = &m.exact.pick(m.pool_textures); break;
    case KernelType::XRay: prog = &m.xray.pick(m.pool_textures); break;
    case KernelType::XRayBack: prog = &m.xray_back.pick(m.pool_textures); break;
    case KernelType::Directed:
      prog = &(params.directed_cone ? m.directed_cone : m.directed).pick(m.pool_textures);
      glBindImageTexture(kImageResumeSolid, m.solid_state.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32UI);
      if (params.directed_cone) {
        glBindTextureUnit(kUnitDirectionLut, m.dir_lut.id());
        glBindSampler(kUnitDirectionLut, 0);
        glProgramUniform1f(prog->id(), prog->uniform("u_cone_cos"),
                           float(std::cos(params.cone_half_angle_deg * M_PI / 180.0)));
      }
      break;
    case KernelType::Grid: {
      // Default: the octree (kernel_grid_tree.comp); the hashed grid where
      // asked for, or where the tree exceeds the driver's texel limit.
      if (!params.grid_naive && params.grid_cell_fraction == 0.0f &&
          m.build_tree(fb, view, params, uint32_t(qw.size()), uint32_t(ew.size()))) {
        glFinish();
        m.stats.build_ms = ms_since(t0);
        m.stats.grid_octree = true;
        prog = &m.grid_tree;
        glProgramUniform1ui(prog->id(), prog->uniform("u_tree_links"), 2u * m.tree_nodes);
        glProgramUniform1ui(prog->id(), prog->uniform("u_tree_entries"), 3u * m.tree_nodes);
        glBindTextureUnit(kUnitOctree, m.tree_view.id());
        glBindSampler(kUnitOctree, 0);
        break;
      }
      float fraction = params.grid_naive ? 1.0f
                       : params.grid_cell_fraction > 0.0f ? params.grid_cell_fraction
                                                          : kDefaultCellFraction;
      float cell = params.radius_m * fraction;
      uint32_t buckets = m.build_grid(fb, view, params, cell, uint32_t(qw.size()), uint32_t(ew.size()));
      glFinish();
      m.stats.build_ms = ms_since(t0);
      prog = &(params.grid_naive ? m.grid_naive : m.grid).pick(m.pool_textures);
      m.set_grid_uniforms(*prog, cell, buckets);
      if (!params.grid_naive) {
        m.ensure_grid_order(params.radius_m, cell);
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingGridOrder, m.grid_order.id());
        glProgramUniform1ui(prog->id(), prog->uniform("u_order_count"), m.grid_order_count);
      }
      glProgramUniform1ui(prog->id(), prog->uniform("u_env_mask"), env_mask);
      m.bind_grid();
      break;
    }
  }
  m.set_common(*prog, fb, view, params, combine, uint32_t(qw.size()), uint32_t(ew.size()));
  m.stats.passes = m.dispatch_passes(*prog, view.width, view.height);
  glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
  glFinish();
  const bool subpixel = params.subpixel && (params.kernel == KernelType::ExactImage || params.kernel == KernelType::Grid);
  m.finish_witness(fb, view, params, subpixel, uint32_t(qw.size()), uint32_t(ew.size()));
  glFinish();
  m.stats.ms = ms_since(t0);

  for (GLuint u : kVisibleUnits) glBindSampler(u, 0);
  glBindSampler(kUnitDirectionLut, 0);
  glUseProgram(0);
  gl::check_error("DistanceKernels::run");

  const uint64_t frame_samples = sampled ? uint64_t(params.samples) : 1u;
  if (combine) {
    m.stats.accumulated_samples += frame_samples;
    m.stats.frames_accumulated += 1;
  } else {
    m.stats.accumulated_samples = frame_samples;
    m.stats.frames_accumulated = 1;
  }
  m.have_previous = true;
}

// ---------------------------------------------------------------------------
// [SECTION] read-backs
// ---------------------------------------------------------------------------

const gl::Texture& DistanceKernels::distance() const { return impl_->distance; }
const gl::Texture& DistanceKernels::nearest_id() const { return impl_->nearest_id; }
const gl::Texture& DistanceKernels::nearest_point() const { return impl_->witness; }
const KernelStats& DistanceKernels::stats() const { return impl_->stats; }
uint32_t DistanceKernels::iteration_budget() const { return impl_->budget; }
void DistanceKernels::set_texture_buffer_limit(uint64_t texels) {
  GLint driver = 0;
  glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &driver);
  impl_->max_texture_buffer_texels = GLint(std::min<uint64_t>(texels, uint64_t(driver)));
}
void DistanceKernels::set_iteration_budget(uint32_t iterations) {
  if (iterations < 1 || iterations > 60000)
    throw std::invalid_argument("DistanceKernels::set_iteration_budget: must be 1..60000");
  impl_->budget = iterations;
}

namespace {
template <class T>
std::vector<T> read_texture(const gl::Texture& t, int w, int h, int channels, GLenum format, GLenum type) {
  if (!t) throw std::logic_error("DistanceKernels: read before the first run()");
  std::vector<T> out(size_t(w) * h * channels);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glGetTextureImage(t.id(), 0, format, type, GLsizei(out.size() * sizeof(T)), out.data());
  gl::check_error("DistanceKernels: read-back");
  return out;
}
}  // namespace

std::vector<float> DistanceKernels::read_distance() const {
  return read_texture<float>(impl_->distance, impl_->out_w, impl_->out_h, 1, GL_RED, GL_FLOAT);
}
std::vector<uint32_t> DistanceKernels::read_nearest_id() const {
  return read_texture<uint32_t>(impl_->nearest_id, impl_->out_w, impl_->out_h, 1, GL_RED_INTEGER, GL_UNSIGNED_INT);
}
std::vector<glm::vec3> DistanceKernels::read_nearest_point() const {
  std::vector<float> v = read_texture<float>(impl_->witness, impl_->out_w, impl_->out_h, 4, GL_RGBA, GL_FLOAT);
  std::vector<glm::vec3> out(v.size() / 4);
  for (size_t i = 0; i < out.size(); ++i) out[i] = glm::vec3(v[4 * i], v[4 * i + 1], v[4 * i + 2]);
  return out;
}

}  // namespace ssdf
