// test_subpixel_triangles.cpp — per-fragment triangle references
// (ABufferOptions::triangle_refs) and the sub-pixel refinement on the TRUE
// triangles (KernelParams::subpixel_source = Triangles,
// shaders/kernel_subpixel.comp SUBPIXEL_TRIANGLES), through the real path:
// meshes captured by the A-buffer on llvmpipe, kernels on the GPU, Embree
// truth (ssdf/reference/groundtruth.hpp) over the same triangles.
//
// Checked:
//   * capture, all three modes: depth and id_flags bit-identical with the
//     option on and off; every fragment names a triangle of its own object
//     (per-draw table ranges, model transform applied) and lies on it; the
//     exact modes agree on (depth, id_flags, triangle) multisets; the
//     stats report the extra bytes (4 per fragment, 16-byte nodes, 36 per
//     table entry);
//   * refinement: on every compared pixel never below the Embree truth;
//     equal to the truth within float tolerance wherever a true closest
//     triangle (CPU brute force, double) is referenced by the winning
//     object's fragments in the neighbourhood, and equal to a CPU replica
//     of the rule (min over the referenced triangles) everywhere; on the
//     edge-to-edge near-contact of two boxes and the back quad of the tilted
//     planes (closest point on the other object's rim, out of the fragment
//     mesh's reach) much better than the fragment-mesh path;
//   * grid == exact-image bit for bit with the refinement off, on the
//     fragment mesh and on the triangles (3x3 and 5x5); the fragment-mesh
//     path gives the same bits on a buffer with and without references;
//   * subpixel_source = Triangles on a buffer without references is refused.
#include "gl_test_context.hpp"
#include "test_meshes.hpp"

#include <ssdf/abuffer.hpp>
#include <ssdf/reference/accuracy.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/kernels.hpp>

#include <gtest/gtest.h>
#include <glm/glm.hpp>
#include <glm/gtc/constants.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <tuple>
#include <vector>

using namespace ssdf;
using Source = KernelParams::SubpixelSource;

namespace {

struct Mesh : ssdf_test::MeshBuilder {
  uint32_t id = 1;
  glm::mat4 model{1.0f};
};

// GL objects live in function statics created after the shared context.
ABuffer& abuffer(ABufferMode mode, bool refs) {
  ssdf_test::gl_context();
  static std::map<std::pair<int, bool>, std::unique_ptr<ABuffer>> cache;
  auto& slot = cache[{int(mode), refs}];
  if (!slot) {
    ABufferOptions o;
    o.mode = mode;
    o.triangle_refs = refs;
    slot = std::make_unique<ABuffer>(ssdf_test::gl_context(), o);
  }
  return *slot;
}
DistanceKernels& kernels() {
  ssdf_test::gl_context();
  static DistanceKernels k(ssdf_test::gl_context());
  return k;
}

using ssdf_test::camera;

struct Output {
  std::vector<float> d;
  std::vector<uint32_t> id;
  std::vector<glm::vec3> witness;
  KernelStats stats;
};

bool same_bits(float a, float b) { return std::memcmp(&a, &b, 4) == 0; }
// Float tolerance of a distance computed from view-space points at depth z
// (the same as test_subpixel.cpp).
float rounding(float z, float d) { return 2e-6f * z + 2e-6f * d + 1e-6f; }

double tri_distance(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  // Ericson §5.1.5 in double (the CPU reference of the GPU's float version).
  glm::dvec3 ab = b - a, ac = c - a, ap = p - a, w;
  double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  glm::dvec3 bp = p - b, cp = p - c;
  double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp), d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
  if (d1 <= 0 && d2 <= 0) w = a;
  else if (d3 >= 0 && d4 <= d3) w = b;
  else if (vc <= 0 && d1 >= 0 && d3 <= 0) w = a + ab * (d1 / (d1 - d3));
  else if (d6 >= 0 && d5 <= d6) w = c;
  else if (vb <= 0 && d2 >= 0 && d6 <= 0) w = a + ac * (d2 / (d2 - d6));
  else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) w = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  else {
    double den = 1.0 / (va + vb + vc);
    w = a + ab * (vb * den) + ac * (vc * den);
  }
  return glm::length(p - w);
}

