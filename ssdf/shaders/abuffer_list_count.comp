// abuffer_list_count.comp — compaction step 1 (list and stencil modes): walk
// each pixel's list, write its length into the offsets buffer (scanned next).
// VERIFY (stencil mode): compare length and checksum with the exact count
// pass (abuffer_capture.frag CAPTURE_COUNT_HASH) and count the pixels that
// differ — stencil routing on a driver that cannot force full coverage
// mis-routes partially covered pixels (docs/architecture.md §8): reported, never silent.
// After abuffer_common.glsl with ABUF_POOL, ABUF_STATUS.
layout(local_size_x = 8, local_size_y = 8) in;

layout(r32ui, binding = IMAGE_HEADS) uniform readonly uimage2D u_heads;
layout(std430, binding = SSBO_COUNTS) writeonly buffer Counts { uint counts[]; };  // W*H + 1
#ifdef VERIFY
layout(std430, binding = SSBO_EXACT_COUNTS) readonly buffer Exact { uint exact[]; };  // (count, hash) per pixel
uniform uint u_cap;  // fragments per pixel the passes could hold; 0xffffffff = no cap was hit
#endif

void main() {
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(px, u_abuf_size))) return;
  uint p = abuf_pixel(px);
  if (p == 0u) counts[uint(u_abuf_size.x * u_abuf_size.y)] = 0u;
  uint node = imageLoad(u_heads, px).x;
  uint c = 0u, h = 0u;
  while (node != kEndOfList && c < u_pool_capacity) {
    AbufNode n = abuf_load_node(node);
    h += abuf_fragment_hash(floatBitsToUint(n.depth), n.id_flags);
    ++c;
    node = n.next;
  }
  counts[p] = c;
#ifdef VERIFY
  uint e = exact[2u * p], eh = exact[2u * p + 1u];
  uint expected = min(e, u_cap);
  if (e > u_cap) atomicAdd(abuf_status[ST_DROPPED], e - u_cap);
  bool bad = c != expected || (e <= u_cap && h != eh);
  if (bad) {
    atomicAdd(abuf_status[ST_MISROUTED], 1u);
    atomicAdd(abuf_status[ST_MISROUTED_FRAGS], c > expected ? c - expected : expected - c);
  }
#endif
}
