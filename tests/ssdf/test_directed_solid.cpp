// test_directed_solid.cpp — the directed kernel (kernel_directed.comp) on
// targets whose face is seen edge-on, through the real path: triangle meshes
// captured by the A-buffer (two-pass) on llvmpipe, the kernel on the GPU,
// the Embree directed truth (GroundTruthScene::render, KernelType::Directed)
// over the same triangles.
//
// A face whose plane holds the camera leaves no fragment; its box is seen
// only by its front and back faces. A ray marched along a visible normal
// into such a face is then between the box's front and back fragments at
// the pixels it crosses and meets no fragment within one step; without the
// facing bits (a point between a front- and a back-facing fragment of
// another object is inside it, refined by bisection to the entry) it
// overshoots or misses. The layout: boxes whose x = 0 face holds the camera
// (at the origin, looking down -z), tilted quads beside them whose normal
// rays all enter a box through that face, between its front and back
// depths; a third box whose side face's rays meet the others' far faces,
// seen at an angle. Checked against the truth: the edge-on targets are met
// (before the solid test: 100 % missed at 64^2 and 96^2, 89 % with the
// cone), the other targets too, clear pixels stay clear (up to rays that
// pass within a pixel of an object), and every hit's witness point lies on
// its object (no hit inside a non-solid).
#include "gl_test_context.hpp"
#include "test_meshes.hpp"

#include <ssdf/abuffer.hpp>
#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/kernels.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <gtest/gtest.h>
#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

using namespace ssdf;

namespace {

struct Mesh : ssdf_test::MeshBuilder {
  uint32_t id = 1;
  glm::vec3 normal{0.0f};  // quads: the front normal (the directed ray of its pixels)
};

// GL objects live in function statics created after the shared context.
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

// A quad centred at c with front normal n, in-plane axes u (in the xz plane)
// and y, half extents hu, hv.
Mesh tilted_quad(uint32_t id, glm::vec3 c, glm::vec3 n, float hu, float hv) {
  Mesh m;
  m.id = id;
  m.normal = glm::normalize(n);
  glm::vec3 v(0, 1, 0), u = glm::normalize(glm::cross(v, m.normal));  // u x v = n
  m.quad(c - hu * u - hv * v, 2.0f * hu * u, 2.0f * hv * v);
  return m;
}
Mesh box(uint32_t id, glm::vec3 lo, glm::vec3 hi) {
  Mesh m;
  m.id = id;
  m.box(lo, hi);
  return m;
}

struct Figures {
  int edge_on = 0;         // comparable pixels whose truth hit lies on an edge-on face
  int edge_on_missed = 0;  // ... where the kernel misses it (no hit, other object, or off by > tol)
  int clear = 0;           // comparable pixels whose truth is clear
  int clear_hit = 0;       // ... where the kernel reports a hit (a ray passing within a pixel of an object)
  int hits = 0;            // pixels with a kernel hit
  int false_hits = 0;      // ... whose witness point is not on its object (within 2 pixel footprints)
  int other = 0;           // comparable pixels with a finite truth on a face seen at an angle
  int other_missed = 0;
  double edge_on_err = 0;  // sum of |kernel - truth| over the edge-on pixels the kernel hits
  double miss_rate() const { return edge_on ? double(edge_on_missed) / edge_on : 1.0; }
};

// Captures the meshes, runs the directed kernel (normal or cone) and the
// Embree truth of the same quantity, and compares pixel by pixel.
Figures measure(const std::vector<Mesh>& meshes, const ViewParams& view, float radius, bool cone) {
  std::vector<std::unique_ptr<GpuMesh>> gpu;
  std::vector<DrawItem> draws;
  GroundTruthScene gt(2);
  for (const Mesh& m : meshes) {
    gpu.push_back(std::make_unique<GpuMesh>(m.pos, m.idx));
    draws.push_back({gpu.back().get(), m.id, glm::mat4(1.0f)});
    gt.add_mesh(m.id, m.pos, m.idx);
  }
  gt.commit();
  abuffer().capture(view, draws);
  FragmentBufferData cpu = download_fragment_buffer(abuffer().result());
  KernelParams p;
  p.kernel = KernelType::Directed;
  p.radius_m = radius;
  p.directed_cone = cone;
  p.samples = 16;
  p.cone_half_angle_deg = 10.0f;
  GroundTruthImage truth = gt.render(view, p, 2);
  kernels().run(abuffer().result(), view, p, false);
  std::vector<float> d = kernels().read_distance();
  std::vector<uint32_t> id = kernels().read_nearest_id();
  std::vector<glm::vec3> witness = kernels().read_nearest_point();

  Figures f;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const size_t o = size_t(y) * size_t(view.width) + size_t(x);
      const size_t b = size_t(y + view.guard_px) * size_t(view.buffer_width()) + size_t(x + view.guard_px);
      const uint32_t a = truth.visible_id[o];
      const float zt = truth.visible_depth[o];
      // Every hit is on its object: the witness (the hit fragment's point,
      // or the entry point inside a solid; view space = world here) lies on
      // the true surface of nearest_id within 2 pixel footprints.
      if (std::isfinite(d[o])) {
        ++f.hits;
        const glm::vec3 w = witness[o];
        const uint32_t env[] = {id[o]};
        PointQueryResult q = gt.query_points(std::span(&w, 1), 1.0f, 0, env, 1)[0];
        const float fp = 2.0f * -w.z * view.tan_half_fov_y / float(view.height);
        const glm::vec3 pv = view.view_position(float(x + view.guard_px), float(y + view.guard_px),
                                                cpu.visible_depth[b]);
        if (!(q.distance <= 2.0f * fp) || std::fabs(glm::length(w - pv) - d[o]) > 1e-4f * (1.0f + d[o])) {
          if (++f.false_hits <= 3)
            ADD_FAILURE() << "pixel " << x << "," << y << ": hit on " << id[o] << " at " << d[o]
                          << " m, witness " << q.distance << " m off its surface";
        }
      }
      // Raster and ray see the same visible point.
      if (a == 0 || cpu.visible_id[b] != a || std::fabs(cpu.visible_depth[b] - zt) > 1e-4f * zt) continue;
      const float t = truth.distance[o];
      if (!std::isfinite(t)) {
        ++f.clear;
        f.clear_hit += std::isfinite(d[o]);
        continue;
      }
      // Where the truth's hit lies: p + t n (the camera is the world frame).
      const Mesh* visible = nullptr;
      for (const Mesh& m : meshes)
        if (m.id == a) visible = &m;
      glm::vec3 hit = view.view_position(float(x + view.guard_px), float(y + view.guard_px), zt) + t * visible->normal;
      // One pixel footprint at the hit's depth: the image-space solid's boundary
      // lies within it of the true face.
      const float tol = 2.0f * -hit.z * view.tan_half_fov_y / float(view.height) + 1e-4f;
      const bool hit_ok = std::isfinite(d[o]) && id[o] == truth.nearest_id[o] && std::fabs(d[o] - t) <= tol;
      if (!cone && std::fabs(hit.x) < 1e-3f) {
        ++f.edge_on;
        f.edge_on_missed += !hit_ok;
        if (std::isfinite(d[o])) f.edge_on_err += std::fabs(d[o] - t);
      } else if (!cone) {
        ++f.other;
        f.other_missed += !hit_ok;
      } else {
        // Cone: the minimum over 16 directions within 10 degrees; the truth
        // uses the same directions, so only the edge-on count is compared.
        ++f.edge_on;
        f.edge_on_missed += !(std::isfinite(d[o]) && std::fabs(d[o] - t) <= 4 * tol);
      }
    }
  return f;
}

