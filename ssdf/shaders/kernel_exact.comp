// kernel_exact.comp — exact-image (docs/architecture.md §2): every fragment of every pixel
// inside a conservative screen-space bound of the ball B(p, D).
// Sources: common.glsl, kernel_common.glsl, this file.
//
// The bound: the ball lies in its bounding box [p - D, p + D]. Over that box
// ndc_x = x / (z t a) is extreme at a corner: the right edge x1 = p.x + D
// projects furthest out at the *nearest* depth when x1 > 0 (a point nearer
// the camera projects further from the centre) and at the farthest depth
// when x1 < 0; the left edge mirrors it; y likewise. The nearest depth is
// z - D; if that is at or before the near plane the ball reaches the camera
// and the bound is the whole buffer. One pixel of slack covers rounding; the
// rectangle is clamped to the (guarded) buffer.
layout(local_size_x = 8, local_size_y = 8) in;

float extreme_ndc(float edge, float zmin, float zmax, float scale, bool upper) {
  float z = (upper == (edge > 0.0)) ? zmin : zmax;
  return edge / (z * scale);
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  uvec3 st;
  if (!resume_state(o, st)) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_start(o);
  ivec2 lo = ivec2(0), hi = u_buffer_size - 1;
  float zmin = v.z - u_radius, zmax = v.z + u_radius;
  if (zmin > u_near) {
    vec2 scale = vec2(u_tan_half_fov_y * u_aspect, u_tan_half_fov_y);
    vec2 nmin = vec2(extreme_ndc(v.p.x - u_radius, zmin, zmax, scale.x, false),
                     extreme_ndc(v.p.y - u_radius, zmin, zmax, scale.y, false));
    vec2 nmax = vec2(extreme_ndc(v.p.x + u_radius, zmin, zmax, scale.x, true),
                     extreme_ndc(v.p.y + u_radius, zmin, zmax, scale.y, true));
    vec2 pmin = (nmin + 1.0) * 0.5 * vec2(u_size) - 0.5 + float(u_guard);
    vec2 pmax = (nmax + 1.0) * 0.5 * vec2(u_size) - 0.5 + float(u_guard);
    // Clamp in float first: a bound far off screen must not overflow int.
    pmin = clamp(floor(pmin) - 1.0, vec2(0.0), vec2(u_buffer_size - 1));
    pmax = clamp(ceil(pmax) + 1.0, vec2(0.0), vec2(u_buffer_size - 1));
    lo = ivec2(pmin);
    hi = ivec2(pmax);
  }
  // One flat loop over (pixel of the bound, chunk of its fragments).
  uint bw = uint(hi.x - lo.x + 1), count = bw * uint(hi.y - lo.y + 1);
  uint k = st.x, cursor = st.y;
  uint it = 0u;
  while (k < count) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(k, cursor, 0u));
      return;
    }
    ivec2 q = lo + ivec2(int(k % bw), int(k / bw));
    uint i0 = frag_offset(pixel_index(q)) + cursor;
    uint i1 = frag_offset(pixel_index(q) + 1u);
    scan_chunk(q, i0, i1, v.p, v.id, b);
    if (i0 + 8u >= i1) {
      ++k;
      cursor = 0u;
    } else {
      cursor += 8u;
    }
  }
  finish_pixel(o, b);
}
