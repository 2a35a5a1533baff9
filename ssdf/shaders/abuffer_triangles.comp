// abuffer_triangles.comp — the per-frame triangle table of
// ABufferOptions::triangle_refs (ssdf/fragment_buffer.hpp): one dispatch per
// draw item, in draw order, writes entry u_tri_base + t = the view-space
// corners of the draw's triangle t (9 floats), the table that the fragments'
// triangle references (abuf_fragment_triangle: u_tri_base + gl_PrimitiveID)
// point into. After abuffer_common.glsl.
//
// Why a compute copy and not a geometry shader in the capture pass: the
// fragment bits of every mode come from one shared vertex stage
// (visible.vert) and must stay identical with the option on and off; a copy
// beside the passes leaves the raster pipeline exactly as it is, costs one
// read of the mesh per frame (what one more vertex pass would cost), and
// sees the same deformed positions (GpuMesh::update_positions happens
// before capture). The corners use visible.vert's expression (view * (model
// * object), `precise`), so they are the corners the planes came from.
layout(local_size_x = 64) in;

layout(std430, binding = SSBO_MESH_POSITIONS) readonly buffer MeshPositions { float mesh_positions[]; };  // xyz
layout(std430, binding = SSBO_MESH_INDICES) readonly buffer MeshIndices { uint mesh_indices[]; };  // 3 per triangle
layout(std430, binding = SSBO_TRIANGLE_TABLE_OUT0) writeonly buffer OutTriangles0 { float tris0[]; };
layout(std430, binding = SSBO_TRIANGLE_TABLE_OUT0 + 1) writeonly buffer OutTriangles1 { float tris1[]; };
layout(std430, binding = SSBO_TRIANGLE_TABLE_OUT0 + 2) writeonly buffer OutTriangles2 { float tris2[]; };
layout(std430, binding = SSBO_TRIANGLE_TABLE_OUT0 + 3) writeonly buffer OutTriangles3 { float tris3[]; };

uniform mat4 u_model;      // object -> world
uniform mat4 u_view;       // world -> view
uniform uint u_tri_base;   // table index of the draw's triangle 0
uniform uint u_first;      // first triangle of this dispatch (meshes over 64 * 32768 triangles)
uniform uint u_count;      // triangles in the draw
uniform uint u_tri_shift;  // log2 entries per binding

vec3 corner_view(uint corner) {
  uint v = mesh_indices[corner];
  vec4 object = vec4(mesh_positions[3u * v], mesh_positions[3u * v + 1u], mesh_positions[3u * v + 2u], 1.0);
  precise vec4 w = u_view * (u_model * object);
  return w.xyz;
}

void store(uint b, uint k, float v) {
  if (b == 0u) tris0[k] = v;
  else if (b == 1u) tris1[k] = v;
  else if (b == 2u) tris2[k] = v;
  else tris3[k] = v;
}

void main() {
  uint t = u_first + gl_GlobalInvocationID.x;
  if (t >= u_count) return;
  precise vec3 a = corner_view(3u * t);
  precise vec3 b = corner_view(3u * t + 1u);
  precise vec3 c = corner_view(3u * t + 2u);
  uint e = u_tri_base + t;
  uint bind = e >> u_tri_shift;
  uint k = (e & ((1u << u_tri_shift) - 1u)) * TRIANGLE_FLOATS;
  store(bind, k + 0u, a.x);
  store(bind, k + 1u, a.y);
  store(bind, k + 2u, a.z);
  store(bind, k + 3u, b.x);
  store(bind, k + 4u, b.y);
  store(bind, k + 5u, b.z);
  store(bind, k + 6u, c.x);
  store(bind, k + 7u, c.y);
  store(bind, k + 8u, c.z);
}
