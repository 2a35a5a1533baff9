// The ray-cast capture (vgr/src/ray_capture.hpp, docs/architecture.md §11)
// against the rasterised A-buffer: the same fragments at pixel centres
// (apart from edge pixels, where GL's fill rule and Embree's watertight test
// may differ), and distance images within one pixel footprint, through
// SceneRenderer, for static, moved, mirrored and deformable objects.
#include "../../vgr/src/ray_capture.hpp"
#include "../../vgr/src/ray_scene.hpp"
#include "ssdf/gl_test_context.hpp"
#include "vgr_test_scenes.hpp"

#include <vgr/scene_state.hpp>

#include <ssdf/abuffer.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/reference/groundtruth.hpp>
#include <ssdf/row_order.hpp>

#include <nlohmann/json.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace {

using namespace vgr_test;

struct Mesh {
  uint32_t object_id;
  std::vector<float> positions;
  std::vector<uint32_t> indices;
  glm::mat4 model{1.0f};
};

// Per pixel, the fragments sorted by (id_flags, depth).
std::vector<std::vector<ssdf::Fragment>> per_pixel(const ssdf::FragmentBufferData& d) {
  std::vector<std::vector<ssdf::Fragment>> out(size_t(d.width) * size_t(d.height));
  for (size_t p = 0; p < out.size(); ++p) {
    out[p].assign(d.fragments.begin() + d.offsets[p], d.fragments.begin() + d.offsets[p + 1]);
    std::sort(out[p].begin(), out[p].end(), [](const ssdf::Fragment& a, const ssdf::Fragment& b) {
      return a.id_flags != b.id_flags ? a.id_flags < b.id_flags : a.depth < b.depth;
    });
  }
  return out;
}

struct Comparison {
  size_t pixels = 0, differing = 0, fragments_raster = 0, fragments_rays = 0;
  float worst_rel_depth = 0.0f;  // over pixels with equal fragment sets
  size_t visible_id_differs = 0;
};

Comparison compare(const ssdf::FragmentBufferData& raster, const ssdf::FragmentBufferData& rays) {
  Comparison c;
  auto a = per_pixel(raster), b = per_pixel(rays);
  c.pixels = a.size();
  c.fragments_raster = raster.fragments.size();
  c.fragments_rays = rays.fragments.size();
  for (size_t p = 0; p < a.size(); ++p) {
    bool same = a[p].size() == b[p].size();
    for (size_t k = 0; same && k < a[p].size(); ++k) same = a[p][k].id_flags == b[p][k].id_flags;
    if (!same) {
      ++c.differing;
      continue;
    }
    for (size_t k = 0; k < a[p].size(); ++k)
      c.worst_rel_depth = std::max(c.worst_rel_depth, std::abs(a[p][k].depth - b[p][k].depth) / a[p][k].depth);
    if (raster.visible_id[p] != rays.visible_id[p]) ++c.visible_id_differs;
  }
  return c;
}

// Both captures of the same meshes and view: the raster one through
// ssdf::ABuffer (two-pass), the ray one through RayScene + ray_capture.
std::pair<ssdf::FragmentBufferData, ssdf::FragmentBufferData> capture_both(const std::vector<Mesh>& meshes,
                                                                           const ssdf::ViewParams& view) {
  const ssdf::GlContext& ctx = ssdf_test::gl_context();  // current before any GL object
  std::vector<ssdf::GpuMesh> gpu;
  gpu.reserve(meshes.size());
  for (const Mesh& m : meshes) gpu.emplace_back(m.positions, m.indices);
  std::vector<ssdf::DrawItem> draws;
  for (size_t i = 0; i < meshes.size(); ++i) draws.push_back({&gpu[i], meshes[i].object_id, meshes[i].model});
  ssdf::ABufferOptions opt;
  opt.mode = ssdf::ABufferMode::TwoPass;
  ssdf::ABuffer abuffer(ctx, opt);
  ssdf::FragmentBufferData raster = ssdf::download_fragment_buffer(abuffer.capture(view, draws));

  vgr::RayScene scene(64ull << 20);
  vgr::RaySceneStats rs;
  scene.begin_frame();
  std::vector<vgr::UnitGeometry> geo;
  for (size_t i = 0; i < meshes.size(); ++i) geo.push_back({uint32_t(i), meshes[i].positions, meshes[i].indices});
  scene.build(geo, rs);
  std::vector<vgr::RayInstance> inst;
  for (size_t i = 0; i < meshes.size(); ++i) {
    vgr::RayInstance r;
    r.unit = uint32_t(i);
    r.object_id = meshes[i].object_id;
    r.model = meshes[i].model;
    r.bvh = scene.use(uint32_t(i));
    inst.push_back(r);
  }
  RTCScene top = scene.top_level(inst, rs);
  vgr::RayCaptureStats cs;
  ssdf::FragmentBufferData rays = vgr::ray_capture(top, scene.instances(), view, false, cs);
  EXPECT_EQ(cs.duplicate_hits, 0u);
  return {std::move(raster), std::move(rays)};
}

