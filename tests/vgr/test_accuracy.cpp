// test_accuracy.cpp — image-space kernels vs the Embree geometric truth on a
// real third-party model: Khronos' 2CylinderEngine from Debian's
// assimp-testmodels, imported here into a temporary package (one object per
// glTF node: 67 parts, 110k triangles).
//
// What is checked (the bound is derived in ssdf/reference/accuracy.hpp and
// docs/eval/README.md):
//   * exact-image and grid never undershoot the truth (every fragment lies on
//     a true surface), and overshoot it by at most 2 pixel footprints at the
//     depth of the true closest point q* on all but a small, stated share of
//     pixels (the other surface seen at more than ~75° from its normal, or
//     features thinner than a pixel, which the lattice argument excludes);
//   * grid == exact-image (both exact over the same A-buffer);
//   * halton with refinement converges towards exact-image: the error is
//     non-increasing over frames and smaller after 8 frames than after 1.
// Pixels compared: the ray and the raster see the same visible object
// (silhouette pixels where they differ are skipped — the two sample the same
// pixel centre, so this is a handful of pixels on edges), and q* lies in the
// view frustum (a screen-space method cannot see geometry outside it; these
// pixels are counted and reported, not compared).
#include "ssdf/gl_test_context.hpp"

#include <data_tools/import.hpp>
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/abuffer.hpp>
#include <ssdf/reference/accuracy.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/row_order.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

namespace fs = std::filesystem;

