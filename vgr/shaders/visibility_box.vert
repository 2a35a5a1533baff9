// visibility_box.vert — the vgr visibility pass's box queries
// (vgr/src/gl/visibility_pass.hpp): 12 front-or-back triangles of the world
// box [u_min, u_max], counter-clockwise seen from outside (back faces culled).
uniform vec3 u_min;
uniform vec3 u_max;
uniform mat4 u_view;
uniform mat4 u_projection;
const uint kCorners[36] = uint[36](
  0u, 4u, 6u, 0u, 6u, 2u,   // -x
  1u, 3u, 7u, 1u, 7u, 5u,   // +x
  0u, 1u, 5u, 0u, 5u, 4u,   // -y
  2u, 6u, 7u, 2u, 7u, 3u,   // +y
  0u, 2u, 3u, 0u, 3u, 1u,   // -z
  4u, 5u, 7u, 4u, 7u, 6u);  // +z
void main() {
  uint c = kCorners[gl_VertexID];
  vec3 p = mix(u_min, u_max, vec3(float(c & 1u), float((c >> 1) & 1u), float((c >> 2) & 1u)));
  gl_Position = u_projection * (u_view * vec4(p, 1.0));
}
