// kernel_grid_tree.comp — the grid kernel's default query (DESIGN §4, beyond
// the paper): a sparse octree over the fragments' view-space points, each
// node with its tight box and the ids below it, searched nearest-first with
// the own-object and box pruning. Exact with respect to the A-buffer: the
// same (distance, id) as exact-image bit for bit — the points are the ones
// frag_point() wrote (kernel_grid_build.comp, GRID_POINTS), distances and
// ties go through the shared point_distance()/consider().
//
// Why a tree and not only the hashed cells (kernel_grid.comp): measured by a
// CPU replay on the 400^2 factory buffer (0.5 M fragments, D = 1 m, r(x) ~ 94
// px): with cells of D/4 a pixel still reads ~2.4 k fragments and tests ~300
// cells (most fragments near p lie on surfaces a cell cannot separate), while
// the octree with leaves of <= 8 points reads ~90 and takes ~60 steps.
//
// Nodes (SSBO 14, built on the CPU: kernels.cpp, build_tree), 48 bytes:
//   lo.xyz, hi.xyz   tight box of the points below
//   lo.w             parent index (uint bits; the root's is its own, 0)
//   hi.w             first child (internal) or first entry (leaf), uint bits
//   info             (child or entry count | kLeaf, min id, max id, id_bit mask)
// Children of a node are contiguous. Entries (SSBOs 10..13, load_entry) are
// sorted so that every leaf's points are contiguous.
//
// Stackless traversal (the state must fit the resume image, kernel_common.glsl):
// at an internal node the next child is the one with the smallest
// (box distance, index) after the child we came back from, among those whose
// box is within the best distance and that hold some other (environment)
// object; none left -> back to the parent. Going back re-reads the siblings
// (8 at most, one step), so the state is just (node, child we came from,
// entry cursor). Children skipped earlier stay skipped: the best distance
// only shrinks.
// Sources: common.glsl, kernel_common.glsl, kernel_grid_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

uniform uint u_env_mask;  // OR of id_bit() over the environment set (all ones if none)

struct Node {
  vec4 lo;
  vec4 hi;
  uvec4 info;
};
layout(std430, binding = 14) readonly buffer GridNodes { Node nodes[]; };
const uint kLeaf = 0x80000000u;

// Entries [i, min(i + 8, end)) of a leaf (unrolled: see kernel_common.glsl).
#define KT_SCAN1(K)                                                  \
  if (i + (K) < end) {                                                \
    vec4 e = load_entry(i + (K));                                     \
    uint id = floatBitsToUint(e.w);                                   \
    if (id != v.id && in_env(id)) consider(b, point_distance(v.p, e.xyz), id, e.xyz); \
  }
void scan_entries(uint i, uint end, Visible v, inout Best b) {
  KT_SCAN1(0u) KT_SCAN1(1u) KT_SCAN1(2u) KT_SCAN1(3u) KT_SCAN1(4u) KT_SCAN1(5u) KT_SCAN1(6u) KT_SCAN1(7u)
}

float node_distance(Node n, vec3 p) {
  vec3 d = max(max(n.lo.xyz - p, p - n.hi.xyz), vec3(0.0));
  return length(d);
}
// Could the node hold a fragment that counts for p?
bool node_useful(Node n, uint own) {
  return !(n.info.y == own && n.info.z == own) && (n.info.w & u_env_mask) != 0u;
}

// Child K of the current node: its distance, and whether it may be entered.
#define KT_CHILD(K)                                                        \
  if (uint(K) < cnt) {                                                     \
    Node c = nodes[first + uint(K)];                                           \
    ds##K = node_distance(c, v.p);                                         \
    ok##K = ds##K - slack <= b.d && node_useful(c, v.id);                  \
    if (have_last && uint(K) == li) dl = ds##K;                            \
  }
// The smallest (distance, index) after the last child (ties: lower index).
#define KT_PICK(K)                                                                          \
  if (uint(K) < cnt && ok##K && (!have_last || ds##K > dl || (ds##K == dl && uint(K) > li)) && \
      ds##K < pd) {                                                                          \
    pd = ds##K;                                                                              \
    pick = uint(K);                                                                          \
  }

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  uvec3 st;
  if (!resume_state(o, st)) return;
  Visible v;
  if (!begin_pixel(o, v)) return;
  Best b = best_start(o);
  // Slack on every "too far" test: boxes and distances are both rounded;
  // entering a few more nodes never changes the result, skipping one could.
  float slack = 1e-5 * (length(v.p) + u_radius);
  // State: node, child index + 1 we came back from (0 = none; absolute node
  // index), entry cursor inside a leaf.
  uint n = st.x, from = st.y, cursor = st.z;
  uint it = 0u;
  while (true) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(n, from, cursor));
      return;
    }
    Node nd = nodes[n];
    uint cnt = nd.info.x & ~kLeaf;
    uint first = floatBitsToUint(nd.hi.w);
    if ((nd.info.x & kLeaf) != 0u) {
      uint i = first + cursor, end = first + cnt;
      uint cend = min(i + 8u, end);
      scan_entries(i, cend, v, b);
      if (cend < end) {
        cursor = cend - first;
        continue;
      }
      cursor = 0u;
    } else {
      bool have_last = from != 0u;
      uint li = have_last ? from - 1u - first : 0u;
      float dl = 0.0, pd = kInf;
      float ds0 = 0.0, ds1 = 0.0, ds2 = 0.0, ds3 = 0.0, ds4 = 0.0, ds5 = 0.0, ds6 = 0.0, ds7 = 0.0;
      bool ok0 = false, ok1 = false, ok2 = false, ok3 = false, ok4 = false, ok5 = false, ok6 = false, ok7 = false;
      KT_CHILD(0) KT_CHILD(1) KT_CHILD(2) KT_CHILD(3) KT_CHILD(4) KT_CHILD(5) KT_CHILD(6) KT_CHILD(7)
      uint pick = 8u;
      KT_PICK(0) KT_PICK(1) KT_PICK(2) KT_PICK(3) KT_PICK(4) KT_PICK(5) KT_PICK(6) KT_PICK(7)
      if (pick < 8u) {
        n = first + pick;
        from = 0u;
        continue;
      }
    }
    // Done with this node: back to the parent (the root ends the search).
    if (n == 0u) break;
    from = n + 1u;
    n = floatBitsToUint(nd.lo.w);
  }
  finish_pixel(o, b);
}
