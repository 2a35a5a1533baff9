// kernel_directed.comp — directed SSDF (DSSDF, paper §3.2): march from p
// along the view-space surface normal (the paper's "1 Vector") or, with
// DIRECTED_CONE, along u_samples Halton directions in a cone of half-angle
// u_cone_cos around it, looked up in a latitude-longitude LUT of unit
// vectors as the paper does. Step = the view-space length of one pixel at
// the ray point's depth, so every pixel the ray crosses is visited; a hit is
// a fragment of another object at the pixel the ray point projects to whose
// depth is within one step of the point's depth. The reported distance is
// |P(f) - p| of the hit fragment (a true point-to-surface-point distance,
// hence never below exact-image), minimised over directions; +inf if none
// within D. Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

#ifdef DIRECTED_CONE
// RGBA32F, texel (i, j): phi = 2 pi (i+.5)/W, theta = pi (j+.5)/H.
layout(binding = UNIT_DIRECTION_LUT) uniform sampler2D u_dir_lut;
uniform float u_cone_cos;  // cos(half angle)
#endif

// Fragments [i, min(i + 8, end)) of pixel q within tol of depth zq: each
// one a hit candidate. Returns whether any was.
#define KD_SCAN1(K)                                                              \
  if (i + (K) < end) {                                                            \
    Fragment f = load_fragment(i + (K));                                          \
    uint id = f.id_flags & kObjectIdMask;                                         \
    if (id != v.id && in_env(id) && abs(f.depth - zq) <= tol) {                   \
      vec3 P = frag_point(qf, f.depth);                                           \
      consider(b, point_distance(v.p, P), id, P);                                 \
      hit = true;                                                                 \
    }                                                                             \
  }
bool scan_hits(ivec2 q, uint i, uint end, float zq, float tol, Visible v, inout Best b) {
  vec2 qf = vec2(q);
  bool hit = false;
  KD_SCAN1(0u) KD_SCAN1(1u) KD_SCAN1(2u) KD_SCAN1(3u) KD_SCAN1(4u) KD_SCAN1(5u) KD_SCAN1(6u) KD_SCAN1(7u)
  return hit;
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  uvec3 st;
  if (!resume_state(o, st)) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  vec3 n = texelFetch(u_vis_normal, v.pix, 0).xyz;
  // No usable normal: face the camera.
  n = dot(n, n) > 1e-12 ? normalize(n) : -normalize(v.p);
  Best b = best_start(o);
#ifdef DIRECTED_CONE
  // Orthonormal frame around n (Duff et al. 2017, "Building an orthonormal
  // basis, revisited").
  float sgn = n.z >= 0.0 ? 1.0 : -1.0;
  float ca = -1.0 / (sgn + n.z);
  float cb = n.x * n.y * ca;
  vec3 t1 = vec3(1.0 + sgn * n.x * n.x * ca, sgn * cb, -sgn * n.x);
  vec3 t2 = vec3(cb, sgn + n.y * n.y * ca, -n.y);
  uint pseed = pcg_hash(uint(v.pix.x) * 9781u + uint(v.pix.y) * 6271u + 17u);
  float phi_shift = rng_unit(pseed);  // per-pixel rotation about n
  uint dirs = uint(u_samples);
#else
  uint dirs = 1u;
#endif
  // One flat loop; state: direction (bit 31: a hit at the current pixel),
  // ray length t, fragment cursor at the current pixel (0 = take a step).
  uint s = st.x & 0x7fffffffu;
  bool hit = (st.x & 0x80000000u) != 0u;
  float t = uintBitsToFloat(st.y);
  uint cursor = st.z;
  uint it = 0u;
  while (s < dirs) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(s | (hit ? 0x80000000u : 0u), floatBitsToUint(t), cursor));
      return;
    }
#ifdef DIRECTED_CONE
    uint idx = u_frame * dirs + s;
    float phi01 = fract(radical_inverse2(idx) + phi_shift);
    float cos_theta = 1.0 - radical_inverse3(idx) * (1.0 - u_cone_cos);  // uniform on the cap
    float theta01 = acos(clamp(cos_theta, -1.0, 1.0)) / 3.14159265359;
    vec3 l = textureLod(u_dir_lut, vec2(phi01, theta01), 0.0).xyz;
    vec3 dir = normalize(l.x * t1 + l.y * t2 + l.z * n);
#else
    vec3 dir = n;
#endif
    if (cursor == 0u) {  // next step: one pixel's view-space length at the current depth
      float zc = -(v.p.z + t * dir.z);
      t += 1.0 / pixels_per_metre(max(zc, u_near));
    }
    vec3 q = v.p + t * dir;
    float zq = -q.z;
    ivec2 qi = ivec2(floor(project_to_pixel(q) + 0.5));
    if (!(t < b.d) || zq <= u_near || !inside_buffer(qi)) {  // b.d <= D: nothing nearer can follow
      ++s;
      t = 0.0;
      cursor = 0u;
      hit = false;
      continue;
    }
    float tol = 1.0 / pixels_per_metre(zq);
    uint i0 = frag_offset(pixel_index(qi)) + cursor;
    uint i1 = frag_offset(pixel_index(qi) + 1u);
    hit = scan_hits(qi, i0, i1, zq, tol, v, b) || hit;
    if (i0 + 8u < i1) {
      cursor += 8u;
    } else if (hit) {  // the first pixel with a hit ends this direction
      ++s;
      t = 0.0;
      cursor = 0u;
      hit = false;
    } else {
      cursor = 0u;
    }
  }
  finish_pixel(o, b);
}