Mesh box_mesh(uint32_t id, glm::vec3 lo, glm::vec3 hi, int n, glm::mat4 model = glm::mat4(1.0f)) {
  Mesh m{id, {}, {}, model};
  add_box(m.positions, m.indices, lo, hi, n);
  return m;
}

ssdf::ViewParams view_of(glm::vec3 pos, glm::vec3 target, int w, int h, int guard = 0) {
  return ssdf::make_view(camera(pos, target, w, h, 100.0f), guard);
}

TEST(RayCapture, BoxesGiveTheRasterFragmentsAtPixelCentres) {
  // Three boxes in a row seen at an angle: up to 6 fragments per pixel,
  // front and back faces, one box rotated, one mirrored (det < 0: the
  // facing bits must still agree with GL's winding rule).
  glm::mat4 rotated = glm::rotate(glm::translate(glm::mat4(1.0f), glm::vec3(1.5f, 0.0f, 0.0f)), 0.6f,
                                  glm::vec3(0.3f, 1.0f, 0.2f));
  glm::mat4 mirrored = glm::scale(glm::translate(glm::mat4(1.0f), glm::vec3(-1.5f, 0.0f, 0.0f)),
                                  glm::vec3(-1.0f, 1.0f, 1.0f));
  std::vector<Mesh> meshes = {box_mesh(1, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 3),
                              box_mesh(2, {-0.4f, -0.6f, -0.4f}, {0.4f, 0.6f, 0.4f}, 2, rotated),
                              box_mesh(3, {-0.5f, -0.3f, -0.5f}, {0.5f, 0.3f, 0.5f}, 2, mirrored)};
  const ssdf::ViewParams view = view_of({0.7f, 1.2f, 4.0f}, {0.0f, 0.0f, 0.0f}, 96, 80, 4);
  auto [raster, rays] = capture_both(meshes, view);
  Comparison c = compare(raster, rays);
  ASSERT_GT(c.fragments_raster, 2000u);
  // Edge pixels only: a pixel centre on a shared edge may land on either
  // triangle (or both/neither) under the two rules.
  EXPECT_LT(double(c.differing), 0.03 * double(c.pixels)) << c.differing << " of " << c.pixels;
  EXPECT_LT(std::abs(double(c.fragments_rays) - double(c.fragments_raster)), 0.02 * double(c.fragments_raster));
  EXPECT_LT(c.worst_rel_depth, 1e-4f);
  EXPECT_EQ(c.visible_id_differs, 0u);
  // Facing: every pixel with both a front and a back fragment of box 1
  // (seen through) carries the same bits both ways (checked above through
  // id_flags); and there are such pixels.
  size_t both = 0;
  for (const auto& frags : per_pixel(rays)) {
    bool front = false, back = false;
    for (const ssdf::Fragment& f : frags)
      if ((f.id_flags & ssdf::kObjectIdMask) == 3) (f.id_flags & ssdf::kFrontFacingBit ? front : back) = true;
    both += front && back;
  }
  EXPECT_GT(both, 100u);
}

