// A-buffer tests (ssdf/abuffer.hpp, docs/architecture.md §3): completeness per mode,
// agreement between modes (per-pixel fragment multisets, bit for bit), pool
// growth, multi-binding splits, the visible surface, guard band, facing.
// Run on llvmpipe through EGL surfaceless (label gl). Small buffers keep the
// suite fast; the scenes are chosen so every assertion can fail.
#include <gtest/gtest.h>

#include <ssdf/abuffer.hpp>
#include <ssdf/fragment_buffer.hpp>

#include "gl_test_context.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <random>
#include <vector>

namespace {

using ssdf::ABuffer;
using ssdf::ABufferMode;
using ssdf::ABufferOptions;
using ssdf::DrawItem;
using ssdf::FragmentBufferData;
using ssdf::GpuMesh;

const ABufferMode kModes[] = {ABufferMode::StencilRouted, ABufferMode::LinkedList, ABufferMode::TwoPass};

ssdf::GlContext& ctx() { return ssdf_test::gl_context(); }

// The context exists before any test body (meshes are GL objects) and before
// the ABuffer cache below, so it is destroyed after them.
class GlEnvironment : public ::testing::Environment {
 public:
  void SetUp() override { (void)ctx(); }
};
const ::testing::Environment* const kGlEnvironment = ::testing::AddGlobalTestEnvironment(new GlEnvironment);

ssdf::Camera camera(int w, int h, glm::vec3 pos = {0, 0, 5}) {
  ssdf::Camera c;
  c.position = pos;
  c.target = {0, 0, 0};
  c.width = w;
  c.height = h;
  c.near = 0.1f;
  c.far = 50.0f;
  return c;
}

// Axis-aligned quad in the z = 0 plane, counter-clockwise seen from +z (front).
GpuMesh quad_mesh(float x0, float y0, float x1, float y1) {
  const float p[] = {x0, y0, 0, x1, y0, 0, x1, y1, 0, x0, y1, 0};
  const uint32_t i[] = {0, 1, 2, 0, 2, 3};
  return GpuMesh(p, i);
}

struct RandomScene {
  std::vector<float> positions;
  std::vector<uint32_t> indices;
};
RandomScene random_triangles(int count, uint32_t seed, float extent = 2.0f) {
  RandomScene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> c(-extent, extent), d(-1.2f, 1.2f), z(-1.0f, 1.0f);
  for (int t = 0; t < count; ++t) {
    glm::vec3 centre(c(rng), c(rng), z(rng));
    for (int v = 0; v < 3; ++v) {
      s.positions.push_back(centre.x + d(rng));
      s.positions.push_back(centre.y + d(rng));
      s.positions.push_back(centre.z + 0.5f * d(rng));
      s.indices.push_back(uint32_t(s.indices.size()));
    }
  }
  return s;
}

using Multiset = std::vector<uint64_t>;  // sorted (depth bits << 32 | id_flags)
std::vector<Multiset> per_pixel(const FragmentBufferData& d) {
  std::vector<Multiset> out(size_t(d.width) * size_t(d.height));
  for (size_t p = 0; p < out.size(); ++p) {
    for (uint32_t k = d.offsets[p]; k < d.offsets[p + 1]; ++k) {
      uint32_t bits;
      std::memcpy(&bits, &d.fragments[k].depth, 4);
      out[p].push_back((uint64_t(bits) << 32) | d.fragments[k].id_flags);
    }
    std::sort(out[p].begin(), out[p].end());
  }
  return out;
}

float depth_of(uint64_t key) {
  uint32_t bits = uint32_t(key >> 32);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}
uint32_t id_flags_of(uint64_t key) { return uint32_t(key & 0xffffffffu); }

// Pixels whose centre lies within `margin` pixels of a projected triangle
// edge (the only pixels a driver without full-coverage routing may get wrong).
std::vector<bool> edge_pixels(const ssdf::ViewParams& v, const std::vector<float>& pos,
                              const std::vector<uint32_t>& idx, const glm::mat4& model, float margin) {
  int w = v.buffer_width(), h = v.buffer_height();
  std::vector<bool> edge(size_t(w) * size_t(h), false);
  auto project = [&](uint32_t i) {
    glm::vec4 c = v.projection * v.view * model * glm::vec4(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2], 1.0f);
    return glm::vec2((c.x / c.w + 1.0f) * 0.5f * float(w), (c.y / c.w + 1.0f) * 0.5f * float(h));
  };
  for (size_t t = 0; t + 2 < idx.size(); t += 3) {
    glm::vec2 q[3] = {project(idx[t]), project(idx[t + 1]), project(idx[t + 2])};
    for (int e = 0; e < 3; ++e) {
      glm::vec2 a = q[e], b = q[(e + 1) % 3];
      int x0 = std::max(0, int(std::floor(std::min(a.x, b.x) - margin - 1)));
      int x1 = std::min(w - 1, int(std::ceil(std::max(a.x, b.x) + margin + 1)));
      int y0 = std::max(0, int(std::floor(std::min(a.y, b.y) - margin - 1)));
      int y1 = std::min(h - 1, int(std::ceil(std::max(a.y, b.y) + margin + 1)));
      glm::vec2 ab = b - a;
      float len2 = std::max(glm::dot(ab, ab), 1e-12f);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
          float s = std::clamp(glm::dot(p - a, ab) / len2, 0.0f, 1.0f);
          if (glm::length(p - (a + s * ab)) <= margin) edge[size_t(y) * size_t(w) + size_t(x)] = true;
        }
    }
  }
  return edge;
}