namespace {

const fs::path kEngine = fs::path(SSDF_TESTMODELS_DIR) / "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";
constexpr int kRes = 160;
// The engine is ~743 x 273 x 268 units (glTF metres; evidently millimetres
// in the CAD source). D = 40 units, 5 % of its length (the paper's Sibenik
// used 2 m in a ~35 m nave); at 160^2 one pixel is ~4 units at the engine,
// so D spans about 10 pixels.
constexpr float kRadius = 40.0f;

struct Engine {
  fs::path dir;
  std::unique_ptr<vgr::Package> package;
  std::unique_ptr<vgr::SceneRenderer> renderer;
  ssdf::GroundTruthScene truth_scene;
  ssdf::Camera camera;
  // The same chunks once more for an A-buffer capture of our own: the
  // renderer returns no visible depth, and the test needs it to tell
  // whether raster and ray found the same visible point.
  std::vector<ssdf::GpuMesh> meshes;
  std::vector<ssdf::DrawItem> draws;
  ~Engine() {
    draws.clear();
    meshes.clear();
    renderer.reset();
    package.reset();
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

Engine& engine() {
  static std::unique_ptr<Engine> e = [] {
    auto en = std::make_unique<Engine>();
    en->dir = fs::temp_directory_path() / ("ssdf_test_accuracy_" + std::to_string(::getpid()));
    std::error_code ec;
    fs::remove_all(en->dir, ec);
    data_tools::import_files({kEngine}, en->dir, data_tools::ImportOptions{});
    en->package = std::make_unique<vgr::Package>(vgr::Package::open(en->dir));
    en->renderer = std::make_unique<vgr::SceneRenderer>(*en->package, ssdf_test::gl_context());
    const vgr::Manifest& m = en->package->manifest();
    for (const vgr::ChunkInfo& c : m.chunks) {
      vgr::ChunkMesh mesh = en->package->load_chunk(c.index);
      en->truth_scene.add_mesh(c.object_id, mesh.positions, mesh.indices, m.objects[c.object_id - 1].transform);
      en->meshes.emplace_back(mesh.positions, mesh.indices);
    }
    en->truth_scene.commit();
    for (const vgr::ChunkInfo& c : m.chunks)
      en->draws.push_back({&en->meshes[c.index], c.object_id, m.objects[c.object_id - 1].transform});
    // The camera frames the bounding sphere from an oblique direction
    // (the same construction as bench/eval_accuracy.cpp).
    const glm::vec3 c = 0.5f * (m.bounds.min + m.bounds.max);
    const float r = 0.5f * glm::length(m.bounds.max - m.bounds.min);
    ssdf::Camera& cam = en->camera;
    cam.fov_y_deg = 45.0f;
    const float dist = r / std::sin(glm::radians(cam.fov_y_deg) * 0.5f) * 0.7f;  // crops the ends: some q* leave the view
    cam.target = c;
    cam.position = c + dist * glm::normalize(glm::vec3(0.8f, 0.55f, 1.0f));
    cam.near = (dist - r) * 0.5f;
    cam.far = (dist + r) * 2.0f;
    cam.width = cam.height = kRes;
    return en;
  }();
  return *e;
}

// Linear view depth of the raster's visible surface, file row order.
std::vector<float> raster_visible_depth(const ssdf::ViewParams& view) {
  ssdf::ABuffer ab(ssdf_test::gl_context());
  ssdf::FragmentBufferData d = ssdf::download_fragment_buffer(ab.capture(view, engine().draws));
  ssdf::flip_rows(d.visible_depth, view.width, view.height);
  return d.visible_depth;
}

vgr::RenderResult render(ssdf::KernelType kernel, bool truth, int samples = 1, int frames = 1,
                         bool subpixel = false) {
  vgr::RenderRequest r;
  r.camera = engine().camera;
  r.params.kernel = kernel;
  r.params.subpixel = subpixel;
  r.params.radius_m = kRadius;
  r.params.samples = samples;
  r.frames = frames;
  r.groundtruth = truth;
  return engine().renderer->render(r);
}

}  // namespace

TEST(Accuracy, ExactImageAndGridWithinPixelFootprintBoundOfEmbreeTruth) {
  ASSERT_TRUE(fs::exists(kEngine)) << kEngine << " missing (Debian package assimp-testmodels)";
  Engine& en = engine();
  const ssdf::ViewParams view = ssdf::make_view(en.camera);
  vgr::RenderResult truth = render(ssdf::KernelType::Grid, true);
  vgr::RenderResult exact = render(ssdf::KernelType::ExactImage, false);
  vgr::RenderResult grid = render(ssdf::KernelType::Grid, false);
  ssdf::TruthGeometry geom = ssdf::analyse_truth(en.truth_scene, view, kRadius);

  // The geometry the bound is stated for: the reconstruction through the
  // camera reproduces the traced hits, and the harness' truth agrees with
  // the renderer's (same Embree queries).
  EXPECT_LT(geom.max_reconstruction_error_m, 1e-3f * kRadius);
  for (size_t i = 0; i < truth.distance.size(); ++i) {
    ASSERT_EQ(truth.visible_id[i], geom.visible_id[i]) << "pixel " << i;
    if (std::isfinite(truth.distance[i])) {
      ASSERT_NEAR(truth.distance[i], geom.closest_distance[i], 1e-4f * kRadius) << "pixel " << i;
    }
  }

  // Same visible point: same object and same depth. Where the pixel centre
  // falls on a crack or an edge of the visible mesh, the ray (Embree's
  // epsilon) and the raster (top-left rule) can see different layers of the
  // same object; those pixels are excluded and counted.
  const std::vector<float> zr = raster_visible_depth(view);
  uint64_t layer_mismatch = 0;
  std::vector<uint32_t> same_point = truth.visible_id;
  for (size_t i = 0; i < zr.size(); ++i)
    if (same_point[i] != 0 && std::fabs(zr[i] - geom.visible_depth[i]) > 1e-5f * geom.visible_depth[i] + 1e-4f) {
      same_point[i] = 0;
      ++layer_mismatch;
    }

  ssdf::CompareOptions opt;
  opt.radius_m = kRadius;
  opt.bound_footprints = 2.0f;
  opt.exclude_out_of_view = true;
  for (const vgr::RenderResult* r : {&exact, &grid}) {
    const char* name = r == &exact ? "exact-image" : "grid";
    ssdf::CompareMetrics m = ssdf::compare(r->distance, r->visible_id, truth.distance, same_point, &geom, opt);
    uint64_t silhouette = 0, surface = 0;
    for (size_t i = 0; i < truth.visible_id.size(); ++i) {
      if (truth.visible_id[i] != 0 || r->visible_id[i] != 0) ++surface;
      if (truth.visible_id[i] != r->visible_id[i]) ++silhouette;
    }
    std::printf("[%s] %llu pixels where raster and ray see the same object at different depths (skipped)\n", name,
                (unsigned long long)layer_mismatch);
    EXPECT_LT(double(layer_mismatch), 0.005 * double(surface)) << name;
    const double within = double(m.within_bound) / double(std::max<uint64_t>(1, m.finite_truth));
    std::printf("[%s] %llu surface pixels, %llu silhouette mismatches skipped, %llu with q* outside the view skipped; "
                "%llu compared, %llu with truth < D: mean rel %.2f %%, within 2 fp %.2f %%, p99 excess %.2f fp, max "
                "%.2f fp, below truth %llu, false clears %llu (%llu beyond 2 fp)\n",
                name, (unsigned long long)surface, (unsigned long long)silhouette,
                (unsigned long long)m.out_of_view, (unsigned long long)m.compared,
                (unsigned long long)m.finite_truth, 100 * m.mean_rel, 100 * within, m.p99_excess_fp,
                m.max_excess_fp, (unsigned long long)m.under_truth, (unsigned long long)m.false_clears,
                (unsigned long long)m.false_clears_beyond_margin);
    EXPECT_GT(m.finite_truth, 2000u) << name << ": too few pixels near another part to test anything";
    // Silhouette disagreements are edge pixels only: a small share.
    EXPECT_LT(double(silhouette), 0.02 * double(surface)) << name;
    // Never below the truth: the image-space minimum runs over true surface points.
    EXPECT_EQ(m.under_truth, 0u) << name;
    // Above it by at most 2 footprints at q* on (almost) every pixel.
    EXPECT_GE(within, 0.98) << name;
    EXPECT_LE(m.false_clears_beyond_margin, m.finite_truth / 200) << name;
  }
  // The sub-pixel refinement (on by default; tests/ssdf/test_subpixel.cpp
  // checks it on analytic scenes): never above the unrefined result, and
  // below the truth only by the concave-curvature allowance of
  // kernel_subpixel.comp, on a small share of pixels.
  for (ssdf::KernelType k : {ssdf::KernelType::ExactImage, ssdf::KernelType::Grid}) {
    const vgr::RenderResult& raw = k == ssdf::KernelType::Grid ? grid : exact;
    vgr::RenderResult sub = render(k, false, 1, 1, true);
    ssdf::CompareMetrics m0 = ssdf::compare(raw.distance, raw.visible_id, truth.distance, same_point, &geom, opt);
    ssdf::CompareMetrics m1 = ssdf::compare(sub.distance, sub.visible_id, truth.distance, same_point, &geom, opt);
    uint64_t above = 0, under = 0;
    float worst_fp = 0;
    for (size_t i = 0; i < sub.distance.size(); ++i) {
      const float a = raw.distance[i], b = sub.distance[i];
      if (std::isfinite(a) && !(b <= a)) ++above;
      const float t = truth.distance[i];
      if (same_point[i] == 0 || !std::isfinite(t) || !std::isfinite(b) || !geom.closest_in_view[i]) continue;
      const float u = (t - b) / geom.footprint_m[i];
      if (t - b > 1e-4f + 1e-5f * geom.visible_depth[i]) {
        ++under;
        worst_fp = std::max(worst_fp, u);
      }
    }
    std::printf("[%s + sub-pixel] mean rel %.2f %% (unrefined %.2f %%), p95 %.2f %% (%.2f %%), within 2 fp %.2f %%, "
                "below truth %llu pixels (worst %.3f fp), above unrefined %llu\n",
                ssdf::to_string(k), 100 * m1.mean_rel, 100 * m0.mean_rel, 100 * m1.p95_rel, 100 * m0.p95_rel,
                100.0 * double(m1.within_bound) / double(std::max<uint64_t>(1, m1.finite_truth)),
                (unsigned long long)under, double(worst_fp), (unsigned long long)above);
    EXPECT_EQ(above, 0u);
    EXPECT_LT(m1.mean_rel, m0.mean_rel);
    EXPECT_LE(under, m1.finite_truth / 1000 + 1);
    EXPECT_LE(worst_fp, 0.25f);  // measured 0.019 fp at 160^2 (3 pixels)
  }

  // grid is exact over the A-buffer: the same numbers as exact-image.
  size_t differ = 0;
  for (size_t i = 0; i < exact.distance.size(); ++i) {
    const float a = exact.distance[i], b = grid.distance[i];
    if (std::isnan(a) != std::isnan(b) || std::isinf(a) != std::isinf(b) ||
        (std::isfinite(a) && std::fabs(a - b) > 1e-5f * kRadius))
      ++differ;
  }
  EXPECT_EQ(differ, 0u);
}

TEST(Accuracy, HaltonRefinementConvergesTowardsExactImage) {
  ASSERT_TRUE(fs::exists(kEngine)) << kEngine << " missing (Debian package assimp-testmodels)";
  Engine& en = engine();
  const ssdf::ViewParams view = ssdf::make_view(en.camera);
  vgr::RenderResult truth = render(ssdf::KernelType::Grid, true);
  vgr::RenderResult exact = render(ssdf::KernelType::ExactImage, false);
  ssdf::TruthGeometry geom = ssdf::analyse_truth(en.truth_scene, view, kRadius);
  ssdf::CompareOptions opt;
  opt.radius_m = kRadius;
  double prev_exact = INFINITY, prev_truth = INFINITY, first_exact = 0, first_truth = 0;
  for (int frames : {1, 2, 4, 8}) {
    vgr::RenderResult h = render(ssdf::KernelType::Halton, false, 4, frames);
    ssdf::CompareMetrics ve = ssdf::compare(h.distance, h.visible_id, exact.distance, exact.visible_id, nullptr, opt);
    ssdf::CompareMetrics vt = ssdf::compare(h.distance, h.visible_id, truth.distance, truth.visible_id, &geom, opt);
    std::printf("[halton 4 x %d frames] mean rel vs exact-image %.3f %%, vs truth %.3f %%\n", frames,
                100 * ve.mean_rel, 100 * vt.mean_rel);
    // Sampling kernels are upper bounds of exact-image.
    for (size_t i = 0; i < h.distance.size(); ++i)
      if (std::isfinite(exact.distance[i]) && h.visible_id[i] == exact.visible_id[i]) {
        ASSERT_GE(h.distance[i], exact.distance[i] - 1e-5f * kRadius) << "pixel " << i << ", " << frames << " frames";
      }
    EXPECT_LE(ve.mean_rel, prev_exact + 1e-12) << frames << " frames";
    EXPECT_LE(vt.mean_rel, prev_truth + 1e-12) << frames << " frames";
    if (frames == 1) {
      first_exact = ve.mean_rel;
      first_truth = vt.mean_rel;
    }
    prev_exact = ve.mean_rel;
    prev_truth = vt.mean_rel;
  }
  EXPECT_GT(first_exact, 0.0) << "4 samples should not already be exact";
  EXPECT_LT(prev_exact, 0.5 * first_exact);
  EXPECT_LT(prev_truth, first_truth);
}

