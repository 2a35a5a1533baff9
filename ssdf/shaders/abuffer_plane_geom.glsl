// abuffer_plane_geom.glsl — geometry stage of every A-buffer geometry pass
// (visible.vert -> this -> visible.frag / abuffer_capture.frag). Embedded as
// .glsl (the shader glob has no .geom).
//
// Why: llvmpipe interpolates varyings with different arithmetic in its
// multisample and single-sample rasterisers (measured: 1-2 ulp apart in
// linear depth at the same pixel), so an interpolated depth cannot be
// bit-identical between the stencil-routed mode and the others. Instead each
// fragment intersects its pixel-centre ray with the triangle's view-space
// plane, from flat per-primitive values computed here once per triangle by
// the same code in every program: the same bits in every pass and mode.

layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 v_view[];
invariant gl_Position;
flat out vec4 g_plane;   // (n, d): dot(n, p) = d on the triangle (view space, n unnormalised)
flat out vec2 g_range;   // min / max linear depth of the vertices (clamp of the intersection)

void main() {
  precise vec3 e1 = v_view[1] - v_view[0];
  precise vec3 e2 = v_view[2] - v_view[0];
  precise vec3 n = cross(e1, e2);
  precise float d = dot(n, v_view[0]);
  float z0 = -v_view[0].z, z1 = -v_view[1].z, z2 = -v_view[2].z;
  vec2 range = vec2(min(z0, min(z1, z2)), max(z0, max(z1, z2)));
  for (int i = 0; i < 3; ++i) {
    gl_Position = gl_in[i].gl_Position;
    g_plane = vec4(n, d);
    g_range = range;
    EmitVertex();
  }
  EndPrimitive();
}