TEST(RayCapture, TriangleTableHoldsTheHitTrianglesInViewSpace) {
  ssdf_test::gl_context();  // the upload at the end needs it current
  std::vector<Mesh> meshes = {box_mesh(1, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 2)};
  const ssdf::ViewParams view = view_of({0.4f, 0.8f, 3.0f}, {0.0f, 0.0f, 0.0f}, 48, 48);
  vgr::RayScene scene(16ull << 20);
  vgr::RaySceneStats rs;
  scene.begin_frame();
  std::vector<vgr::UnitGeometry> geo = {{0, meshes[0].positions, meshes[0].indices}};
  scene.build(geo, rs);
  std::vector<vgr::RayInstance> inst(1);
  inst[0].object_id = 1;
  inst[0].bvh = scene.use(0);
  RTCScene top = scene.top_level(inst, rs);
  vgr::RayCaptureStats cs;
  ssdf::FragmentBufferData d = vgr::ray_capture(top, scene.instances(), view, true, cs);
  ASSERT_EQ(d.triangle_refs.size(), d.fragments.size());
  ASSERT_GT(cs.triangles, 0u);
  EXPECT_LE(cs.triangles, meshes[0].indices.size() / 3);
  // Every fragment lies on its referenced triangle's plane at its depth:
  // the point depth * ray of its pixel is within 1e-4 of the plane.
  for (int j = 0; j < d.height; ++j)
    for (int i = 0; i < d.width; ++i) {
      const size_t p = size_t(j) * size_t(d.width) + size_t(i);
      for (uint32_t k = d.offsets[p]; k < d.offsets[p + 1]; ++k) {
        const float* t = d.triangles.data() + size_t(d.triangle_refs[k]) * ssdf::kTriangleFloats;
        glm::vec3 a(t[0], t[1], t[2]), b(t[3], t[4], t[5]), c(t[6], t[7], t[8]);
        glm::vec3 n = glm::normalize(glm::cross(b - a, c - a));
        glm::vec3 q = view.view_position(float(i), float(j), d.fragments[k].depth);
        ASSERT_LT(std::abs(glm::dot(n, q - a)), 1e-4f) << "pixel " << i << "," << j;
      }
    }
  // The upload accepts it and the buffer says it has references.
  ssdf::FragmentBuffer fb = ssdf::upload_fragment_buffer(d);
  EXPECT_TRUE(fb.has_triangle_refs());
  EXPECT_EQ(fb.triangle_count, cs.triangles);
}

TEST(RayCapture, CacheStaysWithinItsBudgetAcrossFrames) {
  // 40 boxes of ~1.2k triangles, a budget for a few: each frame's units are
  // built, older ones evicted; never more than the budget at a frame start.
  std::vector<Mesh> meshes;
  for (int i = 0; i < 40; ++i) meshes.push_back(box_mesh(uint32_t(i + 1), {0, 0, 0}, {1, 1, 1}, 10));
  vgr::RayScene scene(400ull << 10);
  for (int frame = 0; frame < 8; ++frame) {
    scene.begin_frame();
    vgr::RaySceneStats rs;
    std::vector<vgr::UnitGeometry> geo;
    for (int k = 0; k < 5; ++k) {
      const uint32_t u = uint32_t((frame * 5 + k) % 40);
      if (!scene.has(u, 0.0)) geo.push_back({u, meshes[u].positions, meshes[u].indices});
    }
    scene.build(geo, rs);
    for (int k = 0; k < 5; ++k) EXPECT_NE(scene.use(uint32_t((frame * 5 + k) % 40)), nullptr);
    scene.fill_stats(rs);
    EXPECT_LE(rs.cache_bytes, rs.cache_budget_bytes);
    EXPECT_LT(rs.cached_units, 40u);
  }
}

// Through the renderer: raster vs rays on the generated factory, grid kernel.
class RayCaptureFactory : public VgrFactory {};

vgr::RenderResult render(vgr::SceneRenderer& r, const ssdf::Camera& cam, vgr::CaptureBackend backend,
                         const std::map<uint32_t, glm::mat4>& transforms = {}) {
  vgr::RenderRequest req = grid_request(cam, 1.5f);
  req.capture = backend;
  req.guard_px = 8;
  req.object_transforms = transforms;
  return r.render(req);
}