struct Scene {
  std::vector<Mesh> meshes;
  ViewParams view;
  std::vector<std::unique_ptr<GpuMesh>> gpu;
  std::vector<DrawItem> draws;
  ABufferMode mode = ABufferMode::TwoPass;
  FragmentBufferData cpu;
  std::vector<uint32_t> refs;
  std::vector<float> table;
  std::vector<uint32_t> table_object;     // object id per table entry (draw ranges)
  std::vector<glm::dvec3> world_tris;     // CPU copy of every triangle in view space (double), table order
  GroundTruthImage truth;
  float radius = 1.0f;

  void build() {
    GroundTruthScene gt(2);
    for (const Mesh& m : meshes) {
      gpu.push_back(std::make_unique<GpuMesh>(m.pos, m.idx));
      draws.push_back({gpu.back().get(), m.id, m.model});
      gt.add_mesh(m.id, m.pos, m.idx, m.model);
      for (size_t t = 0; t < m.idx.size() / 3; ++t) {
        table_object.push_back(m.id);
        for (int k = 0; k < 3; ++k) {
          uint32_t v = m.idx[3 * t + k];
          glm::dvec4 w = glm::dmat4(view.view) * glm::dmat4(m.model) *
                         glm::dvec4(m.pos[3 * v], m.pos[3 * v + 1], m.pos[3 * v + 2], 1.0);
          world_tris.push_back(glm::dvec3(w));
        }
      }
    }
    gt.commit();
    KernelParams p;
    p.kernel = KernelType::ExactImage;
    p.radius_m = radius;
    truth = gt.render(view, p, 2);
  }
  const FragmentBuffer& capture(bool with_refs) {
    ABuffer& ab = abuffer(mode, with_refs);
    const FragmentBuffer& fb = ab.capture(view, draws);
    cpu = download_fragment_buffer(fb);
    refs = download_triangle_refs(fb);
    table = download_triangles(fb);
    return fb;
  }
  Output run(const FragmentBuffer& fb, KernelType k, bool subpixel, Source src = Source::Auto, int r = 1) const {
    KernelParams p;
    p.kernel = k;
    p.radius_m = radius;
    p.subpixel = subpixel;
    p.subpixel_source = src;
    p.subpixel_radius_px = r;
    kernels().run(fb, view, p, false);
    return {kernels().read_distance(), kernels().read_nearest_id(), kernels().read_nearest_point(), kernels().stats()};
  }
  size_t buffer_index(size_t o) const {
    int x = int(o % size_t(view.width)), y = int(o / size_t(view.width));
    return size_t(y + view.guard_px) * size_t(view.buffer_width()) + size_t(x + view.guard_px);
  }
  bool comparable(size_t o) const {
    size_t b = buffer_index(o);
    float zr = cpu.visible_depth[b], zt = truth.visible_depth[o];
    return cpu.visible_id[b] != 0 && cpu.visible_id[b] == truth.visible_id[o] && std::fabs(zr - zt) <= 1e-4f * zt;
  }
  glm::vec3 visible_point(size_t o) const {
    int x = int(o % size_t(view.width)), y = int(o / size_t(view.width));
    return view.view_position(float(x + view.guard_px), float(y + view.guard_px), cpu.visible_depth[buffer_index(o)]);
  }
  glm::dvec3 corner(uint32_t t, int k) const { return world_tris[3 * size_t(t) + size_t(k)]; }
  // Buffer pixel where view-space point v projects (common.glsl project_to_pixel).
  glm::ivec2 project(const glm::vec3& v) const {
    float z = -v.z;
    glm::vec2 ndc(v.x / (z * view.tan_half_fov_y * view.aspect), v.y / (z * view.tan_half_fov_y));
    glm::vec2 px = (ndc + 1.0f) * 0.5f * glm::vec2(view.width, view.height) - 0.5f + float(view.guard_px);
    return glm::ivec2(glm::floor(px + 0.5f));
  }
};

