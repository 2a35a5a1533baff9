// kernel_grid_build.comp — GRID_POINTS: every fragment's view-space point
// and id at its own index (the octree's input, kernels.cpp build_tree; id 0
// marks a fragment at infinite depth). Otherwise the binning passes of the
// hashed grid (count -> prefix sum -> scatter). One invocation per buffer
// pixel over its fragments (at most a few hundred: far below llvmpipe's
// loop cap). The scatter pass also folds
// each fragment's id into its bucket's summary with atomics (min id, max id,
// id-hash mask): a per-bucket loop over the entries could run past the cap
// on a dense cell. Sources: common.glsl, kernel_common.glsl,
// kernel_grid_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;
void main() {
  ivec2 q = ivec2(gl_GlobalInvocationID.xy);
  if (!inside_buffer(q)) return;
  uint i0 = frag_offset(pixel_index(q));
  uint i1 = frag_offset(pixel_index(q) + 1u);
  for (uint i = i0; i < i1; ++i) {
    Fragment f = load_fragment(i);
#if defined(GRID_POINTS)
    store_entry(i, f.depth < kInf ? vec4(frag_point(vec2(q), f.depth), uintBitsToFloat(f.id_flags & kObjectIdMask))
                                  : vec4(0.0));
    continue;
#endif
    if (!(f.depth < kInf)) continue;  // only finite fragments can be near anything
    vec3 P = frag_point(vec2(q), f.depth);
    uint bkt = bucket_of(cell_of(P));
    uint id = f.id_flags & kObjectIdMask;
    uint slot = bkt * kSlots + id_slot(id);
#if defined(GRID_COUNT)
    atomicAdd(grid_offsets[slot], 1u);
#else
    uint at = grid_offsets[slot] + atomicAdd(grid_slot[slot].z, 1u);
    store_entry(at, vec4(P, uintBitsToFloat(id)));
    atomicMin(grid_slot[slot].x, id);
    atomicMax(grid_slot[slot].y, id);
    atomicMin(grid_meta[bkt].x, id);
    atomicMax(grid_meta[bkt].y, id);
    atomicOr(grid_meta[bkt].z, id_bit(id));
#endif
  }
}
