// kernel_subpixel.comp — sub-pixel surface refinement of an exact-image or
// grid result (beyond the paper; KernelParams::subpixel, docs/eval/README.md
// "Sub-pixel refinement"). Runs after the kernel on the pixels with a finite
// distance. Sources: common.glsl, kernel_common.glsl, this file.
//
// Why: the A-buffer samples the other object B only at pixel centres, so
// d_img exceeds the true distance d by up to ½ fp √(1 + sec²θ) (the bound in
// docs/eval/README.md) — tens of percent where d is a few footprints. But
// every fragment lies exactly on its triangle's plane (abuffer_common.glsl
// abuf_fragment_depth: the pixel-centre ray meets the plane), so the
// fragments of one continuous sheet of B at neighbouring pixels are
// vertices of a fine triangle mesh inscribed in B. Around the winning
// fragment q (kept by the kernel in u_out_point) this pass rebuilds that
// mesh from the 3x3 pixels around q and takes
//   d_sub = min(d_img, min over the mesh triangles T of dist(p, T)).
//
// Upper bound (why d_sub >= d, the true distance): a triangle whose three
// vertices lie on one face of B lies in that face (the face is convex), so
// dist(p, T) >= d exactly. Across edges of B the triangle is a chord:
// where B is convex (locally, over the ≤ 2-pixel span of T) a chord lies
// inside B's convex hull, on the far side of the surface from any outside
// point p, so again dist(p, T) >= d — the same reason an inscribed polygon's
// perimeter is shorter than the circle. Only concave curvature within the
// span of one triangle lets a chord come nearer to p than the surface, by at
// most the chord's sagitta: for a concave radius R and a triangle edge of
// length L (≈ fp(z_q)·sec θ per pixel step), ≤ L²/(8R); for a concave
// crease of angle φ between faces, ≤ (L/2)·sin(φ/2). That is the "curvature
// allowance" of the tests and docs; a mesh face-on to the view (a plane)
// gives d_sub = d up to float rounding.
//
// Discontinuities (never bridge two layers or two objects). A neighbour
// fragment becomes a vertex only if it has the same object id AND the same
// front/back bit as q (a silhouette joins B's front and back layers: they
// are different sheets) and is the one nearest q's depth, with
//   (1) depth continuity: |z_n − z_q| ≤ k · fp(z_q) · |n| (k = u_slope_tol,
//       4: slopes up to atan 4 ≈ 76° from face-on; steeper sheets are left
//       unrefined, d_img stays);
//   (2) no kink with the opposite neighbour: for a plane 1/z is affine in
//       the pixel coordinates (z·(n·ray) = const and the ray is affine), so
//       2/z_q − 1/z_{−n} predicts z_n exactly; if both neighbours of an
//       opposite pair exist, both must match their prediction to within
//       u_kink_tol · fp(z_q) (0.5: curvature radii ≳ 2 fp sec³θ pass), else
//       both are dropped — a depth step (a second sheet of B, a gap) shows
//       up here even when it is smaller than (1) allows;
//   (3) every triangle edge between two neighbours passes (1) too.
// A step between two sheets is only invisible to (2) where q's sheet is a
// strip one pixel wide in that direction (no opposite neighbour); then (1)
// alone bounds the bridge. nearest_id is kept (the refined point is on B).
// Cost: the fragment lists of 9 pixels per refined pixel, independent of D.
//
// SUBPIXEL_TRIANGLES (KernelParams::subpixel_source = Triangles; an A-buffer
// captured with ABufferOptions::triangle_refs): instead of the fragment
// mesh, the exact distance to the TRUE triangles. Every fragment names the
// triangle it was rasterised from (FragmentBuffer::triangle_refs -> the
// per-frame view-space triangle table); this variant takes
//   d_tri = min(d_img, min over the fragments f of the winning object B in
//           the (2r+1)^2 pixels around q (r = u_tri_radius) of dist(p, T(f))).
// Why it is an upper bound with NO concave undershoot: each T(f) is a real
// triangle of B, a subset of B's surface, so dist(p, T(f)) >= dist(p, B) = d
// exactly (no chord, no sagitta, no continuity test needed: layers,
// silhouettes and depth steps do not matter — every candidate is real
// geometry; only float rounding of the view-space corners and of the
// Ericson closest-point arithmetic separates the two). And d_tri = d (to
// float rounding) as soon as the triangle holding the true closest point q*
// is among the T(f): it then yields q* itself — in particular at the edges
// and rims of B that lie up to a pixel beyond the last fragment centre,
// which no fragment mesh can reach (docs/eval/README.md). It misses only
// where q*'s triangle has no fragment in the neighbourhood (thinner than
// the pixel lattice there, or farther than r pixels from q, or q* out of
// view). A loop over budget keeps the triangles seen so far (still an
// upper bound) and is counted.
layout(local_size_x = 8, local_size_y = 8) in;