struct Captured {
  ssdf::ABufferStats stats;
  FragmentBufferData data;
  std::vector<Multiset> sets;
};
Captured run(ABuffer& ab, const ssdf::ViewParams& v, const std::vector<DrawItem>& draws) {
  Captured c;
  const ssdf::FragmentBuffer& fb = ab.capture(v, draws);
  c.stats = ab.stats();
  c.data = ssdf::download_fragment_buffer(fb);
  c.sets = per_pixel(c.data);
  EXPECT_EQ(fb.fragment_count, c.data.fragments.size());
  EXPECT_EQ(c.stats.fragments, fb.fragment_count);
  uint32_t max_len = 0;
  for (const Multiset& m : c.sets) max_len = std::max<uint32_t>(max_len, uint32_t(m.size()));
  EXPECT_EQ(fb.max_depth_complexity, max_len);
  return c;
}

// One ABuffer per mode per process (programs compile once; the stencil
// self-test runs once).
ABuffer& abuffer(ABufferMode mode) {
  static std::map<ABufferMode, std::unique_ptr<ABuffer>> cache;
  auto& slot = cache[mode];
  if (!slot) {
    ABufferOptions o;
    o.mode = mode;
    slot = std::make_unique<ABuffer>(ctx(), o);
  }
  return *slot;
}

int stencil_samples() { return std::min(8, ctx().limits().max_samples); }

class ModeTest : public ::testing::TestWithParam<ABufferMode> {};

// ---------------------------------------------------------------- completeness

