// kernel_grid_build.comp — binning passes of the grid (count -> prefix sum
// -> scatter -> summarise). GRID_COUNT and GRID_SCATTER run one invocation
// per buffer pixel over its fragments; GRID_META one per bucket.
// Sources: common.glsl, kernel_common.glsl, kernel_grid_common.glsl, this file.
#if defined(GRID_META)
layout(local_size_x = 256) in;
uniform uint u_buckets;
void main() {
  uint bkt = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 256u;
  if (bkt >= u_buckets) return;
  uint i0 = grid_offsets[bkt], i1 = grid_offsets[bkt + 1u];
  uint lo = 0xffffffffu, hi = 0u, mask = 0u;
  for (uint i = i0; i < i1; ++i) {
    uint id = floatBitsToUint(load_entry(i).w);
    lo = min(lo, id);
    hi = max(hi, id);
    mask |= id_bit(id);
  }
  grid_meta[bkt].xyz = uvec3(lo, hi, mask);
}
#else
layout(local_size_x = 8, local_size_y = 8) in;
void main() {
  ivec2 q = ivec2(gl_GlobalInvocationID.xy);
  if (!inside_buffer(q)) return;
  uint i0 = frag_offsets[pixel_index(q)];
  uint i1 = frag_offsets[pixel_index(q) + 1u];
  for (uint i = i0; i < i1; ++i) {
    Fragment f = load_fragment(i);
    if (!(f.depth < kInf)) continue;  // only finite fragments can be near anything
    vec3 P = frag_point(vec2(q), f.depth);
    uint bkt = bucket_of(cell_of(P));
#if defined(GRID_COUNT)
    atomicAdd(grid_offsets[bkt], 1u);
#else
    uint at = grid_offsets[bkt] + atomicAdd(grid_meta[bkt].w, 1u);
    store_entry(at, vec4(P, uintBitsToFloat(f.id_flags & kObjectIdMask)));
#endif
  }
}
#endif