layout(rgba32f, binding = IMAGE_WITNESS) uniform writeonly image2D u_out_witness;
layout(std430, binding = SSBO_SUBPIXEL_COUNTERS) buffer SubpixelCounters {  // C++ twin: ssdf::SubpixelCounters
  uint sp_examined;     // pixels with a finite distance
  uint sp_refined;      // ... whose distance the fragment mesh lowered
  uint sp_unmatched;    // ... whose winning fragment was not found again (must stay 0)
  uint sp_over_budget;  // ... whose 3x3 fragment lists exceeded u_budget (left unrefined)
  uint sp_triangle_tests;  // SUBPIXEL_TRIANGLES: point-triangle distances evaluated
};
uniform float u_slope_tol;  // k of (1)
uniform float u_kink_tol;   // of (2), in footprints

#ifdef SUBPIXEL_TRIANGLES
// FragmentBuffer::triangle_refs (split like the fragments) and the table
// (FragmentBuffer::triangles, u_tri_shift = log2 entries per binding).
layout(std430, binding = SSBO_TRIANGLE_REFS0) readonly buffer TriangleRefs0 { uint tri_refs0[]; };
layout(std430, binding = SSBO_TRIANGLE_REFS0 + 1) readonly buffer TriangleRefs1 { uint tri_refs1[]; };
layout(std430, binding = SSBO_TRIANGLE_REFS0 + 2) readonly buffer TriangleRefs2 { uint tri_refs2[]; };
layout(std430, binding = SSBO_TRIANGLE_REFS0 + 3) readonly buffer TriangleRefs3 { uint tri_refs3[]; };
layout(std430, binding = SSBO_TRIANGLES0) readonly buffer Triangles0 { float tris0[]; };
layout(std430, binding = SSBO_TRIANGLES0 + 1) readonly buffer Triangles1 { float tris1[]; };
layout(std430, binding = SSBO_TRIANGLES0 + 2) readonly buffer Triangles2 { float tris2[]; };
layout(std430, binding = SSBO_TRIANGLES0 + 3) readonly buffer Triangles3 { float tris3[]; };
uniform uint u_tri_shift;
uniform int u_tri_radius;   // r: (2r+1)^2 pixels

#ifdef FRAG_TEXTURES
// Texture-buffer views of the references and the table (both in one binding:
// kernels.cpp picks this variant then; why: common.glsl, FRAG_TEXTURES).
layout(binding = UNIT_TRIANGLE_REFS) uniform usamplerBuffer u_tri_refs_view;  // R32UI
layout(binding = UNIT_TRIANGLES) uniform samplerBuffer u_tris_view;  // RGB32F, 3 texels per triangle
uint load_triangle_ref(uint i) { return texelFetch(u_tri_refs_view, int(i)).r; }
void load_triangle(uint e, out vec3 a, out vec3 b, out vec3 c) {
  int t = int(e) * 3;
  a = texelFetch(u_tris_view, t).xyz;
  b = texelFetch(u_tris_view, t + 1).xyz;
  c = texelFetch(u_tris_view, t + 2).xyz;
}
#else
uint load_triangle_ref(uint i) {
  uint b = i >> u_frag_binding_shift;
  uint k = i & ((1u << u_frag_binding_shift) - 1u);
  if (b == 0u) return tri_refs0[k];
  if (b == 1u) return tri_refs1[k];
  if (b == 2u) return tri_refs2[k];
  return tri_refs3[k];
}
float tri_float(uint b, uint k) {
  if (b == 0u) return tris0[k];
  if (b == 1u) return tris1[k];
  if (b == 2u) return tris2[k];
  return tris3[k];
}
void load_triangle(uint e, out vec3 a, out vec3 b, out vec3 c) {
  uint bind = e >> u_tri_shift;
  uint k = (e & ((1u << u_tri_shift) - 1u)) * TRIANGLE_FLOATS;
  a = vec3(tri_float(bind, k), tri_float(bind, k + 1u), tri_float(bind, k + 2u));
  b = vec3(tri_float(bind, k + 3u), tri_float(bind, k + 4u), tri_float(bind, k + 5u));
  c = vec3(tri_float(bind, k + 6u), tri_float(bind, k + 7u), tri_float(bind, k + 8u));
}
#endif
#endif

