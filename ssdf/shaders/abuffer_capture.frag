// abuffer_capture.frag — the capture passes of ssdf::ABuffer, one define each
// (after abuffer_common.glsl, with ABUF_FRAGMENT_STAGE):
//   CAPTURE_COUNT       exact count per pixel: counts[p] += 1 (two-pass mode, pass 1)
//   CAPTURE_COUNT_HASH  counts[2p] += 1, counts[2p+1] += hash (stencil verification)
//   CAPTURE_FILL        two-pass mode, pass 2: cursor[p]++ -> fragments[...]
//   CAPTURE_LIST        linked lists (Yang et al. 2010): node = counter++, head exchange
//   CAPTURE_STENCIL     stencil routing (Myers & Bavoil 2007): the colour write
//                       lands in the one sample whose stencil equals 2
// No depth test, no culling: every rasterised fragment is captured.
// ABUF_TRIANGLES (ABufferOptions::triangle_refs): each fragment also carries
// its triangle's table index (abuf_fragment_triangle), in the fill pass's
// refs array, the list node, or the routed sample's third channel.

#if defined(CAPTURE_COUNT) || defined(CAPTURE_COUNT_HASH)
layout(std430, binding = SSBO_COUNTS) buffer Counts { uint counts[]; };
#endif

#ifdef CAPTURE_FILL
layout(std430, binding = SSBO_FRAGMENT_OFFSETS) readonly buffer FillOffsets { uint fill_offsets[]; };
layout(std430, binding = SSBO_FILL_CURSOR) buffer Cursor { uint cursor[]; };  // starts as a copy of offsets
#endif

#ifdef CAPTURE_LIST
layout(r32ui, binding = IMAGE_HEADS) uniform coherent uimage2D u_heads;
#endif

#ifdef CAPTURE_STENCIL
#ifdef ABUF_TRIANGLES
layout(location = 0) out uvec4 o_fragment;  // RGBA32UI: (depth bits, id_flags, triangle, 0)
#else
layout(location = 0) out uvec2 o_fragment;  // RG32UI: (depth bits, id_flags)
#endif
#endif

void main() {
  float depth = abuf_fragment_depth();
  uint id_flags = abuf_fragment_id_flags();
  ivec2 px = ivec2(gl_FragCoord.xy);
  uint p = abuf_pixel(px);
#if defined(CAPTURE_COUNT)
  atomicAdd(counts[p], 1u);
#elif defined(CAPTURE_COUNT_HASH)
  atomicAdd(counts[2u * p], 1u);
  atomicAdd(counts[2u * p + 1u], abuf_fragment_hash(floatBitsToUint(depth), id_flags));
#elif defined(CAPTURE_FILL)
  uint i = atomicAdd(cursor[p], 1u);
  if (i < fill_offsets[p + 1u]) {
    abuf_store_fragment(i, uvec2(floatBitsToUint(depth), id_flags));
#ifdef ABUF_TRIANGLES
    abuf_store_ref(i, abuf_fragment_triangle());
#endif
  } else atomicAdd(abuf_status[ST_OVERFLOW], 1u);
#elif defined(CAPTURE_LIST)
  uint node = atomicAdd(abuf_status[ST_NODE_COUNTER], 1u);
  // Past the pool: keep counting (the CPU reads the total, grows, re-draws).
  if (node < u_pool_capacity) {
    uint next = imageAtomicExchange(u_heads, px, node);
    abuf_store_node(node, abuf_node(depth, id_flags, next, abuf_fragment_triangle()));
  }
#elif defined(CAPTURE_STENCIL)
#ifdef ABUF_TRIANGLES
  o_fragment = uvec4(floatBitsToUint(depth), id_flags, abuf_fragment_triangle(), 0u);
#else
  o_fragment = uvec2(floatBitsToUint(depth), id_flags);
#endif
#endif
}
