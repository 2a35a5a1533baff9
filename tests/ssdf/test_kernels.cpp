// test_kernels.cpp — SSDF distance kernels (docs/architecture.md §2, §4) on llvmpipe:
// fragment buffers, names, closed forms, grid == exact-image, texture-buffer
// fallback, exact ties. The rest is in test_kernels_properties.cpp.
//
// Scenes are built analytically on the CPU: a ray per buffer pixel through
// quads, spheres and boxes in view space (the camera sits at the origin and
// looks down -Z, so view space = world space and a ray hit at parameter t
// has linear depth t), every intersection one fragment. The distances are
// then checked against closed forms, a brute-force CPU reference over all
// fragments, and each other (grid == exact-image bit for bit).
#include "kernel_test_scenes.hpp"

namespace {

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

TEST(FragmentBuffer, RoundTripAcrossBindings) {
  ssdf_test::gl_context();
  ViewParams view = make_test_view(48, 32);
  FragmentBufferData d = build_scene(view, random_scene(7, 30));
  ASSERT_GT(d.fragments.size(), 100u);
  // 64-byte bindings: 8 records each, many bindings -> too many: must throw.
  EXPECT_THROW(upload_fragment_buffer(d, 64), std::invalid_argument);
  long long per_binding = 8;
  while (per_binding * 4 < (long long)d.fragments.size()) per_binding *= 2;
  FragmentBuffer fb = upload_fragment_buffer(d, per_binding * 8);
  EXPECT_GE(fb.fragment_bindings, 2);
  EXPECT_EQ(fb.fragment_count, d.fragments.size());
  FragmentBufferData e = download_fragment_buffer(fb);
  EXPECT_EQ(e.offsets, d.offsets);
  ASSERT_EQ(e.fragments.size(), d.fragments.size());
  for (size_t i = 0; i < d.fragments.size(); ++i) {
    EXPECT_TRUE(same_bits(e.fragments[i].depth, d.fragments[i].depth));
    EXPECT_EQ(e.fragments[i].id_flags, d.fragments[i].id_flags);
  }
  EXPECT_EQ(e.visible_id, d.visible_id);
  for (size_t i = 0; i < d.visible_depth.size(); ++i) EXPECT_TRUE(same_bits(e.visible_depth[i], d.visible_depth[i]));

  // Kernels read through every binding (the SSBO variants) the same numbers
  // as through the texture-buffer views of a single binding (common.glsl).
  FragmentBuffer one = upload_fragment_buffer(d);
  EXPECT_EQ(one.fragment_bindings, 1);
  for (KernelType k : {KernelType::ExactImage, KernelType::Grid, KernelType::Halton, KernelType::XRay,
                       KernelType::Directed}) {
    KernelParams p = params(k, 0.8f, 16);
    if (k == KernelType::Grid) p.subpixel = true;
    Result a = run(fb, view, p);
    Result b = run(one, view, p);
    int finite = 0;
    for (size_t i = 0; i < a.d.size(); ++i) {
      EXPECT_TRUE(same_bits(a.d[i], b.d[i])) << to_string(k) << " pixel " << i;
      EXPECT_EQ(a.id[i], b.id[i]) << to_string(k) << " pixel " << i;
      finite += std::isfinite(a.d[i]);
    }
    EXPECT_GT(finite, 20) << to_string(k);
  }
}

TEST(FragmentBuffer, RejectsInconsistentData) {
  ssdf_test::gl_context();
  FragmentBufferData d;
  d.width = 2;
  d.height = 2;
  d.offsets = {0, 1, 1, 2, 3};
  d.fragments = {{1.0f, 1u}, {2.0f, 2u}};  // offsets claim 3
  derive_visible_surface(d);
  EXPECT_THROW(upload_fragment_buffer(d), std::invalid_argument);
  d.offsets = {0, 2, 1, 2, 2};  // decreasing
  EXPECT_THROW(upload_fragment_buffer(d), std::invalid_argument);
}

TEST(Kernels, NamesRoundTrip) {
  for (auto k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                 KernelType::Directed, KernelType::XRay, KernelType::XRayBack})
    EXPECT_EQ(kernel_from_string(to_string(k)), k);
  EXPECT_THROW(kernel_from_string("nope"), std::invalid_argument);
}

