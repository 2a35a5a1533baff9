// visible.vert — the one vertex stage of every A-buffer geometry pass: the
// visible-surface pass and all capture passes (count, fill, list, stencil).
// Sharing the exact code (and `invariant gl_Position`) makes every pass
// rasterise the same fragments, and the fragment depth comes from flat
// per-triangle values, so the modes produce identical per-pixel fragment
// multisets (ssdf/abuffer.hpp).
//
// Why per-triangle planes: llvmpipe interpolates varyings with different
// arithmetic in its multisample and single-sample rasterisers (measured: 1-2
// ulp apart in linear depth at the same pixel), so an interpolated depth
// cannot be bit-identical between the stencil-routed mode and the others.
// Each fragment instead intersects its pixel-centre ray with the triangle's
// view-space plane (abuffer_common.glsl). The plane needs all three corners:
// vertex pulling (glDrawArrays over the index count; each invocation reads its
// triangle's three indices and positions from the GpuMesh buffers as SSBOs)
// computes it with the same code for each corner, so the provoking vertex's
// copy is the same bits whichever corner it is. (A geometry shader would do
// the same; pulling keeps the pipeline at two stages. Not timed against each
// other under equal load.)

layout(std430, binding = SSBO_MESH_POSITIONS) readonly buffer MeshPositions { float mesh_positions[]; };  // xyz
layout(std430, binding = SSBO_MESH_INDICES) readonly buffer MeshIndices { uint mesh_indices[]; };  // 3 per triangle

uniform mat4 u_model;       // object -> world
uniform mat4 u_view;        // world -> view
uniform mat4 u_projection;  // view -> clip (guarded frustum, ssdf::make_view)

invariant gl_Position;
flat out vec4 g_plane;  // (n, d): dot(n, p) = d on the triangle (view space, n unnormalised)
flat out vec2 g_range;  // min / max linear depth of the corners (clamp of the intersection)

vec4 corner_view(uint corner) {
  uint v = mesh_indices[corner];
  vec4 object = vec4(mesh_positions[3u * v], mesh_positions[3u * v + 1u], mesh_positions[3u * v + 2u], 1.0);
  return u_view * (u_model * object);
}

void main() {
  uint first = uint(gl_VertexID) - uint(gl_VertexID) % 3u;
  precise vec4 a = corner_view(first);
  precise vec4 b = corner_view(first + 1u);
  precise vec4 c = corner_view(first + 2u);
  precise vec3 n = cross(b.xyz - a.xyz, c.xyz - a.xyz);
  precise float d = dot(n, a.xyz);
  g_plane = vec4(n, d);
  g_range = vec2(min(-a.z, min(-b.z, -c.z)), max(-a.z, max(-b.z, -c.z)));
  uint k = uint(gl_VertexID) % 3u;
  gl_Position = u_projection * (k == 0u ? a : (k == 1u ? b : c));
}