struct Check {
  int compared = 0, finite = 0, referenced = 0, exact_referenced = 0, below_truth = 0, replica_bad = 0;
  double err_mesh = 0, err_tri = 0, err_raw = 0;  // relative errors vs truth summed over finite compared pixels
  double err_mesh_ref = 0, err_tri_ref = 0;       // ... over the pixels whose closest triangle is referenced
};

// The refinement rule against the truth and its CPU replica (see the top).
Check check_triangles(const Scene& s, const Output& raw, const Output& mesh, const Output& tri, int r) {
  Check c;
  const size_t n_tri = s.table_object.size();
  for (size_t o = 0; o < raw.d.size(); ++o) {
    const float d0 = raw.d[o], f = tri.d[o];
    // Same NaN / clear pattern, never above the unrefined result.
    EXPECT_EQ(std::isfinite(d0), std::isfinite(f)) << "pixel " << o;
    if (!std::isfinite(d0) || !std::isfinite(f)) continue;
    EXPECT_LE(f, d0) << "pixel " << o;
    EXPECT_EQ(raw.id[o], tri.id[o]) << "pixel " << o;
    const glm::vec3 p = s.visible_point(o);
    EXPECT_NEAR(glm::length(tri.witness[o] - p), f, 1e-5f * (1.0f + -p.z)) << "pixel " << o;
    // Replica: min(d0, distances to the triangles referenced by the
    // winning object's fragments around the winning fragment q).
    const glm::ivec2 qp = s.project(raw.witness[o]);
    const uint32_t obj = raw.id[o];
    double expect = d0;
    std::vector<uint8_t> in_r(n_tri, 0);
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        glm::ivec2 n = qp + glm::ivec2(dx, dy);
        if (n.x < 0 || n.y < 0 || n.x >= s.view.buffer_width() || n.y >= s.view.buffer_height()) continue;
        size_t pix = size_t(n.y) * size_t(s.view.buffer_width()) + size_t(n.x);
        for (uint32_t i = s.cpu.offsets[pix]; i < s.cpu.offsets[pix + 1]; ++i) {
          if ((s.cpu.fragments[i].id_flags & kObjectIdMask) != obj) continue;
          uint32_t t = s.refs[i];
          in_r[t] = 1;
          expect = std::min(expect, tri_distance(glm::dvec3(p), s.corner(t, 0), s.corner(t, 1), s.corner(t, 2)));
        }
      }
    const float z = -p.z;
    if (std::fabs(f - expect) > rounding(z, float(expect)) && ++c.replica_bad <= 3)
      ADD_FAILURE() << "pixel " << o << ": refined " << f << ", CPU replica " << expect;
    if (!s.comparable(o)) continue;
    ++c.compared;
    const float t = s.truth.distance[o];
    if (!std::isfinite(t)) continue;
    ++c.finite;
    const float tol = rounding(s.truth.visible_depth[o], t);
    if (t - f > tol && ++c.below_truth <= 5)
      ADD_FAILURE() << "pixel " << o << ": refined " << f << " below the truth " << t;
    // True closest triangles (CPU, double, over every object but A).
    const uint32_t own = s.truth.visible_id[o];
    double best = 1e30;
    std::vector<double> dist(n_tri, 1e30);
    for (size_t k = 0; k < n_tri; ++k) {
      if (s.table_object[k] == own) continue;
      dist[k] = tri_distance(glm::dvec3(p), s.corner(uint32_t(k), 0), s.corner(uint32_t(k), 1), s.corner(uint32_t(k), 2));
      best = std::min(best, dist[k]);
    }
    EXPECT_NEAR(best, t, 4.0 * tol) << "pixel " << o << ": CPU brute force vs Embree";
    bool referenced = false;
    for (size_t k = 0; k < n_tri; ++k) referenced = referenced || (in_r[k] && dist[k] <= best + 1e-7);
    const double em = std::fabs(mesh.d[o] - t) / t, et = std::fabs(f - t) / t;
    c.err_raw += std::fabs(d0 - t) / t;
    c.err_mesh += em;
    c.err_tri += et;
    if (referenced) {
      ++c.referenced;
      c.err_mesh_ref += em;
      c.err_tri_ref += et;
      if (std::fabs(f - t) <= tol) ++c.exact_referenced;
      else if (c.referenced - c.exact_referenced <= 3)
        ADD_FAILURE() << "pixel " << o << ": closest triangle referenced, refined " << f << " vs truth " << t;
    }
  }
  EXPECT_EQ(c.replica_bad, 0);
  EXPECT_EQ(c.below_truth, 0);
  EXPECT_EQ(c.exact_referenced, c.referenced);
  return c;
}