// Closest point on triangle (a, b, c) to p: Ericson, Real-Time Collision
// Detection (2005) §5.1.5 — the GLSL twin of ssdf::closest_point_on_triangle.
vec3 closest_on_triangle(vec3 p, vec3 a, vec3 b, vec3 c) {
  vec3 ab = b - a, ac = c - a, ap = p - a;
  float d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  vec3 bp = p - b;
  float d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + ab * (d1 / (d1 - d3));
  vec3 cp = p - c;
  float d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + ac * (d2 / (d2 - d6));
  float va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  float denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Depth of the fragment with exactly these id_flags at buffer pixel q that
// is nearest to zref, if within tol; +inf if none. `it` counts the loop
// iterations against the budget (llvmpipe's loop cap: kernel_common.glsl).
float layer_depth(ivec2 q, uint flags, float zref, float tol, inout uint it) {
  if (!inside_buffer(q)) return kInf;
  uint i0 = frag_offset(pixel_index(q)), i1 = frag_offset(pixel_index(q) + 1u);
  float best = kInf, best_e = tol;
  for (uint i = i0; i < i1 && it < u_budget; ++i, ++it) {
    Fragment f = load_fragment(i);
    if (f.id_flags != flags) continue;
    float e = abs(f.depth - zref);
    if (e < best_e || (e == best_e && f.depth < best)) {
      best = f.depth;
      best_e = e;
    }
  }
  return best;
}

ivec2 offset_of(int k) { return ivec2(k % 3 - 1, k / 3 - 1); }  // k = (dy + 1) * 3 + (dx + 1)

void try_triangle(vec3 p, vec3 a, vec3 b, vec3 c, inout float best, inout vec3 witness) {
  vec3 w = closest_on_triangle(p, a, b, c);
  float d = point_distance(p, w);
  if (d < best) {
    best = d;
    witness = w;
  }
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  float d = imageLoad(u_out_distance, o).r;
  vec3 q = imageLoad(u_out_point, o).xyz;
  if (!(d < kInf)) {  // clear, no surface, not queried (NaN fails too)
    imageStore(u_out_witness, o, vec4(kNaN));
    return;
  }
  atomicAdd(sp_examined, 1u);
  uint obj = imageLoad(u_out_nearest, o).r;
  ivec2 pix = o + ivec2(u_guard);
  vec3 p = frag_point(vec2(pix), texelFetch(u_vis_depth, pix, 0).r);
  // q = frag_point(q's pixel, its depth): the depth is -q.z bit for bit and
  // the pixel is where q projects (to ~1e-5 px).
  float zq = -q.z;
  ivec2 qp = ivec2(floor(project_to_pixel(q) + 0.5));
  uint it = 0u;
#ifdef SUBPIXEL_TRIANGLES
  {
    // Pixels of the neighbourhood, q's own first (k = 0 -> the centre) so
    // that the winning fragment is always checked within the budget.
    const int side = 2 * u_tri_radius + 1, n_px = side * side;
    bool found = false, centre_scanned = false;
    float best = d;
    vec3 witness = q;
    uint last = 0xffffffffu, tests = 0u;
    for (int k = 0; k < n_px && it < u_budget; ++k) {
      int kk = (k + (n_px - 1) / 2) % n_px;
      ivec2 n = qp + ivec2(kk % side - u_tri_radius, kk / side - u_tri_radius);
      if (!inside_buffer(n)) continue;
      uint i0 = frag_offset(pixel_index(n)), i1 = frag_offset(pixel_index(n) + 1u);
      uint i = i0;
      while (i < i1 && it < u_budget) {
        // Cheap steps up to the next fragment of the object on a new
        // triangle; the triangle test once per such fragment. (llvmpipe runs
        // a loop body for the whole SIMD batch: with the test in the same
        // body, every fragment of every object paid for it.)
        uint t = 0xffffffffu;
        for (; i < i1 && it < u_budget; ++i, ++it) {
          Fragment f = load_fragment(i);
          if ((f.id_flags & kObjectIdMask) != obj) continue;
          if (k == 0 && f.depth == zq) found = true;
          uint r = load_triangle_ref(i);
          if (r == last) continue;  // runs of fragments on one large triangle
          t = r;
          ++i;
          ++it;
          break;
        }
        if (t == 0xffffffffu) break;
        last = t;
        vec3 A, B, C;
        load_triangle(t, A, B, C);
        ++tests;
        try_triangle(p, A, B, C, best, witness);
      }
      if (k == 0) centre_scanned = i >= i1;
    }
    atomicAdd(sp_triangle_tests, tests);
    if (centre_scanned && !found) atomicAdd(sp_unmatched, 1u);
    if (it >= u_budget) atomicAdd(sp_over_budget, 1u);
    if (best < d) {
      imageStore(u_out_distance, o, vec4(best));
      atomicAdd(sp_refined, 1u);
    }
    imageStore(u_out_witness, o, vec4(witness, 1.0));
    check_loop_cap();
    return;
  }
#endif
  uint flags = 0u;  // q's id_flags (front bit), 0 = not found
  if (inside_buffer(qp)) {
    uint i0 = frag_offset(pixel_index(qp)), i1 = frag_offset(pixel_index(qp) + 1u);
    for (uint i = i0; i < i1 && it < u_budget; ++i, ++it) {
      Fragment f = load_fragment(i);
      if ((f.id_flags & kObjectIdMask) == obj && f.depth == zq) flags = max(flags, f.id_flags);
    }
  }
  if (flags == 0u) {
    atomicAdd(sp_unmatched, 1u);
    imageStore(u_out_witness, o, vec4(q, 1.0));
    check_loop_cap();
    return;
  }
  const float fp = zq * 2.0 * u_tan_half_fov_y / float(u_size.y);
  float z[9];
  for (int k = 0; k < 9; ++k) {
    ivec2 n = offset_of(k);
    z[k] = k == 4 ? zq : layer_depth(qp + n, flags, zq, u_slope_tol * fp * length(vec2(n)), it);
  }
  if (it >= u_budget) {
    atomicAdd(sp_over_budget, 1u);
    imageStore(u_out_witness, o, vec4(q, 1.0));
    check_loop_cap();
    return;
  }
  // (2) kinks: opposite neighbours are k and 8 - k.
  for (int k = 0; k < 4; ++k) {
    float za = z[k], zb = z[8 - k];
    if (za < kInf && zb < kInf) {
      float pa = 1.0 / (2.0 / zq - 1.0 / zb), pb = 1.0 / (2.0 / zq - 1.0 / za);
      bool ok = pa > 0.0 && pb > 0.0 && abs(za - pa) <= u_kink_tol * fp && abs(zb - pb) <= u_kink_tol * fp;
      if (!ok) {
        z[k] = kInf;
        z[8 - k] = kInf;
      }
    }
  }
  // Triangles of the four cells around q: (q, a, c) and (q, c, b) with a, b
  // the edge neighbours and c the corner; (q, a, b) if the corner is missing.
  float best = d;
  vec3 witness = q;
  const float edge_tol = u_slope_tol * fp;
  for (int s = 0; s < 4; ++s) {
    int sx = (s & 1) == 0 ? 1 : -1, sy = (s & 2) == 0 ? 1 : -1;
    int ka = 4 + sx, kb = 4 + 3 * sy, kc = 4 + sx + 3 * sy;
    bool va = z[ka] < kInf, vb = z[kb] < kInf, vc = z[kc] < kInf;
    vec3 A = frag_point(vec2(qp + offset_of(ka)), z[ka]);
    vec3 B = frag_point(vec2(qp + offset_of(kb)), z[kb]);
    vec3 C = frag_point(vec2(qp + offset_of(kc)), z[kc]);
    if (va && vc && abs(z[ka] - z[kc]) <= edge_tol) try_triangle(p, q, A, C, best, witness);
    if (vb && vc && abs(z[kb] - z[kc]) <= edge_tol) try_triangle(p, q, C, B, best, witness);
    if (!vc && va && vb && abs(z[ka] - z[kb]) <= edge_tol * 1.41421356) try_triangle(p, q, A, B, best, witness);
  }
  if (best < d) {
    imageStore(u_out_distance, o, vec4(best));
    atomicAdd(sp_refined, 1u);
  }
  imageStore(u_out_witness, o, vec4(witness, 1.0));
  check_loop_cap();
}