// N full-view quads (two triangles each) at distinct depths, one object each:
// every pixel holds exactly N fragments with the right depth and id. The
// quads' shared diagonal projects onto the screen line x = y for every depth,
// so in stencil mode only pixels near it may be partially covered.
TEST_P(ModeTest, StackedQuadsGiveExactlyNFragmentsPerPixel) {
  const ABufferMode mode = GetParam();
  const int K = stencil_samples();
  ssdf::Camera cam = camera(64, 64);
  ssdf::ViewParams view = ssdf::make_view(cam);
  GpuMesh quad = quad_mesh(-20, -20, 20, 20);
  for (int n : {1, 3, K, K + 1, 20, 60}) {
    SCOPED_TRACE("N = " + std::to_string(n));
    std::vector<DrawItem> draws;
    for (int i = 0; i < n; ++i)
      draws.push_back({&quad, uint32_t(100 + i), glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.125f * float(i)))});
    Captured c = run(abuffer(mode), view, draws);
    uint64_t wrong = 0, wrong_off_diagonal = 0;
    for (int y = 0; y < view.buffer_height(); ++y)
      for (int x = 0; x < view.buffer_width(); ++x) {
        const Multiset& m = c.sets[size_t(y) * size_t(view.buffer_width()) + size_t(x)];
        bool ok = m.size() == size_t(n);
        if (ok) {
          // Sorted by depth bits = by depth (positive floats): quad i at 5 + i/8.
          for (int i = 0; i < n && ok; ++i) {
            ok = std::fabs(depth_of(m[size_t(i)]) - (5.0f + 0.125f * float(i))) < 1e-4f &&
                 id_flags_of(m[size_t(i)]) == (uint32_t(100 + i) | ssdf::kFrontFacingBit);
          }
        }
        if (!ok) {
          ++wrong;
          if (std::abs(x - y) > 2) ++wrong_off_diagonal;
        }
      }
    EXPECT_EQ(wrong_off_diagonal, 0u);
    if (mode == ABufferMode::StencilRouted) {
      EXPECT_EQ(c.stats.passes, (n + K - 1) / K);
      EXPECT_EQ(c.stats.samples_per_pass, K);
      // Honest reporting: exactly the wrong pixels are reported.
      EXPECT_EQ(c.stats.misrouted_pixels, wrong);
      if (c.stats.stencil_exact) { EXPECT_EQ(wrong, 0u); }
    } else {
      EXPECT_EQ(wrong, 0u);
      EXPECT_EQ(c.stats.fragments, uint64_t(n) * 64 * 64);
      EXPECT_EQ(c.stats.max_depth_complexity, uint32_t(n));
      EXPECT_EQ(c.stats.passes, mode == ABufferMode::TwoPass ? 2 : 1);
    }
    EXPECT_EQ(c.stats.dropped_fragments, 0u);
    EXPECT_EQ(c.stats.overflow_pixels, 0u);
  }
}

// More layers than an 8-bit stencil can route: 254 kept per pixel, the rest
// reported as dropped and the pixels as still overflowing — never silent.
// Single triangles larger than the view: every pixel fully covered.
TEST(ABuffer, StencilCapsAt254AndReportsTheRest) {
  ssdf::ViewParams view = ssdf::make_view(camera(16, 16));
  const float p[] = {-50, -50, 0, 50, -50, 0, 0, 60, 0};
  const uint32_t i3[] = {0, 1, 2};
  GpuMesh big(p, i3);
  std::vector<DrawItem> draws;
  for (int i = 0; i < 260; ++i)
    draws.push_back({&big, uint32_t(1 + i), glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.01f * float(i)))});
  ABuffer& ab = abuffer(ABufferMode::StencilRouted);
  FragmentBufferData d = ssdf::download_fragment_buffer(ab.capture(view, draws));
  const int K = stencil_samples();
  EXPECT_EQ(ab.stats().passes, (254 + K - 1) / K);
  EXPECT_EQ(ab.stats().fragments, 254u * 256u);
  EXPECT_EQ(ab.stats().dropped_fragments, 6u * 256u);
  EXPECT_EQ(ab.stats().overflow_pixels, 256u);
  EXPECT_EQ(ab.stats().misrouted_pixels, 0u);
  // The first 254 layers in draw order are the ones kept.
  std::vector<Multiset> sets = per_pixel(d);
  for (const Multiset& m : sets) {
    ASSERT_EQ(m.size(), 254u);
    uint32_t max_id = 0;
    for (uint64_t k : m) max_id = std::max(max_id, id_flags_of(k) & ssdf::kObjectIdMask);
    EXPECT_EQ(max_id, 254u);
  }
}

// ---------------------------------------------------------------- agreement