// grid == exact-image bit for bit: refinement off, fragment mesh, triangles
// (3x3, 5x5).
void expect_grid_equals_exact(const Scene& s, const FragmentBuffer& fb) {
  struct V {
    bool sub;
    Source src;
    int r;
  };
  for (V v : {V{false, Source::Auto, 1}, V{true, Source::FragmentMesh, 1}, V{true, Source::Triangles, 1},
              V{true, Source::Triangles, 2}}) {
    Output ex = s.run(fb, KernelType::ExactImage, v.sub, v.src, v.r);
    Output gr = s.run(fb, KernelType::Grid, v.sub, v.src, v.r);
    int bad = 0;
    for (size_t o = 0; o < ex.d.size(); ++o) {
      bool eq = same_bits(ex.d[o], gr.d[o]) && ex.id[o] == gr.id[o];
      if (std::isfinite(ex.d[o]))
        for (int c = 0; c < 3; ++c) eq = eq && same_bits(ex.witness[o][c], gr.witness[o][c]);
      if (!eq && ++bad <= 3)
        ADD_FAILURE() << "subpixel " << v.sub << " source " << int(v.src) << " r " << v.r << " pixel " << o
                      << ": exact " << ex.d[o] << ", grid " << gr.d[o];
    }
    EXPECT_EQ(bad, 0);
  }
}

// Runs the three refinements and checks them; prints the figures.
Check refine_and_check(Scene& s, const char* label, int r = 1) {
  const FragmentBuffer& fb = s.capture(true);
  Output raw = s.run(fb, KernelType::Grid, false);
  Output mesh = s.run(fb, KernelType::Grid, true, Source::FragmentMesh);
  Output tri = s.run(fb, KernelType::Grid, true, Source::Triangles, r);
  EXPECT_TRUE(tri.stats.subpixel_triangles);
  EXPECT_FALSE(mesh.stats.subpixel_triangles);
  EXPECT_GT(tri.stats.subpixel_triangle_tests, 0u);
  Check c = check_triangles(s, raw, mesh, tri, r);
  std::printf("[ %s, %dx%d ] %d compared, %d finite; mean rel. error vs truth: unrefined %.3f %%, fragment mesh "
              "%.3f %%, triangles %.5f %%; closest triangle referenced on %d (there: mesh %.3f %%, triangles %.5f %%); "
              "%llu point-triangle tests, pass %.1f ms\n",
              label, 2 * r + 1, 2 * r + 1, c.compared, c.finite, 100 * c.err_raw / std::max(1, c.finite),
              100 * c.err_mesh / std::max(1, c.finite), 100 * c.err_tri / std::max(1, c.finite), c.referenced,
              100 * c.err_mesh_ref / std::max(1, c.referenced), 100 * c.err_tri_ref / std::max(1, c.referenced),
              (unsigned long long)tri.stats.subpixel_triangle_tests, tri.stats.subpixel_ms);
  return c;
}

