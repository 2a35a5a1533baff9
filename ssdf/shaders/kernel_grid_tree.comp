// kernel_grid_tree.comp — the grid kernel's default query (docs/architecture.md §4, beyond
// the paper): a sparse octree over the fragments' view-space points, each
// node with its tight box and whether it holds one object only, searched
// nearest-first with the own-object and box pruning. Exact with respect to
// the A-buffer: the same (distance, id) as exact-image bit for bit — the
// points are the ones frag_point() wrote (kernel_grid_build.comp,
// GRID_POINTS), distances and ties go through the shared
// point_distance()/consider().
//
// Why a tree and not only the hashed cells (kernel_grid.comp): measured by a
// CPU replay on the 400^2 factory buffer (0.5 M fragments, D = 1 m, r(x) ~ 94
// px): with cells of D/4 a pixel still reads ~2.4 k fragments and tests ~300
// cells (most fragments near p lie on surfaces a cell cannot separate), while
// the octree reads ~90 and takes ~60 steps.
//
// The tree is one RGBA32UI texture buffer (UNIT_OCTREE, built on the CPU:
// kernels.cpp, build_octree / pack_tree), read with texel fetches — on
// llvmpipe a fetch is a vector gather while an SSBO load with per-lane
// addresses is a loop over the lanes (common.glsl) — in three regions:
//   records [0, 2 N)      node c: texel 2c = (lo.xyz, first), 2c + 1 =
//                         (hi.xyz, meta): the node's tight box, its first
//                         child (internal) or entry (leaf)
//   links [2 N, 3 N)      node n: (parent, first, meta, 0) — what the search
//                         needs at a node it did not reach from its parent
//   entries [3 N, ...)    (P.xyz, id) of every point, leaves contiguous
// meta = count (bits 0..7: children <= 8, entries <= 16) | kLeaf (bit 8) |
// sole id << OCTREE_SOLE_ID_SHIFT (the node's only object, 0 = several or an
// id >= 2^23). C++ twins: ssdf::OctreeRecord, OctreeLink (shader_interface.hpp).
// Children of a node are contiguous. With an environment set only its
// objects' points are in the tree, so every entry counts as environment.
//
// Every step reads 16 texels at one base: a leaf's entries or an internal
// node's 8 child records (2 texels each). llvmpipe runs both sides of a
// branch that its SIMD lanes disagree on, so one fetch serving both halves
// the texels read per step (it used to be 8 entries + 8 children x 3).
//
// Stackless traversal (the state must fit the resume image,
// kernel_common.glsl): at an internal node the next child is the one with
// the smallest (box distance, index) after the child we came back from,
// among those whose box is within the best distance and that hold some
// other object; none left -> back to the parent. Going back re-reads the
// siblings (one step), so the state is just (node, child we came from).
// Children skipped earlier stay skipped: the best distance only shrinks.
// The children of the node last descended from stay in registers, so a
// node finishing under it takes the next sibling in the same step (52 -> 41
// steps per pixel on the 400^2 factory view). A per-invocation stack was
// tried (local array, shared memory): slower on llvmpipe, whose dynamically
// indexed arrays cost more than the re-read (docs/driver-notes.md).
// Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;

layout(binding = UNIT_OCTREE) uniform usamplerBuffer u_tree;
uniform uint u_tree_links;    // 2 N
uniform uint u_tree_entries;  // 3 N

const uint kLeaf = OCTREE_META_LEAF;
uint meta_count(uint m) { return m & 0xffu; }
bool meta_leaf(uint m) { return (m & kLeaf) != 0u; }
uint meta_sole(uint m) { return m >> OCTREE_SOLE_ID_SHIFT; }

// Squared distances steer the search (no square root per entry or box):
// they order and prune exactly as the distances would, and the entries that
// may decide the result go through point_distance()/consider() as in
// exact-image, which alone fixes (distance, id, point).
float box_distance2(uvec4 lo, uvec4 hi, vec3 p) {
  vec3 d = max(max(uintBitsToFloat(lo.xyz) - p, p - uintBitsToFloat(hi.xyz)), vec3(0.0));
  return dot(d, d);
}
// Squared reach of the search: the best distance plus the slack.
float reach2(Best b, float slack) {
  float r = b.d + slack;
  return r * r;
}
// Relative margin on squared distances for "might equal the minimum": two
// distances that round to the same float have squares within ~2^-23 of each
// other, and the squares here are rounded differently from
// point_distance()'s; 2^-20 covers both.
const float kTieMargin = 1.0 + 1.0 / 1048576.0;

