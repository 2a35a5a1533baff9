// abuffer_list_copy.comp — compaction step 3 (list and stencil modes): walk
// each pixel's list again and write it contiguously at offsets[p] into the
// FragmentBuffer layout (ssdf/fragment_buffer.hpp).
// After abuffer_common.glsl with ABUF_POOL, ABUF_WRITE_FRAGMENTS (+ ABUF_TRIANGLES:
// the triangle refs ride along, at SSBO_COPY_REFS0).
layout(local_size_x = 8, local_size_y = 8) in;

layout(r32ui, binding = IMAGE_HEADS) uniform readonly uimage2D u_heads;
layout(std430, binding = SSBO_FRAGMENT_OFFSETS) readonly buffer Offsets { uint offsets[]; };

void main() {
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(px, u_abuf_size))) return;
  uint p = abuf_pixel(px);
  uint o = offsets[p], end = offsets[p + 1u];
  uint node = imageLoad(u_heads, px).x;
  while (node != kEndOfList && o < end) {
    AbufNode n = abuf_load_node(node);
#ifdef ABUF_TRIANGLES
    abuf_store_ref(o, n.tri);
#endif
    abuf_store_fragment(o++, uvec2(floatBitsToUint(n.depth), n.id_flags));
    node = n.next;
  }
}