// Two boxes whose parallel edges almost touch (gap g along the diagonal,
// distance g*sqrt(2) ~ 0.3 fp); B placed by its model matrix.
Scene boxes_scene(int res) {
  Scene s;
  s.radius = 0.5f;
  s.view = make_view(camera({0.35f, 0.9f, 2.6f}, {0.0f, 0.0f, 0.0f}, res));
  const float g = 0.015f;
  Mesh a, b;
  a.id = 1;
  a.box({-0.6f, 0.0f, -0.4f}, {0.0f, 0.6f, 0.4f});
  b.id = 2;
  b.box({0.0f, -0.6f, -0.4f}, {0.6f, 0.0f, 0.4f});
  b.model = glm::translate(glm::mat4(1.0f), glm::vec3(g, -g, 0.0f));
  s.meshes = {a, b};
  s.build();
  return s;
}

// Per-pixel sorted multisets of (depth bits, id_flags[, triangle]).
using Frag3 = std::tuple<uint32_t, uint32_t, uint32_t>;
std::vector<std::vector<Frag3>> pixel_sets(const Scene& s, bool with_tri) {
  std::vector<std::vector<Frag3>> out(s.cpu.offsets.size() - 1);
  for (size_t p = 0; p + 1 < s.cpu.offsets.size(); ++p) {
    for (uint32_t i = s.cpu.offsets[p]; i < s.cpu.offsets[p + 1]; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &s.cpu.fragments[i].depth, 4);
      out[p].push_back({bits, s.cpu.fragments[i].id_flags, with_tri ? s.refs[i] : 0u});
    }
    std::sort(out[p].begin(), out[p].end());
  }
  return out;
}

}  // namespace