void expect_equivalent(const vgr::RenderResult& raster, const vgr::RenderResult& rays, const ssdf::Camera& cam) {
  ASSERT_EQ(raster.distance.size(), rays.distance.size());
  const ssdf::ViewParams view = ssdf::make_view(cam, 0);
  size_t surface = 0, id_differs = 0, beyond = 0, finite = 0;
  for (size_t p = 0; p < raster.distance.size(); ++p) {
    if (raster.visible_id[p] != 0) ++surface;
    if (raster.visible_id[p] != rays.visible_id[p]) ++id_differs;
    const float a = raster.distance[p], b = rays.distance[p];
    if (!std::isfinite(a) || !std::isfinite(b)) {
      if (std::isnan(a) != std::isnan(b) || std::isinf(a) != std::isinf(b)) ++beyond;
      continue;
    }
    ++finite;
    // One pixel footprint at the witness depth (bounded by z + d), plus the
    // depth's own float rounding.
    const float fp = 2.0f * view.tan_half_fov_y / float(view.height) * (raster.depth[p] + a);
    if (std::abs(a - b) > fp + 1e-4f) ++beyond;
  }
  ASSERT_GT(surface, raster.distance.size() / 4);
  ASSERT_GT(finite, 100u);
  EXPECT_LT(double(id_differs), 0.01 * double(surface)) << id_differs << " of " << surface;
  EXPECT_LT(double(beyond), 0.01 * double(surface)) << beyond << " of " << surface;
}

TEST_F(RayCaptureFactory, DistanceImagesAgreeWithinOnePixelFootprint) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 160;
  cam.height = 120;
  vgr::RenderResult raster = render(r, cam, vgr::CaptureBackend::Raster);
  vgr::RenderResult rays = render(r, cam, vgr::CaptureBackend::Rays);
  expect_equivalent(raster, rays, cam);
  nlohmann::json s = nlohmann::json::parse(rays.stats_json);
  EXPECT_EQ(s["capture"]["backend"], "rays");
  EXPECT_GT(s["capture"]["rays"]["fragments"].get<uint64_t>(), 0u);
  EXPECT_EQ(s["capture"]["rays"]["instances"].get<uint32_t>(), rays.vgr.chunks_drawn + rays.vgr.deformables_drawn);
  EXPECT_EQ(nlohmann::json::parse(raster.stats_json)["capture"]["backend"], "raster");

  // A second frame of the same view builds nothing and reuses the top level.
  vgr::RenderResult again = render(r, cam, vgr::CaptureBackend::Rays);
  nlohmann::json s2 = nlohmann::json::parse(again.stats_json);
  EXPECT_EQ(s2["capture"]["rays"]["bvhs_built"].get<uint32_t>(), 0u);
  EXPECT_EQ(s2["capture"]["rays"]["top_level_ms"].get<double>(), 0.0);
  EXPECT_TRUE(same_bits(again.distance, rays.distance));
}

// Overrides that move the object visible at the image centre of `base` and
// mirror another visible one (empty if the view lacks two objects).
std::map<uint32_t, glm::mat4> move_and_mirror(const vgr::Manifest& m, const vgr::RenderResult& base,
                                              const ssdf::Camera& cam) {
  const uint32_t centre = base.visible_id[size_t(cam.height / 2) * size_t(cam.width) + size_t(cam.width / 2)];
  uint32_t other = 0;
  for (uint32_t id : base.visible_id)
    if (id != 0 && id != centre) other = id;
  if (centre == 0 || other == 0) return {};
  return {{centre, glm::translate(glm::mat4(1.0f), glm::vec3(0.3f, 0.2f, -0.1f)) * m.objects[centre - 1].transform},
          {other, glm::scale(glm::mat4(1.0f), glm::vec3(-1.0f, 1.0f, 1.0f)) * m.objects[other - 1].transform}};
}

TEST_F(RayCaptureFactory, MovedAndMirroredObjectsFollowTheirTransforms) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 128;
  cam.height = 96;
  vgr::RenderResult base = render(r, cam, vgr::CaptureBackend::Raster);
  const std::map<uint32_t, glm::mat4> moved = move_and_mirror(pkg.manifest(), base, cam);
  ASSERT_EQ(moved.size(), 2u);
  vgr::RenderResult raster = render(r, cam, vgr::CaptureBackend::Raster, moved);
  vgr::RenderResult rays = render(r, cam, vgr::CaptureBackend::Rays, moved);
  EXPECT_FALSE(same_bits(raster.distance, base.distance));
  expect_equivalent(raster, rays, cam);
}