TEST(ABuffer, ModesAgreeOnRandomTriangles) {
  ssdf::Camera cam = camera(96, 80);
  ssdf::ViewParams view = ssdf::make_view(cam, 4);
  RandomScene s = random_triangles(150, 7);
  GpuMesh mesh(s.positions, s.indices);
  // Two objects over the same mesh (different ids, the second one moved).
  std::vector<DrawItem> draws = {{&mesh, 1, glm::mat4(1.0f)},
                                 {&mesh, 2, glm::rotate(glm::mat4(1.0f), 0.7f, glm::vec3(0.3f, 1.0f, 0.2f))}};
  Captured list = run(abuffer(ABufferMode::LinkedList), view, draws);
  Captured two = run(abuffer(ABufferMode::TwoPass), view, draws);
  Captured st = run(abuffer(ABufferMode::StencilRouted), view, draws);
  ASSERT_GT(two.stats.fragments, 15000u);             // a scene with real depth complexity
  ASSERT_GT(two.stats.max_depth_complexity, 8u);      // > K: several stencil passes
  size_t differ = 0;
  for (size_t p = 0; p < two.sets.size(); ++p)
    if (list.sets[p] != two.sets[p]) ++differ;
  EXPECT_EQ(differ, 0u) << "list and two-pass must agree on every pixel";
  EXPECT_EQ(list.stats.fragments, two.stats.fragments);

  std::vector<bool> edge0 = edge_pixels(view, s.positions, s.indices, draws[0].model, 1.5f);
  std::vector<bool> edge1 = edge_pixels(view, s.positions, s.indices, draws[1].model, 1.5f);
  size_t st_differ = 0, st_differ_interior = 0, edges = 0;
  for (size_t p = 0; p < two.sets.size(); ++p) {
    bool edge = edge0[p] || edge1[p];
    edges += edge;
    if (st.sets[p] != two.sets[p]) {
      ++st_differ;
      if (!edge) {
        ++st_differ_interior;
      }
    }
  }
  EXPECT_EQ(st_differ_interior, 0u) << "stencil routing must be exact on fully covered pixels";
  EXPECT_EQ(st.stats.misrouted_pixels, st_differ) << "every wrong pixel reported, no false alarm";
  EXPECT_LE(st_differ, edges);
  if (st.stats.stencil_exact) { EXPECT_EQ(st_differ, 0u); }
  // Passes run until the overflow query sees no pixel; partially covered
  // pixels (multisample rasterisation) may end it one pass early or late.
  int expected_passes = int((two.stats.max_depth_complexity + uint32_t(stencil_samples()) - 1) / uint32_t(stencil_samples()));
  if (st.stats.stencil_exact) {
    EXPECT_EQ(st.stats.passes, expected_passes);
  } else {
    EXPECT_NEAR(st.stats.passes, expected_passes, 1);
  }
  std::printf("[ abuffer ] %s\n[ abuffer ] random scene: %llu fragments, depth complexity %u, stencil %d passes, "
              "%zu of %zu edge pixels misrouted\n",
              abuffer(ABufferMode::StencilRouted).self_test_report().c_str(),
              (unsigned long long)two.stats.fragments, two.stats.max_depth_complexity, st.stats.passes, st_differ,
              edges);
}

// ---------------------------------------------------------------- pool growth, splits

TEST(ABuffer, ListPoolGrowsAndKeepsEveryFragment) {
  ssdf::Camera cam = camera(64, 64);
  ssdf::ViewParams view = ssdf::make_view(cam);
  RandomScene s = random_triangles(40, 11);
  GpuMesh mesh(s.positions, s.indices);
  std::vector<DrawItem> draws = {{&mesh, 5, glm::mat4(1.0f)}};
  ABufferOptions o;
  o.mode = ABufferMode::LinkedList;
  o.initial_pool_fragments = 1000;
  ABuffer small(ctx(), o);
  Captured grown = run(small, view, draws);
  Captured two = run(abuffer(ABufferMode::TwoPass), view, draws);
  ASSERT_GT(two.stats.fragments, 1500u);
  EXPECT_EQ(grown.stats.passes, 2) << "one overflowing pass, one re-draw into the grown pool";
  EXPECT_EQ(grown.stats.fragments, two.stats.fragments);
  EXPECT_EQ(grown.stats.dropped_fragments, 0u);
  EXPECT_TRUE(grown.sets == two.sets);
  // The grown pool is kept: the next frame needs one pass.
  Captured again = run(small, view, draws);
  EXPECT_EQ(again.stats.passes, 1);
  EXPECT_TRUE(again.sets == two.sets);
}