// Capture in every mode: the option leaves depth and id_flags bit-identical,
// every reference names a triangle of the fragment's own object that the
// fragment lies on, the exact modes agree on the references, and the stats
// report what they cost.
TEST(SubpixelTriangles, CaptureCarriesTrueTriangleInEveryMode) {
  Scene s = boxes_scene(40);
  // A third, rotated and translated object: the table applies the model.
  Mesh ball;
  ball.id = 3;
  ball.uv_sphere({0, 0, 0}, 0.2f, 8, 16);
  ball.model = glm::rotate(glm::translate(glm::mat4(1.0f), glm::vec3(-0.3f, 0.3f, 0.45f)), 0.7f, glm::vec3(1, 1, 0));
  s.meshes.push_back(ball);
  s.gpu.clear();
  s.draws.clear();
  s.table_object.clear();
  s.world_tris.clear();
  s.build();
  const uint64_t triangles = s.table_object.size();
  std::vector<std::vector<Frag3>> reference;  // two-pass with references
  for (ABufferMode mode : {ABufferMode::TwoPass, ABufferMode::LinkedList, ABufferMode::StencilRouted}) {
    SCOPED_TRACE(to_string(mode));
    s.mode = mode;
    s.capture(false);
    const ABufferStats plain = abuffer(mode, false).stats();
    EXPECT_FALSE(plain.triangle_refs);
    EXPECT_EQ(plain.ref_bytes_per_fragment, 0u);
    EXPECT_FALSE(abuffer(mode, false).result().has_triangle_refs());
    EXPECT_TRUE(s.refs.empty());
    auto off = pixel_sets(s, false);
    const FragmentBuffer& fb = s.capture(true);
    const ABufferStats st = abuffer(mode, true).stats();
    ASSERT_TRUE(fb.has_triangle_refs());
    ASSERT_EQ(s.refs.size(), s.cpu.fragments.size());
    EXPECT_EQ(fb.triangle_count, triangles);
    EXPECT_EQ(st.triangles, triangles);
    EXPECT_TRUE(st.triangle_refs);
    EXPECT_EQ(st.ref_bytes_per_fragment, 4u);
    EXPECT_EQ(st.triangle_ref_bytes, 4u * st.fragments);
    EXPECT_EQ(st.triangle_table_bytes, 36u * triangles);
    EXPECT_EQ(st.node_bytes, mode == ABufferMode::TwoPass ? 0u : 16u);
    EXPECT_EQ(plain.node_bytes, mode == ABufferMode::TwoPass ? 0u : 12u);
    EXPECT_EQ(st.fragments, plain.fragments);
    EXPECT_EQ(st.misrouted_pixels, plain.misrouted_pixels);
    EXPECT_EQ(pixel_sets(s, false), off) << "depth / id_flags must not change with the option";
    // The table is the CPU transform of the meshes (float vs double).
    ASSERT_EQ(s.table.size(), 9 * triangles);
    for (size_t k = 0; k < 3 * triangles; ++k)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(s.table[3 * k + c], s.world_tris[k][c], 1e-5) << "table entry " << k / 3;
    // Every fragment: a triangle of its own object, the fragment on it.
    int bad_object = 0, off_plane = 0, off_triangle = 0;
    for (size_t p = 0; p + 1 < s.cpu.offsets.size(); ++p) {
      int x = int(p % size_t(s.view.buffer_width())), y = int(p / size_t(s.view.buffer_width()));
      for (uint32_t i = s.cpu.offsets[p]; i < s.cpu.offsets[p + 1]; ++i) {
        const uint32_t t = s.refs[i];
        if (t >= triangles || s.table_object[t] != (s.cpu.fragments[i].id_flags & kObjectIdMask)) {
          ++bad_object;
          continue;
        }
        const float z = s.cpu.fragments[i].depth;
        const glm::dvec3 P(s.view.view_position(float(x), float(y), z));
        const glm::dvec3 a = s.corner(t, 0), b = s.corner(t, 1), c = s.corner(t, 2);
        const glm::dvec3 nrm = glm::normalize(glm::cross(b - a, c - a));
        // Single-sample raster: the pixel centre lies in the triangle. The
        // stencil mode rasterises multisampled on llvmpipe (docs/architecture.md §8): an
        // edge fragment's centre may lie up to a pixel outside (and its
        // depth then reach the clamp to the triangle's depth range).
        const double fp = pixel_footprint(s.view, z);
        const double allow = mode == ABufferMode::StencilRouted ? 1.5 * fp : 1e-5 * z + 1e-6;
        if (std::fabs(glm::dot(P - a, nrm)) > allow) ++off_plane;
        if (tri_distance(P, a, b, c) > allow) ++off_triangle;
      }
    }
    EXPECT_EQ(bad_object, 0);
    EXPECT_EQ(off_plane, 0);
    EXPECT_EQ(off_triangle, 0);
    auto on = pixel_sets(s, true);
    if (mode == ABufferMode::TwoPass) {
      reference = on;
    } else {
      // Where the (depth, id) multisets agree with the two-pass mode (all
      // pixels for the list mode; the stencil mode mis-routes partially
      // covered pixels on llvmpipe, counted by its own verification), the
      // triangle references agree too.
      uint64_t agree = 0, tri_differs = 0;
      auto ref_plain = reference;
      for (auto& v : ref_plain)
        for (auto& f : v) std::get<2>(f) = 0;
      for (auto& v : ref_plain) std::sort(v.begin(), v.end());
      uint64_t coplanar_swaps = 0;
      for (size_t p = 0; p < on.size(); ++p) {
        if (off[p] != ref_plain[p]) continue;
        ++agree;
        if (on[p] == reference[p]) continue;
        // Same (depth, id) multiset, other triangles: on llvmpipe the
        // stencil mode rasterises multisampled, so at the shared edge of
        // two coplanar triangles (a box face's diagonal) the routed sample
        // may come from the neighbour — the same plane and depth bits. Such
        // a swap must name a coplanar triangle of the same object.
        if (mode != ABufferMode::StencilRouted) {
          ++tri_differs;
          continue;
        }
        const int x = int(p % size_t(s.view.buffer_width())), y = int(p / size_t(s.view.buffer_width()));
        for (size_t j = 0; j < on[p].size(); ++j) {
          const auto [bits, idf, t1] = on[p][j];
          const uint32_t t2 = std::get<2>(reference[p][j]);
          if (t1 == t2) continue;
          float z;
          std::memcpy(&z, &bits, 4);
          const glm::dvec3 P(s.view.view_position(float(x), float(y), z));
          const glm::dvec3 a = s.corner(t1, 0), nrm = glm::normalize(glm::cross(s.corner(t1, 1) - a, s.corner(t1, 2) - a));
          if (s.table_object[t1] == s.table_object[t2] && std::fabs(glm::dot(P - a, nrm)) <= 1e-5 * z + 1e-6) ++coplanar_swaps;
          else ++tri_differs;
        }
      }
      if (coplanar_swaps) std::printf("[ capture, %s ] %llu coplanar triangle swaps at shared edges\n", to_string(mode),
                                      (unsigned long long)coplanar_swaps);
      EXPECT_EQ(tri_differs, 0u);
      if (mode == ABufferMode::LinkedList) EXPECT_EQ(agree, on.size());
      else EXPECT_GE(agree + st.misrouted_pixels, on.size());
    }
  }
}