// A camera at rest: the next request of the same view and poses reuses the
// capture (fragments and triangle table) for either backend, with the same
// image; a moved object, another camera or the other backend captures anew.
TEST_F(RayCaptureFactory, UnchangedFramesReuseTheirCapture) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 96;
  cam.height = 72;
  auto reused = [](const vgr::RenderResult& res) {
    return nlohmann::json::parse(res.stats_json)["capture"]["reused"].get<bool>();
  };
  for (vgr::CaptureBackend backend : {vgr::CaptureBackend::Raster, vgr::CaptureBackend::Rays}) {
    SCOPED_TRACE(vgr::to_string(backend));
    const vgr::RenderResult first = render(r, cam, backend);
    EXPECT_FALSE(reused(first));
    const vgr::RenderResult again = render(r, cam, backend);
    EXPECT_TRUE(reused(again));
    EXPECT_TRUE(same_bits(again.distance, first.distance));
    EXPECT_EQ(again.nearest_id, first.nearest_id);
    EXPECT_EQ(again.visible_id, first.visible_id);
    // Anything the capture reads changes: captured anew.
    const std::map<uint32_t, glm::mat4> moved = move_and_mirror(pkg.manifest(), first, cam);
    ASSERT_EQ(moved.size(), 2u);
    const vgr::RenderResult posed = render(r, cam, backend, moved);
    EXPECT_FALSE(reused(posed));
    EXPECT_FALSE(same_bits(posed.distance, first.distance));
    ssdf::Camera turned = cam;
    turned.target += glm::vec3(0.05f, 0.0f, 0.0f);
    EXPECT_FALSE(reused(render(r, turned, backend)));
    EXPECT_TRUE(same_bits(render(r, cam, backend).distance, first.distance));  // back: the first view again
  }
  // The other backend's last capture is not this one's.
  EXPECT_FALSE(reused(render(r, cam, vgr::CaptureBackend::Raster)));
}

TEST_F(RayCaptureFactory, AutoMeasuresBothOnceAndSaysWhich) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context());
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 96;
  cam.height = 72;
  vgr::RenderResult first = render(r, cam, vgr::CaptureBackend::Auto);
  nlohmann::json s = nlohmann::json::parse(first.stats_json)["capture"];
  EXPECT_EQ(s["requested"], "auto");
  const double raster_ms = s["auto"]["raster_ms"], rays_ms = s["auto"]["rays_ms"];
  EXPECT_GT(raster_ms, 0.0);
  EXPECT_GT(rays_ms, 0.0);
  EXPECT_EQ(s["backend"], rays_ms < raster_ms ? "rays" : "raster");
  vgr::RenderResult second = render(r, cam, vgr::CaptureBackend::Auto);
  nlohmann::json s2 = nlohmann::json::parse(second.stats_json)["capture"];
  EXPECT_EQ(s2["backend"], s["backend"]);
  EXPECT_EQ(s2["auto"]["raster_ms"].get<double>(), raster_ms);  // measured once
  vgr::RenderResult explicit_pick =
      render(r, cam, s["backend"] == "rays" ? vgr::CaptureBackend::Rays : vgr::CaptureBackend::Raster);
  EXPECT_TRUE(same_bits(second.distance, explicit_pick.distance));
}

// The out-of-core point queries (vgr/src/point_queries.hpp) against one
// Embree BVH over the whole scene (ssdf::GroundTruthScene, what
// SceneRenderer::point_query used before): the same nearest object and
// distance, within float rounding, for random points, with an excluded
// object, an environment set, a bounded max distance and a moved object.
// The reference: one Embree BVH over every chunk of the scene in the pose of
// `state` (motion, overrides, the deformables evaluated), world-space
// vertices — what the renderer built for the truth before it went out of core.
ssdf::GroundTruthScene whole_scene_truth(const vgr::Package& pkg, const vgr::SceneState& state) {
  const vgr::Manifest& m = pkg.manifest();
  ssdf::GroundTruthScene whole;
  for (uint32_t c = 0; c < m.chunks.size(); ++c) {
    if (state.chunk_is_deformable(c)) continue;
    const uint32_t id = m.chunks[c].object_id;
    vgr::ChunkMesh mesh = pkg.load_chunk(c);
    whole.add_mesh(id, mesh.positions, mesh.indices, state.transform(id));
  }
  for (const auto& d : state.deformables())
    whole.add_mesh(d.object_id, d.positions, d.model->indices(), state.transform(d.object_id));
  whole.commit();
  return whole;
}

