// abuffer_common.glsl — shared by the A-buffer's own shaders (ssdf/src/abuffer*.cpp).
// Bindings, status word indices (ST_*), constants and the structs Node /
// NodeWithTriangle come from the shader interface (ssdf/shader_interface.hpp,
// generated #defines ahead of this file). The read side for the kernels is
// shaders/common.glsl; this file has the *write* side of the same fragment
// layout plus the capture-time structures.

// Guarded buffer size (pixels); pixel p = y * W + x (GL row order).
uniform ivec2 u_abuf_size;
uint abuf_pixel(ivec2 p) { return uint(p.y * u_abuf_size.x + p.x); }

// Order-independent per-pixel checksum term: sum over a pixel's fragments of
// hash(depth bits, id_flags) mod 2^32 detects a lost fragment that another
// pixel-local duplicate would hide from a plain count (stencil mis-routing
// can do exactly that). Finaliser from MurmurHash3 (Appleby).
uint abuf_fragment_hash(uint depth_bits, uint id_flags) {
  uint h = depth_bits * 0xcc9e2d51u;
  h = (h << 15) | (h >> 17);
  h ^= id_flags * 0x1b873593u + 0x9e3779b9u;
  h ^= h >> 16;
  h *= 0x85ebca6bu;
  h ^= h >> 13;
  h *= 0xc2b2ae35u;
  h ^= h >> 16;
  return h;
}

#ifdef ABUF_STATUS
// Indexed by ST_* (ssdf::StatusWord).
layout(std430, binding = SSBO_ABUF_STATUS) coherent buffer AbufStatus { uint abuf_status[]; };
#endif

