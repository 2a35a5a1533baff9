// abuffer_stencil_gather.comp — after each stencil-routed pass (Myers &
// Bavoil 2007): copy the samples that received a fragment (id_flags != 0; the
// attachment is cleared to 0 before the pass and object ids are >= 1) into
// the per-pixel staging lists (the node pool of the list mode), so the final
// compaction is shared with the linked-list mode. One global atomic per work
// group: a shared-memory counter hands out the group's offsets.
// After abuffer_common.glsl with ABUF_POOL, ABUF_STATUS.
layout(local_size_x = 8, local_size_y = 8) in;

// RG32UI (depth bits, id_flags), K samples; RGBA32UI (+ triangle) with ABUF_TRIANGLES.
layout(binding = UNIT_STENCIL_SAMPLES) uniform usampler2DMS u_samples;
uniform int u_sample_count;  // K
layout(r32ui, binding = IMAGE_HEADS) uniform uimage2D u_heads;

shared uint s_total;
shared uint s_base;

void main() {
  if (gl_LocalInvocationIndex == 0u) s_total = 0u;
  barrier();
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  bool inside = all(lessThan(px, u_abuf_size));
  uvec4 f[8];
  uint c = 0u;
  if (inside) {
    for (int s = 0; s < u_sample_count; ++s) {
      uvec4 v = texelFetch(u_samples, px, s);
      if (v.y != 0u) f[c++] = v;
    }
  }
  uint local_offset = atomicAdd(s_total, c);
  barrier();
  if (gl_LocalInvocationIndex == 0u) s_base = atomicAdd(abuf_status[ST_NODE_COUNTER], s_total);
  barrier();
  if (!inside || c == 0u) return;
  uint base = s_base + local_offset;
  if (base + c > u_pool_capacity) {  // the host sizes the pool first: must not happen
    atomicAdd(abuf_status[ST_OVERFLOW], c);
    return;
  }
  uint head = imageLoad(u_heads, px).x;
  for (uint j = 0u; j < c; ++j) {
    abuf_store_node(base + j, abuf_node(uintBitsToFloat(f[j].x), f[j].y, head, f[j].z));
    head = base + j;
  }
  imageStore(u_heads, px, uvec4(head));
}
