// kernel_sample.comp — the paper's image-space sampling kernels (§3.2):
// KERNEL_RANDOM: gaussian samples around x; KERNEL_HALTON: Halton(2,3)
// points in the disk of radius r(x). Both scale with the projected radius of
// D at the visible depth, r_px = D * pixels_per_metre(z) ([SK10]), and read
// every fragment of every sampled pixel. Upper bounds of exact-image.
// Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_init();
  float r_px = u_radius * pixels_per_metre(v.z);
  vec2 centre = vec2(v.pix);
  uint seed = pcg_hash(uint(v.pix.x) + pcg_hash(uint(v.pix.y) + pcg_hash(u_frame)));
#ifdef KERNEL_HALTON
  // Cranley-Patterson rotation: one random shift of the (u, v) square per
  // pixel decorrelates neighbours while keeping the sequence's uniformity;
  // the shift is per pixel only, so successive frames continue one sequence.
  uint pseed = pcg_hash(uint(v.pix.x) * 9781u + uint(v.pix.y) * 6271u + 17u);
  vec2 shift = vec2(rng_unit(pseed), rng_unit(pseed));
  uint base = u_frame * uint(u_samples) + 1u;  // index 0 is (0, 0)
#else
  // sigma = r/2: ~86 % of the samples land inside the disk of radius r.
  float sigma = 0.5 * r_px;
#endif
  for (int s = 0; s < u_samples; ++s) {
#ifdef KERNEL_HALTON
    uint idx = base + uint(s);
    vec2 uv = fract(vec2(radical_inverse2(idx), radical_inverse3(idx)) + shift);
    float rad = r_px * sqrt(uv.x);
    float phi = 6.28318530718 * uv.y;
    vec2 off = rad * vec2(cos(phi), sin(phi));
#else
    // Box-Muller.
    float u1 = max(rng_unit(seed), 1e-7);
    float u2 = rng_unit(seed);
    vec2 off = sigma * sqrt(-2.0 * log(u1)) * vec2(cos(6.28318530718 * u2), sin(6.28318530718 * u2));
#endif
    ivec2 q = ivec2(floor(centre + off + 0.5));
    if (!inside_buffer(q)) continue;
    scan_pixel(q, v.p, v.id, b);
  }
  finish_pixel(o, b);
}