TEST_F(RayCaptureFactory, OutOfCorePointQueriesMatchTheWholeSceneBvh) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  const vgr::Manifest& m = pkg.manifest();
  vgr::SceneRendererOptions opt;
  opt.ray_bvh_budget_bytes = 2ull << 20;  // far below the scene: batches evict
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context(), opt);
  const uint32_t moved_id = 2;
  const glm::mat4 moved = glm::translate(glm::mat4(1.0f), glm::vec3(0.4f, 0.1f, -0.3f)) *
                          glm::rotate(glm::mat4(1.0f), 0.3f, glm::vec3(0, 1, 0)) * m.objects[moved_id - 1].transform;
  std::map<uint32_t, glm::mat4> transforms = {{moved_id, moved}};

  vgr::SceneState state(pkg);
  state.update(0.0, transforms);
  ssdf::GroundTruthScene whole = whole_scene_truth(pkg, state);

  std::mt19937 rng(11);
  const glm::vec3 lo = m.bounds.min, hi = m.bounds.max;
  std::uniform_real_distribution<float> ux(lo.x, hi.x), uy(lo.y, hi.y), uz(lo.z, hi.z);
  std::vector<glm::vec3> points(3000);
  for (glm::vec3& p : points) p = glm::vec3(ux(rng), uy(rng), uz(rng));
  const std::vector<uint32_t> env = {1, 3, 5, 7, 9, 11};
  struct Case {
    float max_distance;
    uint32_t exclude;
    std::vector<uint32_t> environment;
  };
  for (const Case& c : {Case{std::numeric_limits<float>::infinity(), 0, {}}, Case{0.5f, 0, {}},
                        Case{std::numeric_limits<float>::infinity(), moved_id, {}},
                        Case{2.0f, 0, env}}) {
    auto got = r.point_query(points, c.max_distance, c.exclude, c.environment, 0.0, transforms);
    auto want = whole.query_points(points, c.max_distance, c.exclude, c.environment);
    ASSERT_EQ(got.size(), want.size());
    size_t found = 0, moved_hits = 0, arbitrated = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      const float tol = 2e-5f + 2e-6f * want[i].distance;
      if (std::isinf(want[i].distance)) {
        // Nothing within max_distance: the same, unless the truth sits at the bound itself.
        EXPECT_TRUE(std::isinf(got[i].distance) || got[i].distance >= c.max_distance - tol) << i;
        continue;
      }
      ++found;
      moved_hits += want[i].object_id == moved_id;
      if (std::abs(got[i].distance - want[i].distance) > tol) {
        // The whole-scene BVH holds float world-space vertices (the
        // transform applied in float); ours transforms the point instead.
        // Where they part beyond rounding, the arbiter is a brute force over
        // the object's triangles transformed in double.
        double exact = 1e30;
        for (uint32_t ch : m.objects[want[i].object_id - 1].chunks) {
          vgr::ChunkMesh mesh = pkg.load_chunk(ch);
          const glm::dmat4 M(state.transform(want[i].object_id));
          for (size_t t = 0; t < mesh.indices.size(); t += 3) {
            glm::vec3 v[3];
            for (int k = 0; k < 3; ++k) {
              const float* q = &mesh.positions[3 * size_t(mesh.indices[t + size_t(k)])];
              v[k] = glm::vec3(M * glm::dvec4(q[0], q[1], q[2], 1.0));
            }
            exact = std::min(exact, double(glm::length(ssdf::closest_point_on_triangle(points[i], v[0], v[1], v[2]) -
                                                       points[i])));
          }
        }
        ++arbitrated;
        ASSERT_NEAR(got[i].distance, exact, tol) << "point " << i << " (whole-scene BVH: " << want[i].distance << ")";
        ASSERT_LT(std::abs(got[i].distance - want[i].distance), 1e-3f) << "point " << i;
        continue;
      }
      // Equal distances may come from two objects (a tie): then either is right.
      if (got[i].object_id != want[i].object_id) {
        auto alt = whole.query_points(std::span(&points[i], 1), c.max_distance, c.exclude, c.environment);
        EXPECT_NEAR(glm::length(got[i].closest - points[i]), alt[0].distance, tol) << "point " << i;
      }
      EXPECT_NEAR(glm::length(got[i].closest - points[i]), got[i].distance, tol);
    }
    EXPECT_GT(found, points.size() / 10);
    EXPECT_LT(arbitrated, found / 100 + 1);  // rounding cases only
    if (c.exclude == 0 && c.environment.empty() && std::isinf(c.max_distance)) EXPECT_GT(moved_hits, 0u);
  }
}

