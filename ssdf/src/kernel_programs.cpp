// kernel_programs.cpp — the programs of ssdf::DistanceKernels and their
// fixed GL state (kernels_internal.hpp): every kernel is a compute shader
// over the camera pixels; the sources are ssdf/shaders/kernel_*.comp on top
// of common.glsl and kernel_common.glsl.
#include "kernels_internal.hpp"
#include "program_catalog.hpp"

#include "ssdf_embedded.hpp"

#include <algorithm>
#include <cmath>

namespace ssdf {

bool triangle_subpixel_supported(const GlContext&) {
  GLint blocks = 0;
  glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &blocks);
  return blocks >= detail::kTriangleSubpixelBlocks;
}

namespace detail {

gl::Texture make_image(GLenum format, int w, int h) {
  gl::Texture t = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(t.id(), 1, format, w, h);
  glTextureParameteri(t.id(), GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(t.id(), GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  return t;
}

PoolProgram::PoolProgram(std::string name, std::vector<std::string_view> sources, std::string defines)
    : name_(std::move(name)), sources_(std::move(sources)), defines_(std::move(defines)),
      textures_(gl::Program::compute(name_, sources_, defines_ + "#define FRAG_TEXTURES\n")) {}

const gl::Program& PoolProgram::pick(bool textures) {
  if (textures) return textures_;
  if (!ssbo_) ssbo_ = gl::Program::compute(name_ + "(SSBO pool)", sources_, defines_);
  return ssbo_;
}

}  // namespace detail

using namespace detail;

DistanceKernels::Impl::Impl(const GlContext& context) {
  namespace s = ssdf::shaders;
  if (context.limits().max_ssbo_block_bytes > 0) max_block_bytes = context.limits().max_ssbo_block_bytes;
  if (context.renderer().find("llvmpipe") != std::string::npos) budget = 4000;
  glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texture_buffer_texels);
  const std::vector<std::string_view> base = {s::common_glsl, s::kernel_common_glsl};
  auto with = [&](std::initializer_list<std::string_view> more) {
    std::vector<std::string_view> v = base;
    v.insert(v.end(), more);
    return v;
  };
  random = PoolProgram("kernel_sample(random)", with({s::kernel_sample_comp}), "#define KERNEL_RANDOM\n");
  halton = PoolProgram("kernel_sample(halton)", with({s::kernel_sample_comp}), "#define KERNEL_HALTON\n");
  exact = PoolProgram("kernel_exact", with({s::kernel_exact_comp}));
  grid = PoolProgram("kernel_grid", with({s::kernel_grid_common_glsl, s::kernel_grid_comp}));
  grid_tree = gl::Program::compute("kernel_grid_tree", with({s::kernel_grid_tree_comp}));
  grid_points = PoolProgram("kernel_grid_build(points)",
                                     with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                     "#define GRID_POINTS\n");
  grid_naive = PoolProgram("kernel_grid(naive)", with({s::kernel_grid_common_glsl, s::kernel_grid_comp}),
                                    "#define GRID_NAIVE\n");
  grid_count = PoolProgram("kernel_grid_build(count)",
                                    with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                    "#define GRID_COUNT\n");
  grid_scatter = PoolProgram("kernel_grid_build(scatter)",
                                      with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                      "#define GRID_SCATTER\n");
  prefix_sum = PrefixSum(context.limits());
  directed = PoolProgram("kernel_directed", with({s::kernel_directed_comp}));
  directed_cone = PoolProgram("kernel_directed(cone)", with({s::kernel_directed_comp}),
                                       "#define DIRECTED_CONE\n");
  xray = PoolProgram("kernel_xray", with({s::kernel_xray_comp}));
  xray_back = PoolProgram("kernel_xray(back)", with({s::kernel_xray_comp}), "#define XRAY_BACK\n");
  subpixel = PoolProgram("kernel_subpixel", with({s::kernel_subpixel_comp}));
  // subpixel_tri is compiled on first use (it needs 16 compute SSBO
  // blocks, more than the GL minimum of 8; no other kernel does).

  // A sampler object decides filtering for the visible-surface textures,
  // whatever their own parameters (a texture left at the default
  // mipmapping min filter with one level would be incomplete).
  GLuint sid = 0;
  glCreateSamplers(1, &sid);
  nearest = Sampler(sid);
  glSamplerParameteri(sid, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glSamplerParameteri(sid, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glSamplerParameteri(sid, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glSamplerParameteri(sid, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

  // Latitude-longitude LUT of unit vectors (paper §3.2, DSSDF): texel
  // (i, j) holds the direction at phi = 2 pi (i + .5) / W, theta = pi (j + .5) / H
  // about +Z; the cone kernel rotates +Z onto the surface normal.
  const int lw = 512, lh = 256;
  std::vector<float> lut(size_t(lw) * lh * 4);
  for (int j = 0; j < lh; ++j)
    for (int i = 0; i < lw; ++i) {
      double phi = 2.0 * M_PI * (i + 0.5) / lw, theta = M_PI * (j + 0.5) / lh;
      float* t = &lut[(size_t(j) * lw + i) * 4];
      t[0] = float(std::sin(theta) * std::cos(phi));
      t[1] = float(std::sin(theta) * std::sin(phi));
      t[2] = float(std::cos(theta));
      t[3] = 0.0f;
    }
  dir_lut = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(dir_lut.id(), 1, GL_RGBA32F, lw, lh);
  glTextureSubImage2D(dir_lut.id(), 0, 0, 0, lw, lh, GL_RGBA, GL_FLOAT, lut.data());
  glTextureParameteri(dir_lut.id(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(dir_lut.id(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(dir_lut.id(), GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTextureParameteri(dir_lut.id(), GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  dummy = gl::make_buffer(16, nullptr);
  counters = gl::make_buffer(sizeof(PassCounters), nullptr);
  subpixel_counters = gl::make_buffer(sizeof(SubpixelCounters), nullptr);
  gl::check_error("DistanceKernels: setup");
}

void DistanceKernels::Impl::collect_programs(std::vector<const gl::Program*>& out) {
  for (PoolProgram* p : {&random, &halton, &exact, &grid, &grid_points, &grid_naive, &directed, &directed_cone, &xray,
                         &xray_back, &grid_count, &grid_scatter, &subpixel})
    p->collect(out);
  GLint blocks = 0;
  glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &blocks);
  if (blocks >= kTriangleSubpixelBlocks) {
    ensure_subpixel_tri();
    subpixel_tri.collect(out);
  }
  out.push_back(&grid_tree);
  prefix_sum.collect_programs(out);
}

std::vector<const gl::Program*> detail::ProgramCatalog::of(DistanceKernels& kernels) {
  std::vector<const gl::Program*> out;
  kernels.impl_->collect_programs(out);
  return out;
}

void DistanceKernels::Impl::ensure_outputs(int w, int h) {
  if (w == out_w && h == out_h && distance) return;
  distance = make_image(GL_R32F, w, h);
  nearest_id = make_image(GL_R32UI, w, h);
  state = make_image(GL_RGBA32UI, w, h);
  solid_state = make_image(GL_RGBA32UI, w, h);
  point = make_image(GL_RGBA32F, w, h);
  witness = make_image(GL_RGBA32F, w, h);
  out_w = w;
  out_h = h;
  have_previous = false;
}

void DistanceKernels::Impl::bind_pool(const FragmentBuffer& fb) {
  const uint64_t pixels = uint64_t(fb.width) * uint64_t(fb.height) + 1;
  pool_textures = fb.fragment_bindings <= 1 && fb.fragments[0] && fb.offsets &&
                  std::max(fb.fragment_count, pixels) <= uint64_t(max_texture_buffer_texels);
  if (!pool_textures) return;
  if (!pool_offsets_view) {
    pool_offsets_view = gl::make_texture(GL_TEXTURE_BUFFER);
    pool_fragments_view = gl::make_texture(GL_TEXTURE_BUFFER);
  }
  glTextureBuffer(pool_offsets_view.id(), GL_R32UI, fb.offsets.id());
  glTextureBuffer(pool_fragments_view.id(), GL_RG32UI, fb.fragments[0].id());
  glBindTextureUnit(kUnitPoolOffsets, pool_offsets_view.id());
  glBindTextureUnit(kUnitPoolFragments, pool_fragments_view.id());
  glBindSampler(kUnitPoolOffsets, 0);
  glBindSampler(kUnitPoolFragments, 0);
}

}  // namespace ssdf
