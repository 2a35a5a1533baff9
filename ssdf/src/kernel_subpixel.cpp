// kernel_subpixel.cpp — sub-pixel refinement of exact-image/grid distances
// and the witness points (kernels_internal.hpp; shaders/kernel_subpixel.comp).
#include "kernels_internal.hpp"

#include "ssdf_embedded.hpp"

#include <algorithm>
#include <bit>
#include <stdexcept>

namespace ssdf {

using namespace detail;

namespace {

// Sub-pixel refinement tolerances (kernel_subpixel.comp): depth continuity
// |z_n - z_q| <= 4 fp per pixel step (sheets up to atan 4 = 76 deg from
// face-on), and 0.5 fp for the deviation from the plane through the
// opposite neighbour (a step or kink larger than that is not bridged).
constexpr float kSubpixelSlope = 4.0f;
constexpr float kSubpixelKink = 0.5f;

}  // namespace

void DistanceKernels::Impl::ensure_subpixel_tri() {
  if (subpixel_tri) return;
  GLint blocks = 0;
  glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &blocks);
  if (blocks < kTriangleSubpixelBlocks)
    throw std::runtime_error("kernel_subpixel(triangles): the sub-pixel refinement on the true triangles needs 16 "
                             "compute SSBO blocks (fragments, references, triangle table), the driver allows " +
                             std::to_string(blocks) + "; use subpixel_source = FragmentMesh");
  namespace sh = ssdf::shaders;
  subpixel_tri = PoolProgram("kernel_subpixel(triangles)",
                             {sh::common_glsl, sh::kernel_common_glsl, sh::kernel_subpixel_comp},
                             "#define SUBPIXEL_TRIANGLES\n");
}

// After the kernel: refines exact-image/grid distances on the fragment
// mesh (kernel_subpixel.comp) and writes the witness points; otherwise
// the witness is the minimising fragment's point. Expects the kernel's
// bindings (fragments, visible textures, images 0/1/4) still in place.
void DistanceKernels::Impl::finish_witness(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params,
                                           bool applies, uint32_t query_words, uint32_t env_words) {
  stats.subpixel = applies;
  stats.subpixel_ms = 0.0;
  stats.subpixel_examined = stats.subpixel_refined = stats.subpixel_over_budget = 0;
  stats.subpixel_triangle_tests = 0;
  // The true triangles where asked for (run() refused Triangles on a
  // buffer without references) or, on Auto, where the capture has them.
  const bool tris = applies && fb.has_triangle_refs() &&
                    params.subpixel_source != KernelParams::SubpixelSource::FragmentMesh;
  stats.subpixel_triangles = tris;
  if (!applies) {
    glCopyImageSubData(point.id(), GL_TEXTURE_2D, 0, 0, 0, 0, witness.id(), GL_TEXTURE_2D, 0, 0, 0, 0, out_w,
                       out_h, 1);
    return;
  }
  auto t0 = Clock::now();
  if (tris) ensure_subpixel_tri();
  // Texture views of the references and the table too where each is one
  // binding (kernel_subpixel.comp), else the SSBO variant throughout.
  const bool views = pool_textures && (!tris || (fb.triangle_ref_bindings <= 1 && fb.triangle_bindings <= 1 &&
                                                 std::max(fb.fragment_count, 3 * fb.triangle_count) <=
                                                     uint64_t(max_texture_buffer_texels)));
  const gl::Program& prog = (tris ? subpixel_tri : subpixel).pick(views);
  if (tris && views) {
    if (!tri_refs_view) {
      tri_refs_view = gl::make_texture(GL_TEXTURE_BUFFER);
      tris_view = gl::make_texture(GL_TEXTURE_BUFFER);
    }
    glTextureBuffer(tri_refs_view.id(), GL_R32UI, fb.triangle_refs[0].id());
    glTextureBuffer(tris_view.id(), GL_RGB32F, fb.triangles[0].id());
    glBindTextureUnit(kUnitTriangleRefs, tri_refs_view.id());
    glBindTextureUnit(kUnitTriangles, tris_view.id());
    glBindSampler(kUnitTriangleRefs, 0);
    glBindSampler(kUnitTriangles, 0);
  }
  set_common(prog, fb, view, params, false, query_words, env_words);
  if (tris) {
    glProgramUniform1ui(prog.id(), prog.uniform("u_tri_shift"),
                        uint32_t(std::countr_zero(std::max(fb.triangles_per_binding, 1u))));
    glProgramUniform1i(prog.id(), prog.uniform("u_tri_radius"), params.subpixel_radius_px);
    for (int b = 0; b < kMaxFragmentBindings; ++b) {
      const gl::Buffer& r = b < fb.triangle_ref_bindings ? fb.triangle_refs[b] : fb.triangle_refs[0];
      const gl::Buffer& t = b < fb.triangle_bindings ? fb.triangles[b] : fb.triangles[0];
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingTriangleRefs0 + GLuint(b), r.id());
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingTriangles0 + GLuint(b), t.id());
    }
  } else {
    glProgramUniform1f(prog.id(), prog.uniform("u_slope_tol"), kSubpixelSlope);
    glProgramUniform1f(prog.id(), prog.uniform("u_kink_tol"), kSubpixelKink);
  }
  // One pass, always the full budget: the result must not depend on
  // set_iteration_budget (which only splits the kernels into passes).
  glProgramUniform1ui(prog.id(), prog.uniform("u_budget"), 60000u);
  const SubpixelCounters zero{};
  const PassCounters zero_pass{};
  glNamedBufferSubData(subpixel_counters.id(), 0, sizeof zero, &zero);
  glNamedBufferSubData(counters.id(), 0, sizeof zero_pass, &zero_pass);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingPassCounters, counters.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingSubpixelCounters, subpixel_counters.id());
  glBindImageTexture(kImageWitness, witness.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA32F);
  prog.use();
  dispatch_pixels(out_w, out_h);
  glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT |
                  GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
  SubpixelCounters c{};
  PassCounters pc{};
  glGetNamedBufferSubData(subpixel_counters.id(), 0, sizeof c, &c);
  glGetNamedBufferSubData(counters.id(), 0, sizeof pc, &pc);
  stats.subpixel_ms = ms_since(t0);
  stats.subpixel_examined = c.sp_examined;
  stats.subpixel_refined = c.sp_refined;
  stats.subpixel_over_budget = c.sp_over_budget;
  stats.subpixel_triangle_tests = c.sp_triangle_tests;
  if (pc.pass_truncated > 0)
    throw std::runtime_error("kernel_subpixel: " + std::to_string(pc.pass_truncated) +
                             " invocations hit the driver's loop-iteration cap; the result would be truncated");
  // The winning fragment is always found again (same bits); a miss would
  // mean the kernel's point and the A-buffer disagree.
  if (c.sp_unmatched > 0)
    throw std::logic_error("kernel_subpixel: " + std::to_string(c.sp_unmatched) +
                           " pixels whose minimising fragment is not in the A-buffer");
  // sp_over_budget: pixels whose 3x3 fragment lists exceed the budget stay
  // unrefined (still an upper bound); not an error.
}

}  // namespace ssdf