// The triangle path needs references: refused on a plain buffer; Auto picks
// the fragment mesh there, the same bits as on a buffer with references.
TEST(SubpixelTriangles, RefusedWithoutReferencesFallbackUnchanged) {
  Scene s = boxes_scene(24);
  const FragmentBuffer& plain = s.capture(false);
  EXPECT_THROW(s.run(plain, KernelType::Grid, true, Source::Triangles), std::invalid_argument);
  Output a = s.run(plain, KernelType::Grid, true, Source::Auto);
  EXPECT_TRUE(a.stats.subpixel);
  EXPECT_FALSE(a.stats.subpixel_triangles);
  Output b = s.run(plain, KernelType::Grid, true, Source::FragmentMesh);
  const FragmentBuffer& with = s.capture(true);
  Output c = s.run(with, KernelType::Grid, true, Source::FragmentMesh);
  Output auto_refs = s.run(with, KernelType::Grid, true, Source::Auto);
  EXPECT_TRUE(auto_refs.stats.subpixel_triangles);
  EXPECT_THROW(s.run(with, KernelType::Grid, true, Source::Triangles, 0), std::invalid_argument);
  EXPECT_THROW(s.run(with, KernelType::Grid, true, Source::Triangles, 4), std::invalid_argument);
  for (size_t o = 0; o < a.d.size(); ++o) {
    EXPECT_TRUE(same_bits(a.d[o], b.d[o])) << o;
    EXPECT_TRUE(same_bits(b.d[o], c.d[o])) << o;
  }
}

// Edge-to-edge near contact of two boxes: on the pixels near the contact the
// closest point is on the other box's edge, up to a pixel beyond its last
// fragment; the true triangles reach it.
TEST(SubpixelTriangles, TouchingBoxesEdgeToEdge) {
  for (int r : {1, 2}) {
    Scene s = boxes_scene(40);
    Check c = refine_and_check(s, "boxes edge to edge", r);
    EXPECT_GT(c.finite, 80);
    EXPECT_GE(c.referenced, int(0.8 * c.finite));
    EXPECT_LT(c.err_tri, 0.05 * c.err_mesh) << "the true triangles must close the edge gap";
    expect_grid_equals_exact(s, s.capture(true));
  }
}