// Two boxes with an edge-on face at x = 0 (one above the axis, one mirrored
// below it), each with a tilted quad beside it whose normal rays enter it
// through that face between its front (z = -4.5) and back (z = -6.5)
// depths; a third box (id 5) far to the right that the quads' rays miss.
std::vector<Mesh> edge_on_scene() {
  std::vector<Mesh> s;
  s.push_back(box(2, {0.0f, 0.05f, -6.5f}, {0.8f, 1.0f, -4.5f}));
  s.push_back(tilted_quad(1, {-0.7f, 0.5f, -5.8f}, {1.0f, 0.0f, 0.8f}, 0.5f, 0.35f));
  s.push_back(box(4, {-0.8f, -1.0f, -6.5f}, {0.0f, -0.05f, -4.5f}));
  s.push_back(tilted_quad(3, {0.7f, -0.5f, -5.8f}, {-1.0f, 0.0f, 0.8f}, 0.5f, 0.35f));
  s.push_back(box(5, {1.6f, -0.4f, -7.0f}, {2.2f, 0.4f, -5.5f}));
  return s;
}

ViewParams edge_on_view(int size) { return make_view(ssdf_test::camera({0, 0, 0}, {0, 0, -1}, size, 0, 30.0f)); }

TEST(DirectedSolid, EdgeOnFacesAgainstEmbreeTruth) {
  const std::vector<Mesh> scene = edge_on_scene();
  for (int size : {64, 96}) {
    Figures f = measure(scene, edge_on_view(size), 2.0f, false);
    std::printf("[ directed, edge-on faces, %d^2 ] edge-on target pixels %d, missed %d (%.1f %%), mean |error| "
                "%.4f m; other finite-truth pixels %d, missed %d; clear-truth pixels %d (%d with a hit within a "
                "pixel); hits %d, off their object %d\n",
                size, f.edge_on, f.edge_on_missed, 100.0 * f.miss_rate(),
                f.edge_on - f.edge_on_missed > 0 ? f.edge_on_err / (f.edge_on - f.edge_on_missed) : 0.0, f.other,
                f.other_missed, f.clear, f.clear_hit, f.hits, f.false_hits);
    EXPECT_GT(f.edge_on, size * size / 40) << "the layout must put many normal rays through the edge-on faces";
    EXPECT_GT(f.clear, size * size / 20);
    EXPECT_LE(f.miss_rate(), 0.005) << size;
    // The entry to a tenth of a pixel footprint (0.027 m at 96^2 and z = 5 m).
    EXPECT_LE(f.edge_on_err / std::max(1, f.edge_on - f.edge_on_missed), 0.003) << size;
    EXPECT_LE(f.other_missed, f.other / 100) << size;
    EXPECT_LE(f.clear_hit, f.clear / 100) << size;
    EXPECT_EQ(f.false_hits, 0) << size;
  }
}

TEST(DirectedSolid, EdgeOnFacesCone) {
  Figures f = measure(edge_on_scene(), edge_on_view(64), 2.0f, true);
  std::printf("[ directed cone 16 x 10 deg, edge-on faces, 64^2 ] finite-truth pixels %d, missed %d (%.1f %%); "
              "clear-truth %d (%d with a hit); hits %d, off their object %d\n",
              f.edge_on, f.edge_on_missed, 100.0 * f.miss_rate(), f.clear, f.clear_hit, f.hits, f.false_hits);
  EXPECT_GT(f.edge_on, 64 * 64 / 40);
  EXPECT_LE(f.miss_rate(), 0.02);
  EXPECT_LE(f.clear_hit, f.clear / 100);
  EXPECT_EQ(f.false_hits, 0);
}

}  // namespace