// Two parallel quads d apart, tilted 40 degrees: every pixel of one quad
// whose foot point on the other lies well inside it sees exactly d (up to
// the fragment spacing on the other quad).
TEST(Kernels, ParallelQuadsOblique) {
  ViewParams view = make_test_view(96, 96);
  const float gap = 0.25f, radius = 1.0f;
  glm::vec3 n = glm::normalize(glm::vec3(std::sin(glm::radians(40.0f)), 0.0f, std::cos(glm::radians(40.0f))));
  glm::vec3 c(0.0f, 0.0f, -3.0f);
  Shape qa = quad(1, c, n, glm::vec3(1, 0, 0), 0.9f, 0.9f);
  Shape qb = quad(2, c - gap * n, n, glm::vec3(1, 0, 0), 1.6f, 1.6f);
  FragmentBufferData d = build_scene(view, {qa, qb});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  Result gr = run(fb, view, params(KernelType::Grid, radius));
  int checked = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t a = d.visible_id[o];
      if (a == 0) {
        EXPECT_TRUE(std::isnan(ex.d[o]));
        continue;
      }
      glm::vec3 p = view.view_position(float(x), float(y), d.visible_depth[o]);
      const Shape& other = a == 1 ? qb : qa;
      glm::vec3 foot = p - glm::dot(p - other.c, other.n) * other.n;
      glm::vec3 rel = foot - other.c;
      // Fragment spacing on the other quad near the foot point (a pixel's
      // footprint divided by the obliquity), with a margin from its edges.
      float z = -foot.z;
      float spacing = 1.0f / (view.pixels_per_metre(z) * std::fabs(glm::dot(glm::normalize(foot), other.n)));
      if (std::fabs(glm::dot(rel, other.u)) > other.hu - 2 * spacing ||
          std::fabs(glm::dot(rel, other.v)) > other.hv - 2 * spacing)
        continue;
      float hi = std::sqrt(gap * gap + spacing * spacing) + 1e-4f;
      EXPECT_GE(ex.d[o], gap - 1e-4f) << x << "," << y;
      EXPECT_LE(ex.d[o], hi) << x << "," << y;
      EXPECT_EQ(ex.id[o], a == 1 ? 2u : 1u);
      ++checked;
    }
  EXPECT_GT(checked, 1500);
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i << ": " << ex.d[i] << " vs " << gr.d[i];
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
  }
}

// Sphere above a plane: a visible sphere point s is (s.y - plane) from the
// plane (its foot point is captured: inside the frustum); a visible plane
// point q is |q - c| - r from the sphere. Fragments are exact surface points,
// so no result may be below the true distance; above it by at most the local
// fragment spacing.
TEST(Kernels, SphereAbovePlane) {
  ViewParams view = make_test_view(96, 96);
  const float radius = 1.5f, plane_y = -1.0f, r = 0.6f;
  glm::vec3 c(0.2f, -0.1f, -4.0f);  // gap to the plane: 0.3
  Shape pl = quad(1, glm::vec3(0, plane_y, -5), glm::vec3(0, 1, 0), glm::vec3(1, 0, 0), 6.0f, 6.0f);
  Shape sp = sphere(2, c, r);
  FragmentBufferData d = build_scene(view, {pl, sp});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  Result gr = run(fb, view, params(KernelType::Grid, radius));
  int checked_sphere = 0, checked_plane = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t a = d.visible_id[o];
      if (a == 0) continue;
      glm::vec3 p = view.view_position(float(x), float(y), d.visible_depth[o]);
      float truth, tol;
      if (a == 2) {
        truth = p.y - plane_y;
        glm::vec3 foot(p.x, plane_y, p.z);
        float cosg = std::fabs(glm::normalize(foot).y);  // grazing view of the plane
        tol = 1.5f / (view.pixels_per_metre(-foot.z) * cosg);
        ++checked_sphere;
      } else {
        truth = glm::length(p - c) - r;
        glm::vec3 s = c + r * glm::normalize(p - c);
        float cosg = std::fabs(glm::dot(glm::normalize(s), glm::normalize(s - c)));
        if (cosg < 0.2f) continue;  // the sphere's foot point is near its silhouette: sparse samples
        tol = 1.5f / (view.pixels_per_metre(-s.z) * cosg);
        ++checked_plane;
      }
      if (truth + tol >= radius) continue;
      EXPECT_GE(ex.d[o], truth - 1e-4f) << x << "," << y << " id " << a;
      EXPECT_LE(ex.d[o], truth + tol) << x << "," << y << " id " << a;
    }
  EXPECT_GT(checked_sphere, 300);
  EXPECT_GT(checked_plane, 1000);
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i;
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
  }
}

// exact-image and grid (every cell size, naive too) against the CPU brute
// force, and grid == exact-image bit for bit, on scenes of many small
// objects several layers deep.
TEST(Kernels, GridEqualsExactImageOnRandomScenes) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    ViewParams view = make_test_view(64, 48, seed == 3 ? 6 : 0);
    FragmentBufferData d = build_scene(view, random_scene(seed, 40));
    FragmentBuffer fb = upload_fragment_buffer(d);
    const float radius = seed == 2 ? 0.3f : 0.9f;
    Result ref = reference(d, view, radius);
    Result ex = run(fb, view, params(KernelType::ExactImage, radius));
    expect_matches_reference(ex, ref, "exact-image");
    for (float fraction : {0.0f, 1.0f, 0.5f, 0.25f, 0.125f, -1.0f}) {
      KernelParams p = params(KernelType::Grid, radius);
      p.grid_naive = fraction < 0.0f;
      p.grid_cell_fraction = std::max(fraction, 0.0f);
      Result gr = run(fb, view, p);
      int mismatches = 0;
      for (size_t i = 0; i < ex.d.size(); ++i)
        if (!same_bits(ex.d[i], gr.d[i]) || ex.id[i] != gr.id[i]) {
          if (++mismatches <= 3)
            ADD_FAILURE() << "seed " << seed << " fraction " << fraction << " pixel " << i << ": exact " << ex.d[i]
                          << " id " << ex.id[i] << ", grid " << gr.d[i] << " id " << gr.id[i];
        }
      EXPECT_EQ(mismatches, 0) << "seed " << seed << " fraction " << fraction;
    }
  }
}

