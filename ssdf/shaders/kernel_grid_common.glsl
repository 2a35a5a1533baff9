// kernel_grid_common.glsl — the hashed view-space grid of the `grid` kernel
// (docs/architecture.md §4; counting-sort binning after Green 2010 / Hoetzlein 2014).
// Listed after common.glsl and kernel_common.glsl.
//
// Cells are cubes of edge u_cell in view space, cell c = floor(P / u_cell).
// A cell hashes to one of M = u_hash_mask + 1 buckets; colliding cells share
// a bucket (costs time, never exactness: every entry is a real fragment).
// Inside a bucket the entries are sorted by an id slot (kSlots per bucket,
// the counting sort's key is bucket * kSlots + slot), so a query skips the
// slot of its own object without reading it when that slot holds nothing
// else: most fragments near p are p's own surface (docs/architecture.md §4, density).
// (C++ twins: ssdf::GridSlot, GridMeta, GridEntry in shader_interface.hpp.)
//   SSBO_GRID_SLOTS   grid_slot[M * kSlots]: (min id, max id, scatter cursor, -)
//   SSBO_GRID_OFFSETS grid_offsets[M * kSlots + 1]: counts, then (after the
//            scan) exclusive offsets: slot k holds [offsets[k], offsets[k + 1]),
//            bucket b holds [offsets[b * kSlots], offsets[(b + 1) * kSlots])
//   SSBO_GRID_META    grid_meta[M]: (min id, max id, id-hash mask, -) of the bucket
//   SSBO_GRID_ENTRIES0 .. + 3: entries vec4(P.xyz, uintBitsToFloat(id)), split
//            over up to four bindings like the fragment pool (u_entry_shift)

const uint kSlots = GRID_SLOTS;  // ssdf::kGridSlots (measured in kernel_grid.cpp)
layout(std430, binding = SSBO_GRID_SLOTS) buffer GridSlots { uvec4 grid_slot[]; };
layout(std430, binding = SSBO_GRID_OFFSETS) buffer GridOffsets { uint grid_offsets[]; };
layout(std430, binding = SSBO_GRID_META) buffer GridMeta { uvec4 grid_meta[]; };
layout(std430, binding = SSBO_GRID_ENTRIES0) buffer GridEntries0 { vec4 entries0[]; };
layout(std430, binding = SSBO_GRID_ENTRIES0 + 1) buffer GridEntries1 { vec4 entries1[]; };
layout(std430, binding = SSBO_GRID_ENTRIES0 + 2) buffer GridEntries2 { vec4 entries2[]; };
layout(std430, binding = SSBO_GRID_ENTRIES0 + 3) buffer GridEntries3 { vec4 entries3[]; };

uniform float u_cell;       // cell edge, metres
uniform uint u_hash_mask;   // buckets - 1 (power of two)
uniform uint u_entry_shift; // log2 entries per binding

vec4 load_entry(uint i) {
  uint b = i >> u_entry_shift;
  uint k = i & ((1u << u_entry_shift) - 1u);
  if (b == 0u) return entries0[k];
  if (b == 1u) return entries1[k];
  if (b == 2u) return entries2[k];
  return entries3[k];
}
void store_entry(uint i, vec4 e) {
  uint b = i >> u_entry_shift;
  uint k = i & ((1u << u_entry_shift) - 1u);
  if (b == 0u) entries0[k] = e;
  else if (b == 1u) entries1[k] = e;
  else if (b == 2u) entries2[k] = e;
  else entries3[k] = e;
}

ivec3 cell_of(vec3 p) { return ivec3(floor(p / u_cell)); }

uint bucket_of(ivec3 c) {
  // Large odd multipliers, then a murmur3 finaliser so that nearby cells
  // spread over the table (Teschner et al. 2003 use plain xor of primes).
  uint h = uint(c.x) * 0x8da6b343u + uint(c.y) * 0xd8163841u + uint(c.z) * 0xcb1ab31fu;
  h ^= h >> 16u;
  h *= 0x85ebca6bu;
  h ^= h >> 13u;
  h *= 0xc2b2ae35u;
  h ^= h >> 16u;
  return h & u_hash_mask;
}

// 32-bit summary of the ids a bucket holds: one bit per id hash.
uint id_bit(uint id) { return 1u << (pcg_hash(id) & 31u); }
// The id slot inside a bucket (other bits of the same hash).
uint id_slot(uint id) { return (pcg_hash(id) >> 8u) & (kSlots - 1u); }
