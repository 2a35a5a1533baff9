// visibility_mesh.vert — the vgr visibility pass's chunk draws
// (vgr/src/gl/visibility_pass.hpp). corner_view() and the `precise` product
// are ssdf/shaders/visible.vert's (its twin): same expressions on the same
// bits give the same clip x, y, w, hence the same covered pixels. Only the z
// row of the projection differs (reversed Z, see the header). The mesh
// buffers are bound as in the A-buffer (ssdf/shader_interface.hpp).
layout(std430, binding = SSBO_MESH_POSITIONS) readonly buffer MeshPositions { float mesh_positions[]; };
layout(std430, binding = SSBO_MESH_INDICES) readonly buffer MeshIndices { uint mesh_indices[]; };
uniform mat4 u_model;
uniform mat4 u_view;
uniform mat4 u_projection;
uniform float u_far_clip;
invariant gl_Position;
out float gl_ClipDistance[1];
vec4 corner_view(uint corner) {
  uint v = mesh_indices[corner];
  vec4 object = vec4(mesh_positions[3u * v], mesh_positions[3u * v + 1u], mesh_positions[3u * v + 2u], 1.0);
  return u_view * (u_model * object);
}
void main() {
  precise vec4 a = corner_view(uint(gl_VertexID));
  gl_Position = u_projection * a;
  gl_ClipDistance[0] = u_far_clip + a.z;  // linear depth is -a.z
}
