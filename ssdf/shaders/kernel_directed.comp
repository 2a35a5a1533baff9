// kernel_directed.comp — directed SSDF (DSSDF, paper §3.2): march from p
// along the view-space surface normal (the paper's "1 Vector") or, with
// DIRECTED_CONE, along u_samples Halton directions in a cone of half-angle
// u_cone_cos around it, looked up in a latitude-longitude LUT of unit
// vectors as the paper does. Step = the view-space length of one pixel at
// the ray point's depth, so every pixel the ray crosses is visited. A hit is
//   * a fragment of another object at the pixel the ray point projects to
//     whose depth is within one step of the point's depth: the distance is
//     |P(f) - p| of that fragment (a true point-to-surface-point distance);
//   * or a ray point inside another object (solid-aware): at its pixel, the
//     nearest fragment in front of the point (of the objects other than
//     A(x), in the environment) is front-facing, the nearest one behind it
//     is back-facing, and both are that object's. That catches a ray that
//     enters an object through a face seen edge-on (which leaves no
//     fragment) between the object's front and back fragments. The entry is
//     then refined by kBisections halvings of the last step with the same
//     inside test; the distance is that of the innermost point found inside,
//     so it lies within a pixel footprint of the image-space solid's
//     boundary (it may be up to that much below exact-image, which only
//     knows fragment points). Open sheets have no back face behind them and
//     never count as solids; a wrongly wound (inside-out) object is never
//     inside either, so it only loses the solid hits.
// Fragments need no order: the nearest ones in front and behind are a
// minimum over the pixel's fragments (ties by id_flags). Minimised over
// directions; +inf if none within D. Sources: common.glsl,
// kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

#ifdef DIRECTED_CONE
// RGBA32F, texel (i, j): phi = 2 pi (i+.5)/W, theta = pi (j+.5)/H.
layout(binding = UNIT_DIRECTION_LUT) uniform sampler2D u_dir_lut;
uniform float u_cone_cos;  // cos(half angle)
#endif

// Resume state (u_state, kernel_common.glsl): x = direction s (bits 0-27)
// | bisection halvings left (bits 28-30; 0 = marching) | a hit at the
// current pixel (bit 31); y = ray length t (marching) or the inside end of
// the bisection interval; z = fragment cursor at the current pixel (0 = take
// a step). u_solid_state: x = the ray length before the last step
// (marching) or the outside end of the interval; y, z = pool indices of the
// nearest fragments in front of / behind the point found so far at the
// current pixel (kNone: none), reloaded on resume.
layout(rgba32ui, binding = IMAGE_RESUME_SOLID) uniform uimage2D u_solid_state;
const uint kBisections = 6u;  // the entry to 1/64 of a step
const uint kNone = 0xffffffffu;

// The nearest fragments in front of (b) and behind (a) the ray point at its
// pixel: depth, id_flags (0: none; object ids are >= 1), pool index.
struct Solid {
  float zb, za;
  uint fb, fa;
  uint ib, ia;
};
Solid solid_none() { return Solid(-1.0, kInf, 0u, 0u, kNone, kNone); }
Solid solid_reload(uint ib, uint ia) {
  Solid s = solid_none();
  if (ib != kNone) {
    Fragment f = load_fragment(ib);
    s.zb = f.depth;
    s.fb = f.id_flags;
    s.ib = ib;
  }
  if (ia != kNone) {
    Fragment f = load_fragment(ia);
    s.za = f.depth;
    s.fa = f.id_flags;
    s.ia = ia;
  }
  return s;
}
// Inside one object: entered (front-facing in front) and not yet left
// (back-facing behind), the same object on both sides.
bool solid_inside(Solid s) {
  return s.fb != 0u && s.fa != 0u && (s.fb & kFrontFacingBit) != 0u && (s.fa & kFrontFacingBit) == 0u &&
         (s.fb & kObjectIdMask) == (s.fa & kObjectIdMask);
}

