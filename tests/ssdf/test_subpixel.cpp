// test_subpixel.cpp — the sub-pixel surface refinement of exact-image and
// grid (KernelParams::subpixel, shaders/kernel_subpixel.comp) through the
// real path: triangle meshes captured by the A-buffer (two-pass mode) on
// llvmpipe, kernels on the GPU, the Embree truth (ssdf/reference/groundtruth.hpp) over
// the same triangles. Low resolutions, so a pixel footprint is large and
// the unrefined error is large.
//
// Checked on every pixel where raster and ray see the same visible point:
//   * refined <= unrefined (same NaN / clear pattern otherwise);
//   * refined >= truth - float tolerance (planes and a convex sphere: the
//     curvature allowance of kernel_subpixel.comp is zero for convex
//     surfaces, so only rounding remains);
//   * tilted parallel planes: refined == the analytic gap to float
//     precision, where the unrefined error is several percent;
//   * a depth step inside one object (two parallel quads of the same id):
//     no triangle bridges the step (a bridge would come nearer than the
//     truth for the probe object sitting in the step);
//   * grid == exact-image bit for bit, distance, id and witness point, with
//     the refinement on and off; the witness point is at the distance.
#include "gl_test_context.hpp"
#include "test_meshes.hpp"

#include <ssdf/abuffer.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/kernels.hpp>

#include <gtest/gtest.h>
#include <glm/glm.hpp>
#include <glm/gtc/constants.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

using namespace ssdf;