// The groundtruth kernel out of core (ray_truth.hpp): over the planner's
// units on the per-unit BVHs, under a BVH budget far below the scene, with a
// moved and a mirrored object — the same images as the whole-scene BVH, for
// every kind of truth (the distance, directed with its cone, xray,
// xray-back), with environment and query sets.
TEST_F(RayCaptureFactory, OutOfCoreGroundTruthMatchesTheWholeSceneBvh) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  const vgr::Manifest& m = pkg.manifest();
  vgr::SceneRendererOptions opt;
  opt.ray_bvh_budget_bytes = 2ull << 20;  // far below the scene: point-query batches evict
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context(), opt);
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 96;
  cam.height = 72;
  const std::map<uint32_t, glm::mat4> transforms = move_and_mirror(m, r.render(grid_request(cam, 1.0f)), cam);
  ASSERT_EQ(transforms.size(), 2u);
  vgr::SceneState state(pkg);
  state.update(0.0, transforms);
  const ssdf::GroundTruthScene whole = whole_scene_truth(pkg, state);
  std::vector<uint32_t> half;  // every other object: the environment / query set cases
  for (const vgr::ObjectInfo& o : m.objects)
    if (o.id % 2) half.push_back(o.id);

  struct Case {
    ssdf::KernelType kernel;
    float D;
    bool cone;
    bool environment;
    bool query;
  };
  for (const Case& c : {Case{ssdf::KernelType::ExactImage, 1.0f, false, false, false},
                        Case{ssdf::KernelType::Grid, 0.4f, false, true, false},
                        Case{ssdf::KernelType::Directed, 1.5f, false, false, true},
                        Case{ssdf::KernelType::Directed, 1.5f, true, false, false},
                        Case{ssdf::KernelType::XRay, 2.0f, false, false, false},
                        Case{ssdf::KernelType::XRayBack, 2.0f, false, true, false}}) {
    SCOPED_TRACE(std::string(ssdf::to_string(c.kernel)) + " D=" + std::to_string(c.D));
    vgr::RenderRequest req = grid_request(cam, c.D);
    req.groundtruth = true;
    req.params.kernel = c.kernel;
    req.params.directed_cone = c.cone;
    req.params.samples = 8;
    req.params.cone_half_angle_deg = 20.0f;
    if (c.environment) req.params.environment_set = half;
    if (c.query) req.params.query_set = half;
    req.object_transforms = transforms;
    req.witness = true;
    const vgr::RenderResult got = r.render(req);
    ssdf::GroundTruthImage want = whole.render(ssdf::make_view(cam, req.guard_px), req.params);
    ssdf::flip_rows(want.distance, want.width, want.height);  // the renderer's rows: 0 = top
    ssdf::flip_rows(want.nearest_id, want.width, want.height);
    ssdf::flip_rows(want.visible_id, want.width, want.height);
    ssdf::flip_rows(want.visible_depth, want.width, want.height);
    ASSERT_EQ(got.distance.size(), want.distance.size());
    ASSERT_EQ(got.witness.size(), want.distance.size());
    // The nearest point of another object, a lower bound of every kind of truth.
    ssdf::KernelParams exact = req.params;
    exact.kernel = ssdf::KernelType::ExactImage;
    ssdf::GroundTruthImage bound = whole.render(ssdf::make_view(cam, req.guard_px), exact);
    ssdf::flip_rows(bound.distance, bound.width, bound.height);
    size_t surface = 0, finite = 0, differ = 0;
    std::vector<glm::vec3> witnesses;
    for (size_t p = 0; p < want.distance.size(); ++p) {
      const float a = got.distance[p], b = want.distance[p];
      surface += want.visible_id[p] != 0;
      if (std::isfinite(a)) {
        // Wherever it is measured: the witness lies on a surface, and no
        // truth measured from p is below its nearest point (xray-back
        // measures from where the ray leaves A).
        ASSERT_TRUE(std::isfinite(got.witness[p].x)) << p;
        witnesses.push_back(got.witness[p]);
        if (c.kernel != ssdf::KernelType::XRayBack) EXPECT_GE(a, bound.distance[p] - 1e-4f) << p;
      }
      // Instances move the ray and the point into object space where the
      // reference holds vertices transformed in float: equal up to
      // rounding, except where a ray grazes a surface or a hit sits on an
      // edge or at the bound D (directed rays along a face normal graze the
      // facets of neighbouring pipes, where rounding of the reference's
      // world-space normal alone moves the hit by centimetres).
      const bool same_class = std::isnan(a) == std::isnan(b) && std::isinf(a) == std::isinf(b);
      const bool same_value = !std::isfinite(b) || std::abs(a - b) <= 1e-4f + 1e-4f * b;
      if (got.visible_id[p] != want.visible_id[p] || !same_class || !same_value) {
        ++differ;
        continue;
      }
      EXPECT_NEAR(got.depth[p], want.visible_depth[p], 1e-4f * want.visible_depth[p]) << p;
      finite += std::isfinite(b);
    }
    // On a surface: within 5 mm, because the float closest point on a long
    // sliver triangle is itself off by up to ~2 mm (seen on this factory: a
    // ray hit confirmed in double, 1.9 mm from ssdf::closest_point_on_triangle's
    // answer on the same triangle).
    for (const ssdf::PointQueryResult& q : whole.query_points(witnesses, 0.05f))
      EXPECT_LE(q.distance, 5e-3f) << "a witness off every surface";
    EXPECT_GT(surface, want.distance.size() / 4);
    EXPECT_GT(finite, want.distance.size() / 50);
    const double allowed = c.kernel == ssdf::KernelType::Directed ? 0.02 : 0.003;
    EXPECT_LE(double(differ), allowed * double(surface) + 1.0) << differ << " of " << surface;
    nlohmann::json s = nlohmann::json::parse(got.stats_json);
    EXPECT_EQ(s["kernel"], "groundtruth");
  }
}

