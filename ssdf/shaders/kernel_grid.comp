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

void scan_bucket(uint bkt, Visible v, inout Best b) {
  uint i0 = grid_offsets[bkt], i1 = grid_offsets[bkt + 1u];
  for (uint i = i0; i < i1; ++i) {
    vec4 e = load_entry(i);
    uint id = floatBitsToUint(e.w);
    if (id == v.id || !in_env(id)) continue;
    consider(b, point_distance(v.p, e.xyz), id);
  }
}

#ifndef GRID_NAIVE
// Slack on every "too far" test: cells are assigned by floor(P / cell) and
// tested against boxes [c, c + 1] * cell, both rounded; visiting a few more
// cells never changes the result, skipping one could.
float box_distance(ivec3 c, vec3 p) {
  vec3 lo = vec3(c) * u_cell, hi = lo + u_cell;
  vec3 d = max(max(lo - p, p - hi), vec3(0.0));
  return length(d);
}

void visit(ivec3 c, Visible v, float slack, inout Best b) {
  if (box_distance(c, v.p) - slack > b.d) return;
  uint bkt = bucket_of(c);
  if (grid_offsets[bkt] == grid_offsets[bkt + 1u]) return;
  uvec4 m = grid_meta[bkt];
  if (m.x == v.id && m.y == v.id) return;      // only p's own object
  if ((m.z & u_env_mask) == 0u) return;        // no environment object
  scan_bucket(bkt, v, b);
}
#endif

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_init();
  ivec3 c0 = cell_of(v.p);
#ifdef GRID_NAIVE
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) scan_bucket(bucket_of(c0 + ivec3(dx, dy, dz)), v, b);
#else
  float slack = 1e-3 * u_cell + 1e-6 * length(v.p);
  int kmax = int(ceil(u_radius / u_cell)) + 1;
  visit(c0, v, slack, b);
  for (int k = 1; k <= kmax; ++k) {
    if (float(k - 1) * u_cell - slack > b.d) break;  // the whole shell is too far
    // Shell k: the faces z = +-k in full, then y = +-k rows, then x = +-k
    // columns of the rings in between — each cell once.
    for (int dz = -k; dz <= k; ++dz) {
      bool zface = (dz == -k || dz == k);
      for (int dy = -k; dy <= k; ++dy) {
        bool yface = (dy == -k || dy == k);
        if (zface || yface) {
          for (int dx = -k; dx <= k; ++dx) visit(c0 + ivec3(dx, dy, dz), v, slack, b);
        } else {
          visit(c0 + ivec3(-k, dy, dz), v, slack, b);
          visit(c0 + ivec3(k, dy, dz), v, slack, b);
        }
      }
    }
  }
#endif
  finish_pixel(o, b);
}
