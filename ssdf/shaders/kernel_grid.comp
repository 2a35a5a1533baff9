// kernel_grid.comp — the hashed-cell variant of the grid kernel's query
// (KernelParams::grid_cell_fraction > 0, and GRID_NAIVE; the default is the
// octree, kernel_grid_tree.comp) (docs/architecture.md §4, beyond the paper):
// exact with respect to the A-buffer, i.e. the same (distance, id) as
// exact-image, bit for bit (shared frag_point/point_distance/consider).
//
// Default: visit the cells around p's cell nearest-first by walking a table
// of cell offsets sorted by their lower bound (grid_order, built on the CPU:
// the least distance from any point of p's cell to any point of the offset
// cell). The search stops at the first offset whose bound exceeds the best
// distance so far (which starts at D); the table holds only offsets whose
// bound is within D, so a pixel with nothing near visits the ball's cells,
// not the cube's. A cell is then skipped, before any memory is read, if its
// box is farther than the best; then if its bucket is empty, or its id
// summary proves it holds nothing but p's own object (min id == max id == A)
// or nothing of the environment set (hash mask).
// GRID_NAIVE: 27 cells of edge D around p, every fragment read — the
// baseline the summary and the early exit are measured against.
// Sources: common.glsl, kernel_common.glsl, kernel_grid_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

uniform uint u_env_mask;  // OR of id_bit() over the environment set (all ones if none)

// Entries [i, min(i + 8, end)) of a bucket (unrolled: see kernel_common.glsl).
#define KG_SCAN1(K)                                                  \
  if (i + (K) < end) {                                                \
    vec4 e = load_entry(i + (K));                                     \
    uint id = floatBitsToUint(e.w);                                   \
    if (id != v.id && in_env(id)) consider(b, point_distance(v.p, e.xyz), id, e.xyz); \
  }
void scan_entries(uint i, uint end, Visible v, inout Best b) {
  KG_SCAN1(0u) KG_SCAN1(1u) KG_SCAN1(2u) KG_SCAN1(3u) KG_SCAN1(4u) KG_SCAN1(5u) KG_SCAN1(6u) KG_SCAN1(7u)
}

#ifndef GRID_NAIVE
// Offsets (dx, dy, dz, floatBitsToInt(lower bound in metres)), ascending
// bound (kernels.cpp, grid_order_table).
layout(std430, binding = SSBO_GRID_ORDER) readonly buffer GridOrder { ivec4 grid_order[]; };
uniform uint u_order_count;
// Slack on every "too far" test: cells are assigned by floor(P / cell) and
// tested against boxes [c, c + 1] * cell, both rounded; visiting a few more
// cells never changes the result, skipping one could.
float box_distance(ivec3 c, vec3 p) {
  vec3 lo = vec3(c) * u_cell, hi = lo + u_cell;
  vec3 d = max(max(lo - p, p - hi), vec3(0.0));
  return length(d);
}
#endif

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  uvec3 st;
  if (!resume_state(o, st)) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_start(o);
  ivec3 c0 = cell_of(v.p);
#ifdef GRID_NAIVE
  uint count = 27u;
#else
  float slack = 1e-3 * u_cell + 1e-6 * length(v.p);
  uint count = u_order_count;
#endif
  // One flat loop; state: offset index c, entry cursor (0 = the cell is
  // not yet tested).
  uint c = st.x, cursor = st.y;
  uint it = 0u;
  while (c < count) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(c, cursor, 0u));
      return;
    }
#ifdef GRID_NAIVE
    ivec3 cell = c0 + ivec3(int(c % 3u), int((c / 3u) % 3u), int(c / 9u)) - 1;
    bool skip = false;
#else
    ivec4 ord = grid_order[c];
    // Every later offset is at least this far from p: done.
    if (cursor == 0u && intBitsToFloat(ord.w) - slack > b.d) break;
    ivec3 cell = c0 + ord.xyz;
    // The box test needs no memory: do it before the bucket is read.
    bool skip = cursor == 0u && box_distance(cell, v.p) - slack > b.d;
#endif
    uint bkt = 0u, base = 0u, i0 = 0u, i1 = 0u;
    if (!skip) {
      bkt = bucket_of(cell);
      base = bkt * kSlots;
      i0 = grid_offsets[base];
      i1 = grid_offsets[base + kSlots];
      skip = i0 == i1;
    }
#ifndef GRID_NAIVE
    if (cursor == 0u && !skip) {
      uvec4 m = grid_meta[bkt];
      skip = (m.x == v.id && m.y == v.id)      // only p's own object
             || (m.z & u_env_mask) == 0u;      // no environment object
    }
#endif
    if (!skip) {
      uint i = i0 + cursor, end = i1;
#ifndef GRID_NAIVE
      // Jump over the own object's slot when it holds nothing else.
      uint own = base + id_slot(v.id);
      uint os = grid_offsets[own], oe = grid_offsets[own + 1u];
      uvec4 sm = grid_slot[own];
      if (os < oe && sm.x == v.id && sm.y == v.id) {
        if (i >= os && i < oe) i = oe;
        else if (i < os) end = os;
      }
#endif
      uint cend = min(i + 8u, end);
      scan_entries(i, cend, v, b);
      cursor = cend - i0;
      skip = cend >= i1;
    }
    if (skip) {
      cursor = 0u;
      ++c;
    }
  }
  finish_pixel(o, b);
}