// A 64 KiB cap per SSBO forces the fragment buffer (8192 records per binding)
// and the node pool (4096 nodes per binding) over several bindings.
TEST(ABuffer, SplitsOverSeveralBindings) {
  ssdf::Camera cam = camera(32, 32);
  ssdf::ViewParams view = ssdf::make_view(cam);
  GpuMesh quad = quad_mesh(-20, -20, 20, 20);
  std::vector<DrawItem> draws;
  for (int i = 0; i < 12; ++i)
    draws.push_back({&quad, uint32_t(1 + i), glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -0.25f * float(i)))});
  Captured reference = run(abuffer(ABufferMode::TwoPass), view, draws);
  ASSERT_EQ(reference.stats.fragments, 12u * 32 * 32);
  for (ABufferMode mode : kModes) {
    SCOPED_TRACE(ssdf::to_string(mode));
    ABufferOptions o;
    o.mode = mode;
    o.initial_pool_fragments = 1000;
    o.max_binding_bytes = 64 * 1024;
    ABuffer split(ctx(), o);
    const ssdf::FragmentBuffer& fb = split.capture(view, draws);
    EXPECT_EQ(fb.fragments_per_binding, 8192u);
    EXPECT_EQ(fb.fragment_bindings, 2);
    Captured c;
    c.data = ssdf::download_fragment_buffer(fb);
    c.sets = per_pixel(c.data);
    size_t differ = 0, off_diagonal = 0;
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x)
        if (c.sets[size_t(y) * 32 + size_t(x)] != reference.sets[size_t(y) * 32 + size_t(x)]) {
          ++differ;
          off_diagonal += std::abs(x - y) > 2;
        }
    EXPECT_EQ(off_diagonal, 0u);
    if (mode == ABufferMode::StencilRouted) {
      EXPECT_EQ(split.stats().misrouted_pixels, differ);
      EXPECT_EQ(split.stats().passes, (12 + stencil_samples() - 1) / stencil_samples());
    } else {
      EXPECT_EQ(differ, 0u);
    }
    if (mode == ABufferMode::LinkedList) { EXPECT_EQ(split.stats().passes, 2); }
  }
}

// 1100 x 1000 pixels: the prefix sum runs three levels (1.1 M -> 1075 -> 2).
TEST(ABuffer, LargeBufferOffsetsAreExact) {
  ssdf::ViewParams view = ssdf::make_view(camera(1100, 1000));
  GpuMesh quad = quad_mesh(-20, -20, 20, 20);
  std::vector<DrawItem> draws = {{&quad, 1, glm::mat4(1.0f)},
                                 {&quad, 2, glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -1))}};
  for (ABufferMode mode : {ABufferMode::TwoPass, ABufferMode::LinkedList}) {
    SCOPED_TRACE(ssdf::to_string(mode));
    FragmentBufferData d = ssdf::download_fragment_buffer(abuffer(mode).capture(view, draws));
    ASSERT_EQ(d.offsets.size(), 1100u * 1000u + 1u);
    size_t bad = 0;
    for (size_t p = 0; p < d.offsets.size(); ++p) bad += d.offsets[p] != 2 * p;
    EXPECT_EQ(bad, 0u);
    EXPECT_EQ(abuffer(mode).stats().max_depth_complexity, 2u);
  }
}

// ---------------------------------------------------------------- visible surface