#ifdef ABUF_WRITE_FRAGMENTS
// The FragmentBuffer fragments, writable: same bindings and split rule as
// common.glsl's load_fragment() (u_out_shift = log2 records per binding).
layout(std430, binding = SSBO_FRAGMENTS0) writeonly buffer OutFragments0 { uvec2 out_frags0[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 1) writeonly buffer OutFragments1 { uvec2 out_frags1[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 2) writeonly buffer OutFragments2 { uvec2 out_frags2[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 3) writeonly buffer OutFragments3 { uvec2 out_frags3[]; };
uniform uint u_out_shift;
void abuf_store_fragment(uint i, uvec2 f) {  // f = (depth bits, id_flags)
  uint b = i >> u_out_shift;
  uint k = i & ((1u << u_out_shift) - 1u);
  if (b == 0u) out_frags0[k] = f;
  else if (b == 1u) out_frags1[k] = f;
  else if (b == 2u) out_frags2[k] = f;
  else out_frags3[k] = f;
}
#ifdef ABUF_TRIANGLES
// FragmentBuffer::triangle_refs, writable: one uint per fragment, the same
// split as the fragments (binding b <-> fragments binding b). Where they are
// bound depends on the pass: the two-pass fill (CAPTURE_FILL) has the node
// pool's bindings free (SSBO_FILL_REFS0); the list copy reads the pool there,
// so they go after it (SSBO_COPY_REFS0). The kernels read them at
// SSBO_TRIANGLE_REFS0 (kernel_subpixel.comp).
#ifdef CAPTURE_FILL
layout(std430, binding = SSBO_FILL_REFS0) writeonly buffer FillRefs0 { uint out_refs0[]; };
layout(std430, binding = SSBO_FILL_REFS0 + 1) writeonly buffer FillRefs1 { uint out_refs1[]; };
layout(std430, binding = SSBO_FILL_REFS0 + 2) writeonly buffer FillRefs2 { uint out_refs2[]; };
layout(std430, binding = SSBO_FILL_REFS0 + 3) writeonly buffer FillRefs3 { uint out_refs3[]; };
#else
layout(std430, binding = SSBO_COPY_REFS0) writeonly buffer CopyRefs0 { uint out_refs0[]; };
layout(std430, binding = SSBO_COPY_REFS0 + 1) writeonly buffer CopyRefs1 { uint out_refs1[]; };
layout(std430, binding = SSBO_COPY_REFS0 + 2) writeonly buffer CopyRefs2 { uint out_refs2[]; };
layout(std430, binding = SSBO_COPY_REFS0 + 3) writeonly buffer CopyRefs3 { uint out_refs3[]; };
#endif
void abuf_store_ref(uint i, uint tri) {
  uint b = i >> u_out_shift;
  uint k = i & ((1u << u_out_shift) - 1u);
  if (b == 0u) out_refs0[k] = tri;
  else if (b == 1u) out_refs1[k] = tri;
  else if (b == 2u) out_refs2[k] = tri;
  else out_refs3[k] = tri;
}
#endif
#endif

#ifdef ABUF_POOL
// Node pool of the linked lists (Yang et al. 2010), split over up to four
// SSBOs like the fragment buffer: node i lives in binding SSBO_NODE_POOL0 +
// (i >> shift). A node is (linear view depth, id | front bit, next node
// index or END_OF_LIST), plus the triangle table index with ABUF_TRIANGLES
// (ABufferOptions::triangle_refs: 16-byte nodes); AbufNode names the struct
// of this variant (both are declared by the shader interface).
#ifdef ABUF_TRIANGLES
#define AbufNode NodeWithTriangle
#else
#define AbufNode Node
#endif
AbufNode abuf_node(float depth, uint id_flags, uint next, uint tri) {
#ifdef ABUF_TRIANGLES
  return AbufNode(depth, id_flags, next, tri);
#else
  return AbufNode(depth, id_flags, next);
#endif
}
uint abuf_node_tri(AbufNode n) {
#ifdef ABUF_TRIANGLES
  return n.tri;
#else
  return 0u;
#endif
}
const uint kEndOfList = END_OF_LIST;
layout(std430, binding = SSBO_NODE_POOL0) coherent buffer Pool0 { AbufNode pool0[]; };
layout(std430, binding = SSBO_NODE_POOL0 + 1) coherent buffer Pool1 { AbufNode pool1[]; };
layout(std430, binding = SSBO_NODE_POOL0 + 2) coherent buffer Pool2 { AbufNode pool2[]; };
layout(std430, binding = SSBO_NODE_POOL0 + 3) coherent buffer Pool3 { AbufNode pool3[]; };
uniform uint u_pool_shift;
uniform uint u_pool_capacity;  // nodes available in total
void abuf_store_node(uint i, AbufNode n) {
  uint b = i >> u_pool_shift;
  uint k = i & ((1u << u_pool_shift) - 1u);
  if (b == 0u) pool0[k] = n;
  else if (b == 1u) pool1[k] = n;
  else if (b == 2u) pool2[k] = n;
  else pool3[k] = n;
}
AbufNode abuf_load_node(uint i) {
  uint b = i >> u_pool_shift;
  uint k = i & ((1u << u_pool_shift) - 1u);
  if (b == 0u) return pool0[k];
  if (b == 1u) return pool1[k];
  if (b == 2u) return pool2[k];
  return pool3[k];
}
#endif

#ifdef ABUF_FRAGMENT_STAGE
flat in vec4 g_plane;       // from visible.vert
flat in vec2 g_range;
uniform uint u_object_id;   // 1 .. 2^31-1
// Camera for the pixel-centre rays (ssdf::ViewParams; same formula as
// view_position() in common.glsl).
uniform ivec2 u_cam_size;
uniform int u_cam_guard;
uniform float u_cam_tan_half_fov_y;
uniform float u_cam_aspect;

// View-space ray through the centre of this fragment's pixel, z = -1.
vec3 abuf_pixel_ray() {
  vec2 pixel = floor(gl_FragCoord.xy);  // integer pixel, whatever the sample position
  vec2 ndc = (pixel + 0.5 - float(u_cam_guard)) / vec2(u_cam_size) * 2.0 - 1.0;
  return vec3(ndc.x * u_cam_tan_half_fov_y * u_cam_aspect, ndc.y * u_cam_tan_half_fov_y, -1.0);
}

// Linear view depth of this fragment: the pixel-centre ray meets the
// triangle's plane at z * ray (dot(n, z * ray) = d). Clamped to the
// triangle's depth range: only grazing triangles or multisample edge
// fragments whose pixel centre lies outside the triangle reach the clamp.
float abuf_fragment_depth() {
  precise vec3 r = abuf_pixel_ray();
  precise float denom = dot(g_plane.xyz, r);
  precise float z = g_plane.w / denom;
  if (!(z >= g_range.x)) z = g_range.x;  // also catches NaN (denom 0)
  if (z > g_range.y) z = g_range.y;
  return z;
}
uint abuf_fragment_id_flags() {
  return (u_object_id & OBJECT_ID_MASK) | (gl_FrontFacing ? FRONT_FACING_BIT : 0u);
}
#ifdef ABUF_TRIANGLES
// Index of this fragment's triangle in the per-frame table
// (abuffer_triangles.comp): the draw's first entry + the primitive number
// within the draw. Without a geometry shader gl_PrimitiveID counts the
// primitives of the draw call, and visible.vert's glDrawArrays(GL_TRIANGLES,
// 0, index_count) makes primitive i the mesh's triangle i (GLSL 4.50
// §7.1.5; checked on llvmpipe by test_subpixel_triangles.cpp: every
// fragment lies on its referenced triangle).
uniform uint u_tri_base;
uint abuf_fragment_triangle() { return u_tri_base + uint(gl_PrimitiveID); }
#else
uint abuf_fragment_triangle() { return 0u; }
#endif
#endif
