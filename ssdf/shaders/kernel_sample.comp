// kernel_sample.comp — the paper's image-space sampling kernels (§3.2):
// KERNEL_RANDOM: gaussian samples around x; KERNEL_HALTON: Halton(2,3)
// points in the disk of radius r(x). Both scale with the projected radius of
// D at the visible depth, r_px = D * pixels_per_metre(z) ([SK10]), and read
// every fragment of every sampled pixel. Upper bounds of exact-image.
// One flat loop (sample s, fragment cursor) with a budget: kernel_common.glsl.
// Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

// Buffer pixel of sample s (counter-based, so a resumed pass regenerates it).
// The RNG is seeded by the *camera* pixel, not the buffer pixel: with a guard
// band the buffer coordinates of every pixel shift by u_guard, and seeding by
// them re-drew every pixel's sample pattern — the mean error of halton 64 on
// the factory moved by ~3 points (55.6 -> 52.8 %) between guard 0 and 8
// although only the samples landing in the band should change. Seeded this
// way a guard band only adds the samples that fall outside the image
// (tests/ssdf/test_determinism.cpp); with guard 0 nothing changes.
ivec2 sample_pixel(Visible v, uint s, float r_px) {
  ivec2 cp = v.pix - ivec2(u_guard);  // camera pixel
#ifdef KERNEL_HALTON
  // Cranley-Patterson rotation: one random shift of the (u, v) square per
  // pixel decorrelates neighbours while keeping the sequence's uniformity;
  // the shift is per pixel only, so successive frames continue one sequence.
  uint pseed = pcg_hash(uint(cp.x) * 9781u + uint(cp.y) * 6271u + 17u);
  vec2 shift = vec2(rng_unit(pseed), rng_unit(pseed));
  uint idx = u_frame * uint(u_samples) + s + 1u;  // index 0 is (0, 0)
  vec2 uv = fract(vec2(radical_inverse2(idx), radical_inverse3(idx)) + shift);
  float rad = r_px * sqrt(uv.x);
  float phi = 6.28318530718 * uv.y;
  vec2 off = rad * vec2(cos(phi), sin(phi));
#else
  // Box-Muller with sigma = r/2: ~86 % of the samples land inside the disk.
  uint seed = pcg_hash(uint(cp.x) + pcg_hash(uint(cp.y) + pcg_hash(u_frame))) ^ (s * 0x9e3779b9u);
  float u1 = max(rng_unit(seed), 1e-7);
  float u2 = rng_unit(seed);
  vec2 off = 0.5 * r_px * sqrt(-2.0 * log(u1)) * vec2(cos(6.28318530718 * u2), sin(6.28318530718 * u2));
#endif
  return ivec2(floor(vec2(v.pix) + off + 0.5));
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  uvec3 st;
  if (!resume_state(o, st)) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_start(o);
  float r_px = u_radius * pixels_per_metre(v.z);
  uint s = st.x, cursor = st.y;  // sample, fragment offset within its pixel
  uint it = 0u;
  while (s < uint(u_samples)) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(s, cursor, 0u));
      return;
    }
    ivec2 q = sample_pixel(v, s, r_px);
    if (!inside_buffer(q)) {
      ++s;
      cursor = 0u;
      continue;
    }
    uint i0 = frag_offset(pixel_index(q)) + cursor;
    uint i1 = frag_offset(pixel_index(q) + 1u);
    scan_chunk(q, i0, i1, v.p, v.id, b);
    if (i0 + 8u >= i1) {
      ++s;
      cursor = 0u;
    } else {
      cursor += 8u;
    }
  }
  finish_pixel(o, b);
}
