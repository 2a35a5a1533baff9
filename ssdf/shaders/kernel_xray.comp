// kernel_xray.comp — X-ray (paper §3.2, "Accounting for occluded
// distances"): distance along the pixel's view ray from the visible point to
// the nearest fragment of another object behind it. XRAY_BACK starts from
// the back side of the visible object instead: the nearest back-facing
// fragment of A(x) behind p (falls back to p itself when the object has no
// back face there, e.g. an open surface).
// Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  // Two loops over one pixel's fragments (<= 2 x 254 iterations in any
  // A-buffer mode): far below the driver's loop cap, no passes needed.
  uint i0 = frag_offset(pixel_index(v.pix));
  uint i1 = frag_offset(pixel_index(v.pix) + 1u);
  float zs = v.z;
#ifdef XRAY_BACK
  float zb = kInf;
  for (uint i = i0; i < i1; ++i) {
    Fragment f = load_fragment(i);
    if ((f.id_flags & kObjectIdMask) == v.id && (f.id_flags & kFrontFacingBit) == 0u && f.depth > v.z)
      zb = min(zb, f.depth);
  }
  if (zb < kInf) zs = zb;
#endif
  vec3 ps = frag_point(vec2(v.pix), zs);
  Best b = best_start(o);
  for (uint i = i0; i < i1; ++i) {
    Fragment f = load_fragment(i);
    uint id = f.id_flags & kObjectIdMask;
    if (id == v.id || !(f.depth > zs) || !in_env(id)) continue;
    vec3 P = frag_point(vec2(v.pix), f.depth);
    consider(b, point_distance(ps, P), id, P);
  }
  finish_pixel(o, b);
}