// Entry K of a leaf (16 at most, all in this step's texels): its squared
// distance if it counts (another object), else +inf.
#define KT_ENTRY(K)                                                \
  float e##K = kInf;                                               \
  if (uint(K) < cnt && t##K.w != v.id) {                           \
    vec3 dd = uintBitsToFloat(t##K.xyz) - v.p;                     \
    e##K = dot(dd, dd);                                            \
  }
#define KT_MIN2(A, B) min(e##A, e##B)
// Bit K set if entry K might be at the leaf's minimum distance.
#define KT_ARG(K) (e##K <= tie2 ? (1u << uint(K)) : 0u)
// Child K of an internal node (texels 2K, 2K + 1): its squared box
// distance, and as a candidate (within reach, holds some other object) that
// value, else +inf.
#define KT_CHILD(K, A, B)                                                  \
  if (uint(K) < cnt) {                                                     \
    float d = box_distance2(t##A, t##B, v.p);                              \
    if (have_last && uint(K) == li) dl = d;                                \
    nd##K = (d <= r2 && meta_sole(t##B.w) != v.id) ? d : kInf;             \
  }
// The smallest (squared distance, index) after the last child (ties: lower
// index) among candidates X##K still within reach.
#define KT_PICK(X, K)                                                                               \
  if (X##K < pd && X##K <= r2 && (!have_last || X##K > dl || (X##K == dl && uint(K) > li))) { \
    pd = X##K;                                                                                      \
    pick = uint(K);                                                                                 \
  }
#define KT_PICK_ALL(X) \
  KT_PICK(X, 0) KT_PICK(X, 1) KT_PICK(X, 2) KT_PICK(X, 3) KT_PICK(X, 4) KT_PICK(X, 5) KT_PICK(X, 6) KT_PICK(X, 7)
// Cache of the children of the node last descended from.
#define KT_COMMIT(K, A, B) \
  cd##K = nd##K;           \
  cf##K = t##A.w;          \
  cm##K = t##B.w;
#define KT_FROM_CACHE(K)  \
  if (pick == uint(K)) {  \
    first = cf##K;        \
    meta = cm##K;         \
  }
#define KT_LAST(K) \
  if (li == uint(K)) dl = cd##K;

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
  // index); the node's parent, first and meta come from its link.
  uint n = st.x, from = st.y;
  uvec4 link = texelFetch(u_tree, int(u_tree_links + n));
  uint parent = link.x, first = link.y, meta = link.z;
  // The children of the node the search last descended from (cache_node,
  // ~0 = none): candidate distance (+inf = none), first, meta. A node that
  // finishes under that parent takes its next sibling from here in the same
  // step, instead of spending a step re-reading the siblings.
  uint cache_node = 0xffffffffu, cache_first = 0u, cache_parent = 0u;
  float cd0 = kInf, cd1 = kInf, cd2 = kInf, cd3 = kInf, cd4 = kInf, cd5 = kInf, cd6 = kInf, cd7 = kInf;
  uint cf0 = 0u, cf1 = 0u, cf2 = 0u, cf3 = 0u, cf4 = 0u, cf5 = 0u, cf6 = 0u, cf7 = 0u;
  uint cm0 = 0u, cm1 = 0u, cm2 = 0u, cm3 = 0u, cm4 = 0u, cm5 = 0u, cm6 = 0u, cm7 = 0u;
  uint pending = 0u;  // entries of the current leaf still to consider (bit mask)
  uint it = 0u;
  while (true) {
    if (it++ >= u_budget) {
      suspend_pixel(o, b, uvec3(n, from, 0u));
      return;
    }
    uint cnt = meta_count(meta);
    bool leaf = meta_leaf(meta);
    int base = int(leaf ? u_tree_entries + first : 2u * first);
    uvec4 t0 = texelFetch(u_tree, base), t1 = texelFetch(u_tree, base + 1), t2 = texelFetch(u_tree, base + 2),
          t3 = texelFetch(u_tree, base + 3), t4 = texelFetch(u_tree, base + 4), t5 = texelFetch(u_tree, base + 5),
          t6 = texelFetch(u_tree, base + 6), t7 = texelFetch(u_tree, base + 7), t8 = texelFetch(u_tree, base + 8),
          t9 = texelFetch(u_tree, base + 9), t10 = texelFetch(u_tree, base + 10),
          t11 = texelFetch(u_tree, base + 11), t12 = texelFetch(u_tree, base + 12),
          t13 = texelFetch(u_tree, base + 13), t14 = texelFetch(u_tree, base + 14),
          t15 = texelFetch(u_tree, base + 15);
    if (leaf) {
      KT_ENTRY(0) KT_ENTRY(1) KT_ENTRY(2) KT_ENTRY(3) KT_ENTRY(4) KT_ENTRY(5) KT_ENTRY(6) KT_ENTRY(7)
      KT_ENTRY(8) KT_ENTRY(9) KT_ENTRY(10) KT_ENTRY(11) KT_ENTRY(12) KT_ENTRY(13) KT_ENTRY(14) KT_ENTRY(15)
      float m = min(min(min(KT_MIN2(0, 1), KT_MIN2(2, 3)), min(KT_MIN2(4, 5), KT_MIN2(6, 7))),
                    min(min(KT_MIN2(8, 9), KT_MIN2(10, 11)), min(KT_MIN2(12, 13), KT_MIN2(14, 15))));
      float tie2 = m * kTieMargin;
      uint at = KT_ARG(0) | KT_ARG(1) | KT_ARG(2) | KT_ARG(3) | KT_ARG(4) | KT_ARG(5) | KT_ARG(6) | KT_ARG(7) |
                KT_ARG(8) | KT_ARG(9) | KT_ARG(10) | KT_ARG(11) | KT_ARG(12) | KT_ARG(13) | KT_ARG(14) | KT_ARG(15);
      // Only entries at the leaf's minimum m can change the best; usually
      // one. Several (ties on the distance) go through the total order one
      // per step, the leaf staying current: a loop or an if around 16
      // consider() calls would cost every step (llvmpipe runs an if's body
      // for the whole SIMD batch, and a loop costs ~25 % here, measured).
      if (pending == 0u && m <= b.d * b.d * kTieMargin) pending = at;
      if (pending != 0u) {
        uvec4 w = texelFetch(u_tree, base + findLSB(pending));
        pending &= pending - 1u;
        vec3 P = uintBitsToFloat(w.xyz);
        consider(b, point_distance(v.p, P), w.w, P);
        if (pending != 0u) continue;
      }
    } else {
      bool have_last = from != 0u;
      uint li = have_last ? from - 1u - first : 0u;
      float dl = 0.0, pd = kInf, r2 = reach2(b, slack);
      float nd0 = kInf, nd1 = kInf, nd2 = kInf, nd3 = kInf, nd4 = kInf, nd5 = kInf, nd6 = kInf, nd7 = kInf;
      KT_CHILD(0, 0, 1) KT_CHILD(1, 2, 3) KT_CHILD(2, 4, 5) KT_CHILD(3, 6, 7)
      KT_CHILD(4, 8, 9) KT_CHILD(5, 10, 11) KT_CHILD(6, 12, 13) KT_CHILD(7, 14, 15)
      uint pick = 8u;
      KT_PICK_ALL(nd)
      if (pick < 8u) {
        KT_COMMIT(0, 0, 1) KT_COMMIT(1, 2, 3) KT_COMMIT(2, 4, 5) KT_COMMIT(3, 6, 7)
        KT_COMMIT(4, 8, 9) KT_COMMIT(5, 10, 11) KT_COMMIT(6, 12, 13) KT_COMMIT(7, 14, 15)
        cache_node = n;
        cache_first = first;
        cache_parent = parent;
        parent = n;
        n = first + pick;
        KT_FROM_CACHE(0) KT_FROM_CACHE(1) KT_FROM_CACHE(2) KT_FROM_CACHE(3)
        KT_FROM_CACHE(4) KT_FROM_CACHE(5) KT_FROM_CACHE(6) KT_FROM_CACHE(7)
        from = 0u;
        continue;
      }
    }
    // Done with node n (the root ends the search).
    if (n == 0u) break;
    if (parent == cache_node) {
      // Its next sibling from the cache, in this step.
      bool have_last = true;
      uint li = n - cache_first;
      float dl = 0.0, pd = kInf, r2 = reach2(b, slack);
      KT_LAST(0) KT_LAST(1) KT_LAST(2) KT_LAST(3) KT_LAST(4) KT_LAST(5) KT_LAST(6) KT_LAST(7)
      uint pick = 8u;
      KT_PICK_ALL(cd)
      if (pick < 8u) {
        n = cache_first + pick;
        KT_FROM_CACHE(0) KT_FROM_CACHE(1) KT_FROM_CACHE(2) KT_FROM_CACHE(3)
        KT_FROM_CACHE(4) KT_FROM_CACHE(5) KT_FROM_CACHE(6) KT_FROM_CACHE(7)
        from = 0u;
        continue;
      }
      // The parent is done too: on to its parent.
      if (parent == 0u) break;
      n = parent;
      parent = cache_parent;
      cache_node = 0xffffffffu;
    }
    // Back to the parent, which re-reads its children to choose the next.
    from = n + 1u;
    n = parent;
    link = texelFetch(u_tree, int(u_tree_links + n));
    parent = link.x;
    first = link.y;
    meta = link.z;
  }
  finish_pixel(o, b);
}