TEST_P(ModeTest, VisibleSurfaceIsTheNearestFragment) {
  ssdf::Camera cam = camera(64, 48);
  ssdf::ViewParams view = ssdf::make_view(cam, 3);
  RandomScene s = random_triangles(30, 3);
  GpuMesh mesh(s.positions, s.indices);
  std::vector<DrawItem> draws = {{&mesh, 9, glm::mat4(1.0f)},
                                 {&mesh, 10, glm::translate(glm::mat4(1.0f), glm::vec3(0.3f, -0.2f, 0.4f))}};
  Captured c = run(abuffer(GetParam()), view, draws);
  Captured reference = run(abuffer(ABufferMode::TwoPass), view, draws);
  const int w = view.buffer_width();
  size_t surface = 0;
  for (size_t p = 0; p < c.sets.size(); ++p) {
    float vd = c.data.visible_depth[p];
    uint32_t vid = c.data.visible_id[p];
    const Multiset& m = c.sets[p];
    // The visible pass is single-sample, like the exact modes; the stencil
    // mode's multisample capture may add or lose fragments on edge pixels
    // (reported as misrouted), so compare it only when nothing was.
    const bool exact = GetParam() != ABufferMode::StencilRouted || c.stats.misrouted_pixels == 0;
    if (vid != 0) {
      glm::vec3 n(c.data.visible_normal[p]);
      EXPECT_NEAR(glm::length(n), 1.0f, 1e-3f);
      glm::vec3 v = view.view_position(float(p % size_t(w)), float(p / size_t(w)), vd);
      EXPECT_LE(glm::dot(n, v), 1e-4f) << "normal must face the camera, pixel " << p;
    }
    if (vid != 0) ++surface;
    if (!exact) {
      // Same visible pass in every mode: bit-equal to the exact mode's.
      EXPECT_EQ(vd, reference.data.visible_depth[p]) << "pixel " << p;
      EXPECT_EQ(vid, reference.data.visible_id[p]) << "pixel " << p;
      continue;
    }
    if (m.empty()) {
      EXPECT_TRUE(std::isinf(vd) && vd > 0) << "pixel " << p;
      EXPECT_EQ(vid, 0u);
      continue;
    }
    // m is sorted by depth bits, i.e. by depth: m[0] is the nearest.
    float nearest = depth_of(m[0]);
    EXPECT_EQ(vd, nearest) << "pixel " << p;  // bit-equal: same interpolation in every pass
    bool unique = m.size() == 1 || depth_of(m[1]) != nearest;
    if (unique) { EXPECT_EQ(vid, id_flags_of(m[0]) & ssdf::kObjectIdMask) << "pixel " << p; }
  }
  EXPECT_GT(surface, c.sets.size() / 4);
}

TEST(ABuffer, VisibleNormalOfAFacingQuad) {
  ssdf::ViewParams view = ssdf::make_view(camera(32, 32));
  GpuMesh quad = quad_mesh(-20, -20, 20, 20);
  std::vector<DrawItem> draws = {{&quad, 1, glm::mat4(1.0f)}};
  ABuffer& ab = abuffer(ABufferMode::TwoPass);
  FragmentBufferData d = ssdf::download_fragment_buffer(ab.capture(view, draws));
  for (size_t p = 0; p < d.visible_normal.size(); ++p) {
    EXPECT_NEAR(d.visible_normal[p].z, 1.0f, 1e-4f);
    EXPECT_NEAR(d.visible_depth[p], 5.0f, 1e-4f);
    EXPECT_EQ(d.visible_id[p], 1u);
  }
}

// ---------------------------------------------------------------- guard band, facing

