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
layout(binding = 3) uniform sampler2D u_dir_lut;  // RGBA32F, texel (i, j): phi = 2 pi (i+.5)/W, theta = pi (j+.5)/H
uniform float u_cone_cos;                         // cos(half angle)
#endif

// Marches one ray; returns true on a hit (b updated).
bool march(Visible v, vec3 dir, inout Best b) {
  float t = 0.0;
  for (int iter = 0; iter < 65536; ++iter) {
    float zq = -(v.p.z + t * dir.z);
    float step_len = 1.0 / pixels_per_metre(max(zq, u_near));
    t += step_len;
    if (!(t < b.d)) return false;  // b.d <= D: nothing nearer can follow
    vec3 q = v.p + t * dir;
    zq = -q.z;
    if (zq <= u_near) return false;
    ivec2 qi = ivec2(floor(project_to_pixel(q) + 0.5));
    if (!inside_buffer(qi)) return false;
    float tol = 1.0 / pixels_per_metre(zq);
    uint i0 = frag_offsets[pixel_index(qi)];
    uint i1 = frag_offsets[pixel_index(qi) + 1u];
    bool hit = false;
    for (uint i = i0; i < i1; ++i) {
      Fragment f = load_fragment(i);
      uint id = f.id_flags & kObjectIdMask;
      if (id == v.id || !in_env(id) || abs(f.depth - zq) > tol) continue;
      consider(b, point_distance(v.p, frag_point(vec2(qi), f.depth)), id);
      hit = true;
    }
    if (hit) return true;
  }
  return false;
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  vec3 n = texelFetch(u_vis_normal, v.pix, 0).xyz;
  // No usable normal: face the camera.
  n = dot(n, n) > 1e-12 ? normalize(n) : -normalize(v.p);
  Best b = best_init();
#ifdef DIRECTED_CONE
  // Orthonormal frame around n (Duff et al. 2017, "Building an orthonormal
  // basis, revisited").
  float sgn = n.z >= 0.0 ? 1.0 : -1.0;
  float a = -1.0 / (sgn + n.z);
  float bb = n.x * n.y * a;
  vec3 t1 = vec3(1.0 + sgn * n.x * n.x * a, sgn * bb, -sgn * n.x);
  vec3 t2 = vec3(bb, sgn + n.y * n.y * a, -n.y);
  uint pseed = pcg_hash(uint(v.pix.x) * 9781u + uint(v.pix.y) * 6271u + 17u);
  float phi_shift = rng_unit(pseed);  // per-pixel rotation about n
  uint base = u_frame * uint(u_samples);
  for (int s = 0; s < u_samples; ++s) {
    uint idx = base + uint(s);
    float phi01 = fract(radical_inverse2(idx) + phi_shift);
    float cos_theta = 1.0 - radical_inverse3(idx) * (1.0 - u_cone_cos);  // uniform on the cap
    float theta01 = acos(clamp(cos_theta, -1.0, 1.0)) / 3.14159265359;
    vec3 l = textureLod(u_dir_lut, vec2(phi01, theta01), 0.0).xyz;
    vec3 dir = normalize(l.x * t1 + l.y * t2 + l.z * n);
    march(v, dir, b);
  }
#else
  march(v, n, b);
#endif
  finish_pixel(o, b);
}
