// visible.vert — the one vertex stage of every A-buffer geometry pass: the
// visible-surface pass and all capture passes (count, fill, list, stencil).
// Sharing the exact code (and `invariant gl_Position`) makes every pass
// rasterise the same fragments with bit-identical interpolants, so the modes
// produce identical per-pixel fragment multisets (ssdf/abuffer.hpp). The
// depth itself comes from abuffer_plane_geom.glsl (ray-plane, see there).

layout(location = 0) in vec3 a_position;  // object space

uniform mat4 u_model;       // object -> world
uniform mat4 u_view;        // world -> view
uniform mat4 u_projection;  // view -> clip (guarded frustum, ssdf::make_view)

invariant gl_Position;
out vec3 v_view;  // view-space position (camera looks down -Z)

void main() {
  vec4 world = u_model * vec4(a_position, 1.0);
  vec4 view = u_view * world;
  v_view = view.xyz;
  gl_Position = u_projection * view;
}