// Past the texture-buffer limit the kernels fall back to the pool's SSBOs
// and the grid to the hashed cells: the same bits either way.
TEST(Kernels, TextureBufferLimitFallsBackWithTheSameResults) {
  ViewParams view = make_test_view(48, 40);
  FragmentBufferData d = build_scene(view, random_scene(13, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.7f;
  std::vector<Result> views, fallback;
  const KernelType kinds[] = {KernelType::Grid, KernelType::ExactImage, KernelType::Halton};
  for (KernelType k : kinds) {
    views.push_back(run(fb, view, params(k, radius, 16)));
    EXPECT_TRUE(kernels().stats().pool_textures);
    if (k == KernelType::Grid) {
      EXPECT_TRUE(kernels().stats().grid_octree);
    }
  }
  // Below the fragment count (pool through SSBOs) and below the octree's
  // texels (hashed grid).
  kernels().set_texture_buffer_limit(d.fragments.size() / 2);
  for (KernelType k : kinds) {
    fallback.push_back(run(fb, view, params(k, radius, 16)));
    EXPECT_FALSE(kernels().stats().pool_textures);
    EXPECT_FALSE(kernels().stats().grid_octree);
  }
  kernels().set_texture_buffer_limit(~uint64_t(0));
  for (size_t n = 0; n < views.size(); ++n) {
    int finite = 0;
    for (size_t i = 0; i < views[n].d.size(); ++i) {
      EXPECT_TRUE(same_bits(views[n].d[i], fallback[n].d[i])) << to_string(kinds[n]) << " pixel " << i;
      EXPECT_EQ(views[n].id[i], fallback[n].id[i]) << to_string(kinds[n]) << " pixel " << i;
      finite += std::isfinite(views[n].d[i]);
    }
    EXPECT_GT(finite, 100) << to_string(kinds[n]);
  }
  // Back at the driver's limit: the octree again.
  run(fb, view, params(KernelType::Grid, radius));
  EXPECT_TRUE(kernels().stats().grid_octree);
}

// Exact ties: every fragment of the odd objects doubled at the same pixel
// and depth under another id (id + 1000, stored before it), and only the even
// objects queried. Wherever an odd object is nearest, its copy is exactly as
// near, and the smaller id must win in both exact-image and grid (the
// octree's leaves hold both copies: they have the same point) — bit for
// bit, ids and witness points included.
TEST(Kernels, GridBreaksExactTiesLikeExactImage) {
  ViewParams view = make_test_view(48, 40);
  FragmentBufferData d = build_scene(view, random_scene(5, 30));
  FragmentBufferData twin = d;
  twin.fragments.clear();
  for (size_t p = 0; p + 1 < d.offsets.size(); ++p) {
    twin.offsets[p] = uint32_t(twin.fragments.size());
    for (uint32_t i = d.offsets[p]; i < d.offsets[p + 1]; ++i) {
      // The copy first: a search that kept the first of equals would pick it.
      const Fragment f = d.fragments[i];
      if ((f.id_flags & kObjectIdMask) % 2 == 1)
        twin.fragments.push_back({f.depth, (f.id_flags & kFrontFacingBit) | ((f.id_flags & kObjectIdMask) + 1000u)});
      twin.fragments.push_back(f);
    }
  }
  twin.offsets.back() = uint32_t(twin.fragments.size());
  derive_visible_surface(twin);
  FragmentBuffer fb = upload_fragment_buffer(twin);
  KernelParams p = params(KernelType::ExactImage, 0.8f);
  for (uint32_t id = 2; id <= 30; id += 2) p.query_set.push_back(id);
  Result ex = run(fb, view, p);
  std::vector<glm::vec3> ex_q = kernels().read_nearest_point();
  p.kernel = KernelType::Grid;
  Result gr = run(fb, view, p);
  std::vector<glm::vec3> gr_q = kernels().read_nearest_point();
  int finite = 0, tied = 0;
  for (size_t i = 0; i < ex.d.size(); ++i) {
    EXPECT_TRUE(same_bits(ex.d[i], gr.d[i])) << i;
    EXPECT_EQ(ex.id[i], gr.id[i]) << i;
    if (!std::isfinite(ex.d[i])) continue;
    ++finite;
    tied += gr.id[i] % 2 == 1;
    EXPECT_LT(gr.id[i], 1000u) << "pixel " << i << ": the tie went to the copy";
    EXPECT_TRUE(same_bits(ex_q[i].x, gr_q[i].x) && same_bits(ex_q[i].y, gr_q[i].y) && same_bits(ex_q[i].z, gr_q[i].z))
        << i;
  }
  EXPECT_GT(finite, 200);
  EXPECT_GT(tied, 50);  // pixels whose nearest object is a doubled one
}


}  // namespace
