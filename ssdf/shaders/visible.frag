// visible.frag — the depth-tested visible-surface pass (FragmentBuffer
// visible_*): nearest linear depth, its object id, its view-space face normal.
// After abuffer_common.glsl (ABUF_FRAGMENT_STAGE).

// gl_FragDepth = depth * 2^-k: multiplying by a power of two is exact, so the
// depth test orders fragments by the very float the A-buffer stores and the
// visible depth is bit-equal to the minimum fragment depth (window z would
// order by a different, rounded quantity).
uniform float u_depth_scale;

layout(location = 0) out float o_depth;
layout(location = 1) out uint o_id;
layout(location = 2) out vec4 o_normal;

void main() {
  float depth = abuf_fragment_depth();
  o_depth = depth;
  o_id = u_object_id & OBJECT_ID_MASK;
  // Face normal: the triangle's plane normal (visible.vert; the
  // exact value dFdx/dFdy of the view position would approximate), turned
  // to face the camera at the origin: dot(n, ray) < 0.
  vec3 n = g_plane.xyz;
  float len = length(n);
  n = len > 0.0 ? n / len : vec3(0.0, 0.0, 1.0);
  if (dot(n, abuf_pixel_ray()) > 0.0) n = -n;
  o_normal = vec4(n, 0.0);
  gl_FragDepth = depth * u_depth_scale;
}