TEST(RayCaptureOptions, BackendNamesRoundTrip) {
  for (auto b : {vgr::CaptureBackend::Raster, vgr::CaptureBackend::Rays, vgr::CaptureBackend::Auto})
    EXPECT_EQ(vgr::capture_backend_from_string(vgr::to_string(b)), b);
  EXPECT_THROW(vgr::capture_backend_from_string("ray"), std::invalid_argument);
}

}  // namespace

namespace {

// Issue 15 item 3: a frame drawing more triangles than the raster triangle
// table holds refines on the fragment mesh (and says so) instead of failing;
// an explicit request for the triangles is refused before any work, naming
// the limit; the ray capture's table (hit triangles only) still refines on
// the true triangles.
TEST_F(RayCaptureFactory, TriangleTableLimitFallsBackOrRefusesNamingIt) {
  vgr::Package pkg = vgr::Package::open(dir_->path);
  vgr::SceneRendererOptions opt;
  opt.max_binding_bytes = 128 << 10;  // 2048 triangles per SSBO
  vgr::SceneRenderer r(pkg, ssdf_test::gl_context(), opt);
  ssdf::Camera cam = ssdf::camera_from_json(vgr::read_text_file((dir_->path / "cameras" / "default.json").string()));
  cam.width = 64;
  cam.height = 48;
  vgr::RenderRequest req = grid_request(cam, 3.0f);
  vgr::RenderResult a = r.render(req);
  ASSERT_GT(a.vgr.triangles_drawn, 4u * 2048u);
  nlohmann::json sp = nlohmann::json::parse(a.stats_json)["subpixel"];
  ASSERT_TRUE(sp["fallback"].is_string()) << sp.dump();
  EXPECT_NE(sp["fallback"].get<std::string>().find("fragment mesh"), std::string::npos);
  EXPECT_FALSE(sp["triangles"].get<bool>());
  EXPECT_GT(count_finite(a.distance), 0u);

  req.params.subpixel_source = ssdf::KernelParams::SubpixelSource::Triangles;
  try {
    r.render(req);
    FAIL() << "expected a refusal";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("triangle table holds at most 8192"), std::string::npos) << e.what();
  }

  req.capture = vgr::CaptureBackend::Rays;
  vgr::RenderResult b = r.render(req);
  nlohmann::json bs = nlohmann::json::parse(b.stats_json)["subpixel"];
  EXPECT_TRUE(bs["fallback"].is_null());
  EXPECT_TRUE(bs["triangles"].get<bool>());
}

}  // namespace