// Fragments [i, min(i + 8, end)) of pixel q against the ray point at depth
// zq: with `hits`, each fragment of another object within tol of zq is a hit
// candidate; every one of them updates the nearest in front / behind.
// Returns whether any was a hit.
#define KD_SCAN1(K)                                                                    \
  if (i + (K) < end) {                                                                  \
    Fragment f = load_fragment(i + (K));                                                \
    uint id = f.id_flags & kObjectIdMask;                                               \
    if (id != v.id && in_env(id)) {                                                     \
      if (hits && abs(f.depth - zq) <= tol) {                                           \
        vec3 P = frag_point(qf, f.depth);                                               \
        consider(b, point_distance(v.p, P), id, P);                                     \
        hit = true;                                                                     \
      }                                                                                 \
      if (f.depth < zq) {                                                               \
        if (f.depth > sol.zb || (f.depth == sol.zb && f.id_flags < sol.fb)) {           \
          sol.zb = f.depth;                                                             \
          sol.fb = f.id_flags;                                                          \
          sol.ib = i + (K);                                                             \
        }                                                                               \
      } else if (f.depth > zq) {                                                        \
        if (f.depth < sol.za || (f.depth == sol.za && f.id_flags < sol.fa)) {           \
          sol.za = f.depth;                                                             \
          sol.fa = f.id_flags;                                                          \
          sol.ia = i + (K);                                                             \
        }                                                                               \
      }                                                                                 \
    }                                                                                   \
  }
bool scan_chunk(ivec2 q, uint i, uint end, float zq, float tol, bool hits, Visible v, inout Best b,
                inout Solid sol) {
  vec2 qf = vec2(q);
  bool hit = false;
  KD_SCAN1(0u) KD_SCAN1(1u) KD_SCAN1(2u) KD_SCAN1(3u) KD_SCAN1(4u) KD_SCAN1(5u) KD_SCAN1(6u) KD_SCAN1(7u)
  return hit;
}

// The one-pixel step at ray length t: the view-space length of a pixel at
// the ray point's depth.
float step_length(Visible v, vec3 dir, float t) {
  float zc = -(v.p.z + t * dir.z);
  return 1.0 / pixels_per_metre(max(zc, u_near));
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
  // One flat loop over (direction, step or halving, chunk of 8 fragments);
  // the state is described above the Solid struct.
  uint s = st.x & 0x0fffffffu;
  uint bis = (st.x >> 28u) & 7u;
  bool hit = (st.x & 0x80000000u) != 0u;
  float t = uintBitsToFloat(st.y);
  uint cursor = st.z;
  float lo = 0.0;
  Solid sol = solid_none();
  if (u_resume) {
    uvec4 e = imageLoad(u_solid_state, o);
    lo = uintBitsToFloat(e.x);
    sol = solid_reload(e.y, e.z);
  }
  uint it = 0u;
  while (s < dirs) {
    if (it++ >= u_budget) {
      imageStore(u_solid_state, o, uvec4(floatBitsToUint(lo), sol.ib, sol.ia, 0u));
      suspend_pixel(o, b, uvec3(s | (bis << 28u) | (hit ? 0x80000000u : 0u), floatBitsToUint(t), cursor));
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
    bool marching = bis == 0u;
    if (marching && cursor == 0u) {  // next step
      lo = t;
      t += step_length(v, dir, t);
    }
    float tq = marching ? t : 0.5 * (lo + t);  // bisection: the middle of (outside lo, inside t)
    vec3 q = v.p + tq * dir;
    float zq = -q.z;
    ivec2 qi = ivec2(floor(project_to_pixel(q) + 0.5));
    bool usable = zq > u_near && inside_buffer(qi);
    if (marching && (!(t < b.d) || !usable)) {  // b.d <= D: nothing nearer can follow
      ++s;
      t = 0.0;
      cursor = 0u;
      hit = false;
      sol = solid_none();  // a hit earlier in this pixel may end it halfway through its fragments
      continue;
    }
    bool inside = false;
    if (usable) {
      float tol = 1.0 / pixels_per_metre(zq);
      uint i0 = frag_offset(pixel_index(qi)) + cursor;
      uint i1 = frag_offset(pixel_index(qi) + 1u);
      hit = scan_chunk(qi, i0, i1, zq, tol, marching, v, b, sol) || hit;
      if (i0 + 8u < i1) {
        cursor += 8u;
        continue;
      }
      inside = solid_inside(sol);  // the pixel is scanned
      if (inside) consider(b, point_distance(v.p, q), sol.fb & kObjectIdMask, q);
    }  // a halving point off the buffer or before the near plane counts as outside
    sol = solid_none();
    cursor = 0u;
    if (marching) {
      if (inside) {
        bis = kBisections;  // entered during the last step: halve (lo, t)
        hit = false;
      } else if (hit) {  // the first pixel with a hit ends this direction
        ++s;
        t = 0.0;
        hit = false;
      }
    } else {
      if (inside) t = tq;
      else lo = tq;
      if (--bis == 0u) {
        ++s;
        t = 0.0;
      }
    }
  }
  finish_pixel(o, b);
}