TEST_P(ModeTest, GuardBandCapturesAQuadJustOutsideTheView) {
  ssdf::Camera cam = camera(64, 64);
  // At depth 5 the view spans |x| <= 5 tan 30° = 2.89 m; the quad starts at 3.1 m.
  GpuMesh quad = quad_mesh(3.1f, -1.0f, 3.6f, 1.0f);
  std::vector<DrawItem> draws = {{&quad, 42, glm::mat4(1.0f)}};
  ABuffer& ab = abuffer(GetParam());
  ab.capture(ssdf::make_view(cam, 0), draws);
  EXPECT_EQ(ab.stats().fragments, 0u) << "outside the camera view";
  const int guard = 16;
  ssdf::ViewParams view = ssdf::make_view(cam, guard);
  FragmentBufferData d = ssdf::download_fragment_buffer(ab.capture(view, draws));
  EXPECT_GT(ab.stats().fragments, 100u);
  const int w = view.buffer_width();
  for (int y = 0; y < view.buffer_height(); ++y)
    for (int x = 0; x < w; ++x) {
      size_t p = size_t(y) * size_t(w) + size_t(x);
      uint32_t n = d.offsets[p + 1] - d.offsets[p];
      if (n == 0) continue;
      EXPECT_GE(x, guard + cam.width) << "only the right guard band sees the quad";
      EXPECT_NEAR(d.fragments[d.offsets[p]].depth, 5.0f, 1e-4f);
      EXPECT_EQ(d.visible_id[p], 42u);
    }
}

TEST_P(ModeTest, FrontFacingBitFollowsTheSideSeen) {
  GpuMesh quad = quad_mesh(-1, -1, 1, 1);  // counter-clockwise seen from +z
  std::vector<DrawItem> draws = {{&quad, 3, glm::mat4(1.0f)}};
  ABuffer& ab = abuffer(GetParam());
  for (float side : {5.0f, -5.0f}) {
    SCOPED_TRACE(side > 0 ? "front" : "back");
    FragmentBufferData d = ssdf::download_fragment_buffer(ab.capture(ssdf::make_view(camera(48, 48, {0, 0, side})), draws));
    ASSERT_GT(d.fragments.size(), 100u);
    for (const ssdf::Fragment& f : d.fragments) {
      EXPECT_EQ(f.id_flags & ssdf::kObjectIdMask, 3u);
      EXPECT_EQ((f.id_flags & ssdf::kFrontFacingBit) != 0, side > 0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Modes, ModeTest, ::testing::ValuesIn(kModes),
                         [](const ::testing::TestParamInfo<ABufferMode>& i) {
                           std::string s = ssdf::to_string(i.param);
                           s.erase(std::remove(s.begin(), s.end(), '-'), s.end());
                           return s;
                         });

// ---------------------------------------------------------------- contracts

TEST(ABuffer, StencilSelfTestReports) {
  ABuffer& ab = abuffer(ABufferMode::StencilRouted);
  EXPECT_NE(ab.self_test_report().find("self-test"), std::string::npos);
  std::printf("[ abuffer ] %s\n", ab.self_test_report().c_str());
  EXPECT_TRUE(abuffer(ABufferMode::LinkedList).self_test_report().empty());
}

TEST(ABuffer, RejectsBadInput) {
  (void)ctx();
  EXPECT_EQ(ssdf::abuffer_mode_from_string("two-pass"), ABufferMode::TwoPass);
  EXPECT_EQ(ssdf::abuffer_mode_from_string(ssdf::to_string(ABufferMode::StencilRouted)), ABufferMode::StencilRouted);
  EXPECT_THROW(ssdf::abuffer_mode_from_string("peeling"), std::invalid_argument);
  const float p[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const uint32_t bad[] = {0, 1, 3};
  EXPECT_THROW(GpuMesh(p, bad), std::invalid_argument);
  const uint32_t good[] = {0, 1, 2};
  GpuMesh mesh(p, good);
  std::vector<DrawItem> zero_id = {{&mesh, 0, glm::mat4(1.0f)}};
  EXPECT_THROW(abuffer(ABufferMode::TwoPass).capture(ssdf::make_view(camera(16, 16)), zero_id), std::invalid_argument);
  std::vector<DrawItem> no_mesh = {{nullptr, 1, glm::mat4(1.0f)}};
  EXPECT_THROW(abuffer(ABufferMode::TwoPass).capture(ssdf::make_view(camera(16, 16)), no_mesh), std::invalid_argument);
}

}  // namespace
