// kernel_grid.comp — the grid kernel's query (DESIGN §4, beyond the paper):
// exact with respect to the A-buffer, i.e. the same (distance, id) as
// exact-image, bit for bit (shared frag_point/point_distance/consider).
//
// Default: visit cells in shells of growing Chebyshev radius k around p's
// cell. Every cell of shell k is at least (k - 1) * cell away from p, so the
// search stops once that exceeds the best distance so far (which starts at
// D); inside a shell a cell is skipped if its box is farther than the best,
// or if its bucket's id summary proves it holds nothing but p's own object
// (min id == max id == A) or nothing of the environment set (hash mask).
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

#ifdef GRID_NAIVE
uint shell_cells(int k) { return 27u; }
ivec3 shell_cell(int k, uint c) { return ivec3(int(c % 3u), int((c / 3u) % 3u), int(c / 9u)) - 1; }
#else
// Shell k = the cells at Chebyshev distance k from p's cell: the faces
// z = +-k in full, then the y = +-k rows between them, then the x = +-k
// columns in between — decoded from an index without a loop.
uint shell_cells(int k) {
  if (k == 0) return 1u;
  uint a = uint(2 * k + 1), c = uint(2 * k - 1);
  return a * a * a - c * c * c;
}
ivec3 shell_cell(int k, uint c) {
  if (k == 0) return ivec3(0);
  uint a = uint(2 * k + 1), m = uint(2 * k - 1);
  uint ga = 2u * a * a, gb = 2u * m * a;
  if (c < ga) {
    uint r = c % (a * a);
    return ivec3(int(r % a) - k, int(r / a) - k, c < a * a ? -k : k);
  }
  c -= ga;
  if (c < gb) {
    uint r = c % (m * a);
    return ivec3(int(r % a) - k, c < m * a ? -k : k, int(r / a) - (k - 1));
  }
  c -= gb;
  uint r = c % (m * m);
  return ivec3(c < m * m ? -k : k, int(r % m) - (k - 1), int(r / m) - (k - 1));
}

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
  const int kmax = 0;
#else
  float slack = 1e-3 * u_cell + 1e-6 * length(v.p);
  int kmax = int(ceil(u_radius / u_cell)) + 1;
#endif
  // One flat loop; state: shell k, cell index in the shell, entry cursor
  // (0 = the cell is not yet tested).
  int k = int(st.x);
  uint c = st.y, cursor = st.z;
  uint it = 0u;
  while (k <= kmax) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(uint(k), c, cursor));
      return;
    }
#ifndef GRID_NAIVE
    // Every cell of shell k is at least (k - 1) * cell from p.
    if (c == 0u && cursor == 0u && float(k - 1) * u_cell - slack > b.d) break;
#endif
    ivec3 cell = c0 + shell_cell(k, c);
    uint bkt = bucket_of(cell);
    uint base = bkt * kSlots;
    uint i0 = grid_offsets[base], i1 = grid_offsets[base + kSlots];
    bool skip = i0 == i1;
#ifndef GRID_NAIVE
    if (cursor == 0u && !skip) {
      uvec4 m = grid_meta[bkt];
      skip = (m.x == v.id && m.y == v.id)      // only p's own object
             || (m.z & u_env_mask) == 0u       // no environment object
             || box_distance(cell, v.p) - slack > b.d;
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
      if (++c == shell_cells(k)) {
        c = 0u;
        ++k;
      }
    }
  }
  finish_pixel(o, b);
}