// Tilted parallel planes (test_subpixel.cpp's scene): on the front quad both
// paths are exact; on the back quad, whose closest point is on the front
// quad's rim, only the triangles are.
TEST(SubpixelTriangles, TiltedPlanesIncludingRim) {
  for (float axis_deg : {0.0f, 45.0f}) {
    Scene s;
    s.radius = 1.0f;
    s.view = make_view(camera({0, 0, 3}, {0, 0, 0}, 32));
    const float gap = 0.05f, tilt = glm::radians(50.0f), ax = glm::radians(axis_deg);
    const glm::vec3 u(std::cos(ax), std::sin(ax), 0.0f), w(-std::sin(ax), std::cos(ax), 0.0f);
    const glm::vec3 n = std::sin(tilt) * w + std::cos(tilt) * glm::vec3(0, 0, 1), v = glm::cross(n, u);
    Mesh a, b;
    a.id = 1;
    a.quad(-0.8f * u - 0.8f * v, 1.6f * u, 1.6f * v);
    b.id = 2;
    b.quad(-gap * n - 4.0f * u - 4.0f * v, 8.0f * u, 8.0f * v);
    s.meshes = {a, b};
    s.build();
    Check c = refine_and_check(s, axis_deg == 0.0f ? "tilted planes, axis x" : "tilted planes, axis diagonal");
    EXPECT_GT(c.finite, 300);
    EXPECT_GE(c.referenced, int(0.9 * c.finite));
    EXPECT_LT(c.err_tri, 0.05 * c.err_mesh);
    expect_grid_equals_exact(s, s.capture(true));
  }
}

// A tessellated sphere over a plane: never below the truth; exact where
// the closest triangle is referenced (all sphere pixels: the plane's two
// triangles; plane pixels: small sphere triangles near its silhouette).
TEST(SubpixelTriangles, SphereOverPlane) {
  Scene s;
  s.radius = 1.0f;
  s.view = make_view(camera({0.3f, 1.6f, 3.0f}, {0, 0.3f, 0}, 40));
  Mesh ground, ball;
  ground.id = 1;
  ground.quad({-6, 0, 6}, {12, 0, 0}, {0, 0, -12});
  ball.id = 2;
  ball.uv_sphere({0, 0.5f, 0}, 0.35f, 24, 48);
  s.meshes = {ground, ball};
  s.build();
  // The plane's pixels near the sphere: q* lies on the sphere's underside,
  // whose ~0.045 m triangles are smaller than the ~0.09 m pixel lattice
  // there, so q*'s own triangle often has no fragment (the limit named in
  // kernel_subpixel.comp); the bound still holds and the error still drops.
  for (int r : {1, 2}) {
    Check c = refine_and_check(s, "sphere over plane", r);
    EXPECT_GT(c.finite, 300);
    EXPECT_GE(c.referenced, int(0.2 * c.finite));
    EXPECT_LT(c.err_tri, 0.8 * c.err_mesh);
  }
}

// The refinement reads the references and the triangle table through
// texture-buffer views where each fits one binding, through the SSBOs
// otherwise (kernel_subpixel.comp): both give the same bits. The split
// capture's bindings hold about a third of the fragments, so the fragments
// and their references span several (the SSBO variant throughout).
TEST(SubpixelTriangles, SplitBindingsGiveTheSameRefinement) {
  Scene s = boxes_scene(40);
  const FragmentBuffer& one = s.capture(true);
  ASSERT_EQ(one.fragment_bindings, 1);
  Output views = s.run(one, KernelType::Grid, true, Source::Triangles);
  ABufferOptions o;
  o.mode = s.mode;
  o.triangle_refs = true;
  o.max_binding_bytes = (long long)std::bit_ceil(one.fragment_count * sizeof(Fragment) / 3 + 1);
  ABuffer split_ab(ssdf_test::gl_context(), o);
  const FragmentBuffer& split = split_ab.capture(s.view, s.draws);
  ASSERT_GT(split.fragment_bindings, 1);
  ASSERT_GT(split.triangle_ref_bindings, 1);
  Output ssbo = s.run(split, KernelType::Grid, true, Source::Triangles);
  EXPECT_TRUE(ssbo.stats.subpixel_triangles);
  EXPECT_GT(ssbo.stats.subpixel_refined, 0u);
  int finite = 0;
  for (size_t i = 0; i < views.d.size(); ++i) {
    EXPECT_EQ(std::bit_cast<uint32_t>(views.d[i]), std::bit_cast<uint32_t>(ssbo.d[i])) << i;
    EXPECT_EQ(views.id[i], ssbo.id[i]) << i;
    finite += std::isfinite(views.d[i]);
  }
  EXPECT_GT(finite, 80);
}