namespace {

struct Mesh : ssdf_test::MeshBuilder {
  uint32_t id = 1;
};

// GL objects live in function statics created after the shared context
// (so they are destroyed before it).
ABuffer& abuffer() {
  ssdf_test::gl_context();
  static ABuffer ab(ssdf_test::gl_context(), ABufferOptions{ABufferMode::TwoPass});
  return ab;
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

struct Scene {
  std::vector<Mesh> meshes;
  ViewParams view;
  std::vector<std::unique_ptr<GpuMesh>> gpu;
  FragmentBufferData cpu;  // the captured buffer (visible depth and ids)
  GroundTruthImage truth;
  float radius = 1.0f;

  void capture_and_truth() {
    std::vector<DrawItem> draws;
    GroundTruthScene gt(2);
    for (const Mesh& m : meshes) {
      gpu.push_back(std::make_unique<GpuMesh>(m.pos, m.idx));
      draws.push_back({gpu.back().get(), m.id, glm::mat4(1.0f)});
      gt.add_mesh(m.id, m.pos, m.idx);
    }
    abuffer().capture(view, draws);
    cpu = download_fragment_buffer(abuffer().result());
    gt.commit();
    KernelParams p;
    p.kernel = KernelType::ExactImage;
    p.radius_m = radius;
    truth = gt.render(view, p, 2);
  }
  Output run(KernelType k, bool subpixel) const {
    KernelParams p;
    p.kernel = k;
    p.radius_m = radius;
    p.subpixel = subpixel;
    kernels().run(abuffer().result(), view, p, false);
    return {kernels().read_distance(), kernels().read_nearest_id(), kernels().read_nearest_point(), kernels().stats()};
  }
  // Raster and ray see the same visible point (same object, same depth).
  bool comparable(size_t o) const {
    int x = int(o % size_t(view.width)), y = int(o / size_t(view.width));
    size_t b = size_t(y + view.guard_px) * size_t(view.buffer_width()) + size_t(x + view.guard_px);
    float zr = cpu.visible_depth[b], zt = truth.visible_depth[o];
    return cpu.visible_id[b] != 0 && cpu.visible_id[b] == truth.visible_id[o] &&
           std::fabs(zr - zt) <= 1e-4f * zt;
  }
  glm::vec3 visible_point(size_t o) const {
    int x = int(o % size_t(view.width)), y = int(o / size_t(view.width));
    size_t b = size_t(y + view.guard_px) * size_t(view.buffer_width()) + size_t(x + view.guard_px);
    return view.view_position(float(x + view.guard_px), float(y + view.guard_px), cpu.visible_depth[b]);
  }
};

bool same_bits(float a, float b) { return std::memcmp(&a, &b, 4) == 0; }

// Float tolerance of a distance computed from view-space points at depth z.
float rounding(float z, float d) { return 2e-6f * z + 2e-6f * d + 1e-6f; }

struct Summary {
  int compared = 0, finite = 0, refined_lower = 0, above_unrefined = 0, below_truth = 0, pattern = 0;
  double err_raw = 0, err_sub = 0;  // sums of relative errors vs truth over finite truth
  float worst_under = 0;
};

// The common checks of every scene: refined <= unrefined, refined >= truth.
Summary check_bounds(const Scene& s, const Output& raw, const Output& sub) {
  Summary m;
  for (size_t o = 0; o < raw.d.size(); ++o) {
    const float r = raw.d[o], f = sub.d[o];
    bool same_kind = (std::isnan(r) && std::isnan(f)) || (std::isinf(r) && std::isinf(f)) ||
                     (std::isfinite(r) && std::isfinite(f));
    if (!same_kind) {
      if (++m.pattern <= 3) ADD_FAILURE() << "pixel " << o << ": unrefined " << r << ", refined " << f;
      continue;
    }
    if (std::isfinite(r)) {
      if (!(f <= r) && ++m.above_unrefined <= 3) ADD_FAILURE() << "pixel " << o << ": refined " << f << " > " << r;
      if (f < r) ++m.refined_lower;
      EXPECT_EQ(raw.id[o], sub.id[o]) << "pixel " << o << ": the refinement keeps nearest_id";
      // The witness is a point at the reported distance.
      glm::vec3 p = s.visible_point(o);
      EXPECT_NEAR(glm::length(sub.witness[o] - p), f, 1e-5f * (1.0f + -p.z)) << "pixel " << o;
    }
    if (!s.comparable(o)) continue;
    ++m.compared;
    const float t = s.truth.distance[o];
    if (!std::isfinite(t) || !std::isfinite(f)) continue;
    ++m.finite;
    float under = t - f, tol = rounding(s.truth.visible_depth[o], t);
    if (under > tol) {
      m.worst_under = std::max(m.worst_under, under);
      if (++m.below_truth <= 5)
        ADD_FAILURE() << "pixel " << o % size_t(s.view.width) << "," << o / size_t(s.view.width) << ": refined " << f
                      << " below the truth " << t << " by " << under << " (unrefined " << r << ")";
    }
    m.err_raw += std::fabs(r - t) / t;
    m.err_sub += std::fabs(f - t) / t;
  }
  EXPECT_EQ(m.pattern, 0);
  EXPECT_EQ(m.above_unrefined, 0);
  EXPECT_EQ(m.below_truth, 0) << "worst undershoot " << m.worst_under;
  return m;
}

// grid == exact-image bit for bit (distance, id, witness), refinement on and off.
void expect_grid_equals_exact(const Scene& s) {
  for (bool sub : {false, true}) {
    Output ex = s.run(KernelType::ExactImage, sub), gr = s.run(KernelType::Grid, sub);
    int bad = 0;
    for (size_t o = 0; o < ex.d.size(); ++o) {
      bool eq = same_bits(ex.d[o], gr.d[o]) && ex.id[o] == gr.id[o];
      if (std::isfinite(ex.d[o]))
        for (int c = 0; c < 3; ++c) eq = eq && same_bits(ex.witness[o][c], gr.witness[o][c]);
      if (!eq && ++bad <= 3)
        ADD_FAILURE() << "subpixel " << sub << " pixel " << o << ": exact " << ex.d[o] << " id " << ex.id[o]
                      << ", grid " << gr.d[o] << " id " << gr.id[o];
    }
    EXPECT_EQ(bad, 0) << "subpixel " << sub;
  }
}

}  // namespace

// Two parallel quads 0.05 m apart, tilted 50 degrees about the view's x
// axis, 32^2 pixels (footprint ~0.1 m): on the small front quad the truth is
// the gap everywhere; the fragments of the back quad sample it on a lattice
// of ~0.1 x 0.17 m, so the unrefined distance is off by tens of percent.
// (Pixels of the back quad, whose nearest point is on the front quad's
// boundary, are only checked for the bounds: the true edge lies up to a
// pixel beyond the last fragment, where no fragment mesh reaches.)
TEST(Subpixel, TiltedParallelPlanesExact) {
 for (float axis_deg : {0.0f, 45.0f}) {
  Scene s;
  s.radius = 1.0f;
  s.view = make_view(camera({0, 0, 3}, {0, 0, 0}, 32));
  const float gap = 0.05f, tilt = glm::radians(50.0f);
  // Tilt axis along the image x axis (rectangular fragment lattice on the
  // back quad) or the diagonal (a sheared lattice).
  const float ax = glm::radians(axis_deg);
  const glm::vec3 u(std::cos(ax), std::sin(ax), 0.0f), w(-std::sin(ax), std::cos(ax), 0.0f);
  const glm::vec3 n = std::sin(tilt) * w + std::cos(tilt) * glm::vec3(0, 0, 1), v = glm::cross(n, u);
  Mesh a, b;
  a.id = 1;
  a.quad(-0.8f * u - 0.8f * v, 1.6f * u, 1.6f * v);
  b.id = 2;
  b.quad(-gap * n - 4.0f * u - 4.0f * v, 8.0f * u, 8.0f * v);
  s.meshes = {a, b};
  s.capture_and_truth();
  Output raw = s.run(KernelType::Grid, false), sub = s.run(KernelType::Grid, true);
  EXPECT_TRUE(sub.stats.subpixel);
  EXPECT_FALSE(raw.stats.subpixel);
  Summary m = check_bounds(s, raw, sub);

  // Front-quad pixels at least 2 pixels from the image border: exact gap.
  int on_a = 0, exact = 0;
  double raw_err = 0, sub_err = 0;
  for (size_t o = 0; o < sub.d.size(); ++o) {
    int x = int(o % 32), y = int(o / 32);
    if (!s.comparable(o) || s.truth.visible_id[o] != 1 || x < 2 || y < 2 || x > 29 || y > 29) continue;
    ++on_a;
    raw_err += (raw.d[o] - gap) / gap;
    sub_err += std::fabs(sub.d[o] - gap) / gap;
    if (std::fabs(sub.d[o] - gap) <= 1e-5f) ++exact;
    else if (on_a - exact <= 3)
      ADD_FAILURE() << "pixel " << x << "," << y << ": refined " << sub.d[o] << " vs gap " << gap << " (unrefined "
                    << raw.d[o] << ")";
  }
  std::printf("[ tilted planes, axis %.0f deg ] %d front-quad pixels: mean rel. error unrefined %.3f %%, refined %.5f %%; "
              "all compared pixels (%d, %d finite): %.3f %% -> %.3f %%, %d lowered\n",
              double(axis_deg), on_a, 100 * raw_err / on_a, 100 * sub_err / on_a, m.compared, m.finite, 100 * m.err_raw / m.finite,
              100 * m.err_sub / m.finite, m.refined_lower);
  EXPECT_GT(on_a, 100);
  EXPECT_EQ(exact, on_a);
  EXPECT_GT(raw_err / on_a, 0.1) << "the scene must make the unrefined error large";
  EXPECT_LT(sub_err, 1e-3 * raw_err);
  EXPECT_LT(m.err_sub, m.err_raw);
  expect_grid_equals_exact(s);
 }
}

// A tessellated sphere above a plane at 48^2: the truth (Embree, same
// triangles) is never undercut — the sphere is convex, chords lie inside
// it. On the sphere's pixels (nearest point on the plane, seen at ~65°) the
// refined distance is the truth; on the plane's pixels the nearest sphere
// point lies near the sphere's silhouette as seen from this camera, where
// the sheet is too steep for the continuity tests and d_img mostly stays.
TEST(Subpixel, SphereAbovePlaneNeverBelowTruth) {
  Scene s;
  s.radius = 1.0f;
  s.view = make_view(camera({0.3f, 1.6f, 3.0f}, {0, 0.3f, 0}, 48));
  Mesh ground, ball;
  ground.id = 1;
  ground.quad({-6, 0, 6}, {12, 0, 0}, {0, 0, -12});
  ball.id = 2;
  ball.uv_sphere({0, 0.5f, 0}, 0.35f, 24, 48);
  s.meshes = {ground, ball};
  s.capture_and_truth();
  Output raw = s.run(KernelType::ExactImage, false), sub = s.run(KernelType::ExactImage, true);
  Summary m = check_bounds(s, raw, sub);
  std::printf("[ sphere/plane ] %d compared, %d finite: mean rel. error unrefined %.3f %%, refined %.3f %%; %d lowered; "
              "pass %.1f ms of %.1f ms\n",
              m.compared, m.finite, 100 * m.err_raw / m.finite, 100 * m.err_sub / m.finite, m.refined_lower,
              sub.stats.subpixel_ms, sub.stats.ms);
  int on_ball = 0, ball_exact = 0;
  double ball_raw = 0, ball_sub = 0;
  for (size_t o = 0; o < sub.d.size(); ++o) {
    const float t = s.truth.distance[o];
    if (!s.comparable(o) || s.truth.visible_id[o] != 2 || !std::isfinite(t)) continue;
    ++on_ball;
    ball_raw += (raw.d[o] - t) / t;
    ball_sub += (sub.d[o] - t) / t;
    if (sub.d[o] - t <= 1e-5f * (1.0f + t)) ++ball_exact;
  }
  std::printf("[ sphere/plane ] sphere pixels: %d, %d refined to the truth; mean rel. error %.3f %% -> %.5f %%\n",
              on_ball, ball_exact, 100 * ball_raw / on_ball, 100 * ball_sub / on_ball);
  EXPECT_GT(on_ball, 50);
  EXPECT_GE(ball_exact, 0.95 * on_ball);
  EXPECT_LT(ball_sub, 0.01 * ball_raw);
  EXPECT_GT(m.finite, 300);
  EXPECT_EQ(sub.stats.subpixel_examined, uint64_t(std::count_if(raw.d.begin(), raw.d.end(),
                                                                [](float d) { return std::isfinite(d); })));
  EXPECT_EQ(sub.stats.subpixel_refined, uint64_t(m.refined_lower));
  EXPECT_LT(m.err_sub, m.err_raw);
  expect_grid_equals_exact(s);
}

// One object made of two parallel quads facing the camera, the left one at
// depth 3 and the right one `step` behind it, meeting in screen space at the
// image centre; a probe quad (object 1) sits in the step, half-way between
// the two depths, right of the seam. Its truth is step/2 (the back quad
// behind it). A triangle bridging the step (front quad's last column to the
// back quad's first) would pass within ~0.4 step of the probe: refined below
// the truth. Steps of 2 and 6 footprints: the first is inside the plain
// depth-continuity tolerance (4 fp), so only the kink test can reject it.
TEST(Subpixel, NoBridgeAcrossDepthStep) {
  for (float step_fp : {2.0f, 6.0f}) {
    Scene s;
    s.radius = 1.0f;
    s.view = make_view(camera({0, 0, 3}, {0, 0, 0}, 32));
    const float fp = 2.0f * 3.0f * s.view.tan_half_fov_y / 32.0f;
    const float step = step_fp * fp;
    Mesh b, probe;
    b.id = 2;
    b.quad({-3, -3, 0}, {3, 0, 0}, {0, 6, 0});        // x in [-3, 0], z = 0
    b.quad({0, -3, -step}, {3, 0, 0}, {0, 6, 0});     // x in [0, 3], z = -step
    probe.id = 1;
    probe.quad({0.01f, -0.5f, -0.5f * step}, {0.5f, 0, 0}, {0, 1.0f, 0});
    s.meshes = {b, probe};
    s.capture_and_truth();
    Output raw = s.run(KernelType::Grid, false), sub = s.run(KernelType::Grid, true);
    Summary m = check_bounds(s, raw, sub);
    // The probe's pixels next to the seam were compared (else the test
    // would prove nothing).
    int seam = 0;
    for (size_t o = 0; o < sub.d.size(); ++o)
      if (int(o % 32) == 16 && s.comparable(o) && s.truth.visible_id[o] == 1) ++seam;
    std::printf("[ depth step %.0f fp ] %d compared (%d probe pixels at the seam), %d lowered, mean rel. error "
                "%.3f %% -> %.3f %%\n",
                double(step_fp), m.compared, seam, m.refined_lower, 100 * m.err_raw / std::max(1, m.finite),
                100 * m.err_sub / std::max(1, m.finite));
    EXPECT_GE(seam, 5) << "step " << step_fp;
    expect_grid_equals_exact(s);
  }
}

// The pass always runs with the full loop budget: results do not depend on
// set_iteration_budget (which only splits the kernels into passes).
TEST(Subpixel, IndependentOfIterationBudget) {
  Scene s;
  s.radius = 0.6f;
  s.view = make_view(camera({0.3f, 1.6f, 3.0f}, {0, 0.3f, 0}, 24));
  Mesh ground, ball;
  ground.id = 1;
  ground.quad({-6, 0, 6}, {12, 0, 0}, {0, 0, -12});
  ball.id = 2;
  ball.uv_sphere({0, 0.5f, 0}, 0.35f, 12, 24);
  s.meshes = {ground, ball};
  s.capture_and_truth();
  Output a = s.run(KernelType::Grid, true);
  kernels().set_iteration_budget(7);
  Output b = s.run(KernelType::Grid, true);
  kernels().set_iteration_budget(60000);
  EXPECT_GT(b.stats.passes, 1);
  EXPECT_GT(a.stats.subpixel_refined, 0u);
  for (size_t o = 0; o < a.d.size(); ++o) EXPECT_TRUE(same_bits(a.d[o], b.d[o])) << o;
}
