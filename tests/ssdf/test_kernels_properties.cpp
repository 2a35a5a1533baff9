// test_kernels_properties.cpp — properties of the SSDF kernels on llvmpipe
// (docs/architecture.md §2, §4): sampling kernels bound exact-image from
// above, refinement, clear/NaN pixels, query and environment sets, guard
// band, X-ray, directed, resumed passes, the A-buffer path, bad parameters.
// Scenes: kernel_test_scenes.hpp (see test_kernels.cpp).
#include "kernel_test_scenes.hpp"

namespace {

// Sampling kernels are upper bounds of exact-image on every pixel.
TEST(Kernels, SamplingIsUpperBound) {
  ViewParams view = make_test_view(64, 64);
  FragmentBufferData d = build_scene(view, random_scene(11, 40));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.7f;
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  for (KernelType k : {KernelType::Random, KernelType::Halton}) {
    for (uint32_t frame : {0u, 5u}) {
      KernelParams p = params(k, radius, 32);
      p.frame = frame;
      Result s = run(fb, view, p);
      int finite = 0;
      for (size_t i = 0; i < ex.d.size(); ++i) {
        if (std::isnan(ex.d[i])) {
          EXPECT_TRUE(std::isnan(s.d[i]));
          continue;
        }
        ASSERT_FALSE(std::isnan(s.d[i])) << i;
        EXPECT_GE(s.d[i], ex.d[i]) << to_string(k) << " pixel " << i;
        finite += std::isfinite(s.d[i]);
      }
      EXPECT_GT(finite, 200) << to_string(k);
    }
  }
}

// Refinement: frame to frame never increases, and converges to
// exact-image as samples accumulate.
TEST(Kernels, RefinementConverges) {
  ViewParams view = make_test_view(48, 48);
  FragmentBufferData d = build_scene(view, random_scene(5, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.5f;
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  size_t finite_exact = 0;
  for (float v : ex.d) finite_exact += std::isfinite(v);
  ASSERT_GT(finite_exact, 300u);
  for (KernelType k : {KernelType::Halton, KernelType::Random}) {
    Result prev;
    double first_excess = 0, last_excess = 0;
    size_t last_equal = 0;
    const int frames = 40;
    for (int f = 0; f < frames; ++f) {
      KernelParams p = params(k, radius, 16);
      p.frame = uint32_t(f);
      Result cur = run(fb, view, p, /*refine=*/f > 0);
      EXPECT_EQ(kernels().stats().frames_accumulated, f + 1);
      EXPECT_EQ(kernels().stats().accumulated_samples, uint64_t(16 * (f + 1)));
      double excess = 0;
      size_t equal = 0;
      for (size_t i = 0; i < cur.d.size(); ++i) {
        if (std::isnan(ex.d[i])) continue;
        EXPECT_GE(cur.d[i], ex.d[i]);
        if (f > 0) {
          EXPECT_LE(cur.d[i], prev.d[i]) << to_string(k) << " frame " << f << " pixel " << i;
        }
        if (std::isfinite(ex.d[i])) {
          excess += std::min(double(cur.d[i]), double(radius)) - ex.d[i];
          equal += cur.d[i] == ex.d[i];
        }
      }
      if (f == 0) first_excess = excess;
      last_excess = excess;
      last_equal = equal;
      prev = cur;
    }
    EXPECT_LT(last_excess, 0.25 * first_excess) << to_string(k);
    // Nearly every pixel reaches the exact value (some nearest fragments lie
    // outside the sampling disk r(x): those can only be found by exact-image).
    EXPECT_GE(double(last_equal), 0.85 * double(finite_exact)) << to_string(k);
  }
  // refine=false starts over.
  run(fb, view, params(KernelType::Halton, radius, 16), false);
  EXPECT_EQ(kernels().stats().frames_accumulated, 1);
}

TEST(Kernels, ClearBeyondRadiusAndNaNOnBackground) {
  ViewParams view = make_test_view(48, 48);
  Shape a = quad(1, glm::vec3(-0.8f, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 0.4f, 0.4f);
  Shape b = quad(2, glm::vec3(0.8f, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 0.4f, 0.4f);
  FragmentBufferData d = build_scene(view, {a, b});  // 0.8 m apart
  FragmentBuffer fb = upload_fragment_buffer(d);
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed, KernelType::XRay, KernelType::XRayBack}) {
    Result r = run(fb, view, params(k, 0.79f, 16));
    int surf = 0;
    for (size_t i = 0; i < r.d.size(); ++i) {
      if (d.visible_id[i] == 0) {
        EXPECT_TRUE(std::isnan(r.d[i])) << to_string(k);
        EXPECT_EQ(r.id[i], 0u);
      } else {
        EXPECT_TRUE(std::isinf(r.d[i]) && r.d[i] > 0) << to_string(k) << " " << r.d[i];
        EXPECT_EQ(r.id[i], 0u);
        ++surf;
      }
    }
    EXPECT_GT(surf, 100);
  }
  // With D above the gap the facing edges become finite.
  Result r = run(fb, view, params(KernelType::Grid, 1.0f));
  int finite = 0;
  for (float v : r.d) finite += std::isfinite(v);
  EXPECT_GT(finite, 10);
}

TEST(Kernels, QueryAndEnvironmentSets) {
  ViewParams view = make_test_view(64, 48);
  std::vector<Shape> shapes = random_scene(21, 24);
  FragmentBufferData d = build_scene(view, shapes);
  FragmentBuffer fb = upload_fragment_buffer(d);
  const float radius = 0.8f;
  std::vector<uint32_t> query = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  std::vector<uint32_t> env = {3, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20};
  Result all = run(fb, view, params(KernelType::Grid, radius));
  KernelParams pq = params(KernelType::Grid, radius);
  pq.query_set = query;
  Result q = run(fb, view, pq);
  KernelParams pe = params(KernelType::Grid, radius);
  pe.environment_set = env;
  Result e = run(fb, view, pe);
  KernelParams pee = pe;
  pee.kernel = KernelType::ExactImage;
  Result ee = run(fb, view, pee);
  expect_matches_reference(e, reference(d, view, radius, {}, env), "grid with environment set");
  int queried = 0, unqueried = 0, env_changed = 0;
  for (size_t i = 0; i < all.d.size(); ++i) {
    uint32_t a = d.visible_id[i];
    if (a == 0) continue;
    if (in_set(query, a)) {
      EXPECT_TRUE(same_bits(q.d[i], all.d[i]));  // query set changes nothing else
      EXPECT_EQ(q.id[i], all.id[i]);
      ++queried;
    } else {
      EXPECT_TRUE(std::isnan(q.d[i]));
      ++unqueried;
    }
    // The environment only removes candidates: never nearer, and the
    // nearest id is an environment object.
    EXPECT_GE(e.d[i], all.d[i]);
    if (std::isfinite(e.d[i])) {
      EXPECT_TRUE(in_set(env, e.id[i])) << e.id[i];
    }
    if (e.d[i] == all.d[i]) {
      EXPECT_TRUE(!std::isfinite(all.d[i]) || in_set(env, all.id[i]));
    }
    env_changed += e.d[i] != all.d[i];
    EXPECT_TRUE(same_bits(e.d[i], ee.d[i]));
  }
  EXPECT_GT(queried, 100);
  EXPECT_GT(unqueried, 100);
  EXPECT_GT(env_changed, 100);
  KernelParams bad = pq;
  bad.query_set = {0};
  EXPECT_THROW(kernels().run(fb, view, bad, false), std::invalid_argument);
}

// An object just outside the view counts only with a guard band, and only
// near the edge it is beside.
TEST(Kernels, GuardBand) {
  const int w = 64, h = 48, guard = 12;
  const float radius = 0.5f;
  // Wall across the view at depth 3; a post just right of the frustum.
  ViewParams v0 = make_test_view(w, h, 0), vg = make_test_view(w, h, guard);
  float half_w = 3.0f * v0.tan_half_fov_y * v0.aspect;
  Shape wall = quad(1, glm::vec3(0, 0, -3), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 5.0f, 5.0f);
  Shape post = box(2, glm::vec3(half_w + 0.05f, -0.5f, -2.9f), glm::vec3(half_w + 0.2f, 0.5f, -2.7f));
  FragmentBufferData d0 = build_scene(v0, {wall, post}), dg = build_scene(vg, {wall, post});
  FragmentBuffer f0 = upload_fragment_buffer(d0), fg = upload_fragment_buffer(dg);
  for (KernelType k : {KernelType::ExactImage, KernelType::Grid}) {
    Result r0 = run(f0, v0, params(k, radius));
    Result rg = run(fg, vg, params(k, radius));
    int changed = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        size_t o = size_t(y) * w + x;
        EXPECT_TRUE(std::isinf(r0.d[o])) << "no guard: the post is invisible to pixel " << x << "," << y;
        if (rg.d[o] != r0.d[o]) {
          ++changed;
          EXPECT_GE(x, w - 16) << "guard band changed a pixel far from the right edge";
          EXPECT_EQ(rg.id[o], 2u);
        }
      }
    EXPECT_GT(changed, 50) << to_string(k);
  }
}

// Box inside a box, a plane behind both: X-ray measures from the visible
// (front) face to the next other-object fragment behind it on the same
// pixel; X-ray-back from the outer box's back face.
TEST(Kernels, XRayBoxInBox) {
  ViewParams view = make_test_view(64, 64, 0, 40.0f);
  Shape outer = box(1, glm::vec3(-1, -1, -6), glm::vec3(1, 1, -4));
  Shape inner = box(2, glm::vec3(-0.3f, -0.3f, -5.2f), glm::vec3(0.3f, 0.3f, -4.8f));
  Shape back = quad(3, glm::vec3(0, 0, -7), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), 5.0f, 5.0f);
  FragmentBufferData d = build_scene(view, {outer, inner, back});
  FragmentBuffer fb = upload_fragment_buffer(d);
  Result xr = run(fb, view, params(KernelType::XRay, 5.0f));
  Result xb = run(fb, view, params(KernelType::XRayBack, 5.0f));
  int through_inner = 0, beside = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      if (d.visible_id[o] != 1) continue;
      glm::vec3 dir = view.view_position(float(x), float(y), 1.0f);
      float len = glm::length(dir);
      // Does the pixel's ray cross the inner box's front face?
      glm::vec3 at = dir * 4.8f;
      bool hits_inner = std::fabs(at.x) < 0.3f && std::fabs(at.y) < 0.3f;
      glm::vec3 at_back = dir * 6.0f;
      bool through_back = std::fabs(at_back.x) < 1.0f && std::fabs(at_back.y) < 1.0f;
      if (!through_back) continue;  // rays leaving by a side wall
      if (hits_inner) {
        EXPECT_NEAR(xr.d[o], 0.8f * len, 1e-4f);
        EXPECT_EQ(xr.id[o], 2u);
        ++through_inner;
      } else {
        EXPECT_NEAR(xr.d[o], 3.0f * len, 1e-4f);
        EXPECT_EQ(xr.id[o], 3u);
        ++beside;
      }
      // From the back face (depth 6) the inner box is in front: only the plane.
      EXPECT_NEAR(xb.d[o], 1.0f * len, 1e-4f);
      EXPECT_EQ(xb.id[o], 3u);
    }
  EXPECT_GT(through_inner, 50);
  EXPECT_GT(beside, 200);
}

// Directed along the normal between parallel planes: a small quad B floats d
// in front of a big tilted quad A (along A's camera-facing normal). Visible
// A pixels whose normal ray meets B's interior get d; B's own normal rays
// leave towards the camera and meet nothing.
TEST(Kernels, DirectedBetweenParallelPlanes) {
  ViewParams view = make_test_view(96, 96);
  const float gap = 0.3f, radius = 1.0f;
  glm::vec3 n = glm::normalize(glm::vec3(std::sin(glm::radians(50.0f)), 0.0f, std::cos(glm::radians(50.0f))));
  Shape a = quad(1, glm::vec3(0, 0, -3), n, glm::vec3(1, 0, 0), 1.5f, 1.5f);
  Shape b = quad(2, glm::vec3(0, 0, -3) + gap * n, n, glm::vec3(1, 0, 0), 0.5f, 0.5f);
  FragmentBufferData d = build_scene(view, {a, b});
  FragmentBuffer fb = upload_fragment_buffer(d);
  KernelParams p = params(KernelType::Directed, radius);
  Result r = run(fb, view, p);
  KernelParams pc = p;
  pc.directed_cone = true;
  pc.samples = 16;
  pc.cone_half_angle_deg = 20.0f;
  Result rc = run(fb, view, pc);
  Result ex = run(fb, view, params(KernelType::ExactImage, radius));
  int hit_b = 0, on_b = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      size_t o = size_t(y) * view.width + x;
      uint32_t id = d.visible_id[o];
      if (id == 0) continue;
      if (!std::isnan(ex.d[o])) {
        EXPECT_GE(r.d[o], ex.d[o]);  // a hit is a real fragment: never below exact-image
        EXPECT_GE(rc.d[o], ex.d[o]);
      }
      if (id == 2) {
        EXPECT_TRUE(std::isinf(r.d[o])) << x << "," << y;
        ++on_b;
        continue;
      }
      glm::vec3 pt = view.view_position(float(x), float(y), d.visible_depth[o]);
      glm::vec3 rel = pt + gap * n - b.c;
      float z = -(pt + gap * n).z;
      float spacing = 1.0f / (view.pixels_per_metre(z) * std::fabs(glm::dot(glm::normalize(pt + gap * n), n)));
      if (std::fabs(glm::dot(rel, b.u)) > b.hu - 2 * spacing || std::fabs(glm::dot(rel, b.v)) > b.hv - 2 * spacing)
        continue;
      EXPECT_GE(r.d[o], gap - 1e-4f) << x << "," << y;
      EXPECT_LE(r.d[o], std::sqrt(gap * gap + 4 * spacing * spacing) + 1e-4f) << x << "," << y;
      EXPECT_EQ(r.id[o], 2u);
      EXPECT_LE(rc.d[o], r.d[o] + 2 * spacing);  // the cone holds (nearly) the normal direction
      ++hit_b;
    }
  EXPECT_GT(hit_b, 100);
  EXPECT_GT(on_b, 100);
}

// llvmpipe ends every loop of an invocation after 65535 iterations in total;
// the kernels work in budgeted passes instead. A tiny budget forces many
// passes: the results must be bit-identical to one-pass runs.
TEST(Kernels, ResumedPassesGiveIdenticalResults) {
  ViewParams view = make_test_view(32, 24, 2);
  FragmentBufferData d = build_scene(view, random_scene(9, 30));
  FragmentBuffer fb = upload_fragment_buffer(d);
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed}) {
    for (int variant = 0; variant < 2; ++variant) {
      KernelParams p = params(k, 0.6f, 8);
      if (variant == 1 && k == KernelType::Grid) p.grid_naive = true;
      if (variant == 1 && k == KernelType::Directed) p.directed_cone = true;
      if (variant == 1 && k != KernelType::Grid && k != KernelType::Directed) continue;
      Result one = run(fb, view, p);
      EXPECT_EQ(kernels().stats().passes, 1) << to_string(k);
      const uint32_t budget = kernels().iteration_budget();
      kernels().set_iteration_budget(2);
      Result many = run(fb, view, p);
      int passes = kernels().stats().passes;
      kernels().set_iteration_budget(budget);
      EXPECT_GT(passes, 2) << to_string(k);
      int finite = 0;
      for (size_t i = 0; i < one.d.size(); ++i) {
        EXPECT_TRUE(same_bits(one.d[i], many.d[i])) << to_string(k) << " variant " << variant << " pixel " << i;
        EXPECT_EQ(one.id[i], many.id[i]);
        finite += std::isfinite(one.d[i]);
      }
      EXPECT_GT(finite, k == KernelType::Directed ? 5 : 20) << to_string(k);
    }
  }
  EXPECT_THROW(kernels().set_iteration_budget(0), std::invalid_argument);
}

// Through the real A-buffer (every mode): two parallel quads of different
// objects d apart, seen obliquely. grid == exact-image bit for bit on the
// captured buffer, exact-image matches a CPU brute force over the downloaded
// fragments, and pixels whose foot point lies inside the other quad see d.
TEST(Kernels, ThroughTheABuffer) {
  ssdf_test::gl_context();
  const float gap = 0.2f, radius = 0.8f;
  // Quad in the z = 0 plane, counter-clockwise from +z; object B sits gap
  // behind A along A's normal, larger so it shows around A.
  auto quad_mesh = [](float h) {
    const float pos[] = {-h, -h, 0, h, -h, 0, h, h, 0, -h, h, 0};
    const uint32_t idx[] = {0, 1, 2, 0, 2, 3};
    return GpuMesh(pos, idx);
  };
  GpuMesh ma = quad_mesh(0.8f), mb = quad_mesh(1.4f);
  glm::mat4 tilt = glm::rotate(glm::mat4(1.0f), glm::radians(35.0f), glm::vec3(0, 1, 0));
  glm::mat4 model_b = tilt * glm::translate(glm::mat4(1.0f), glm::vec3(0, 0, -gap));
  DrawItem items[] = {{&ma, 1u, tilt}, {&mb, 2u, model_b}};
  Camera cam;
  cam.position = {0.3f, 0.2f, 4.0f};
  cam.target = {0, 0, 0};
  cam.width = 64;
  cam.height = 64;
  cam.near = 0.1f;
  cam.far = 50.0f;
  ViewParams view = make_view(cam, 0);
  glm::mat4 view_to_world = glm::inverse(view.view);
  for (ABufferMode mode : {ABufferMode::LinkedList, ABufferMode::TwoPass, ABufferMode::StencilRouted}) {
    ABufferOptions opt;
    opt.mode = mode;
    ABuffer abuf(ssdf_test::gl_context(), opt);
    const FragmentBuffer& fb = abuf.capture(view, items);
    FragmentBufferData d = download_fragment_buffer(fb);
    Result ex = run(fb, view, params(KernelType::ExactImage, radius));
    Result gr = run(fb, view, params(KernelType::Grid, radius));
    for (size_t i = 0; i < ex.d.size(); ++i) {
      ASSERT_TRUE(same_bits(ex.d[i], gr.d[i])) << to_string(mode) << " pixel " << i;
      ASSERT_EQ(ex.id[i], gr.id[i]);
    }
    if (mode == ABufferMode::StencilRouted) continue;  // edge pixels may mis-route on llvmpipe (docs/architecture.md §8)
    expect_matches_reference(ex, reference(d, view, radius), to_string(mode));
    int checked = 0;
    for (int y = 0; y < view.height; ++y)
      for (int x = 0; x < view.width; ++x) {
        size_t o = size_t(y) * view.width + x;
        uint32_t a = d.visible_id[o];
        if (a == 0) continue;
        glm::vec3 pw = glm::vec3(view_to_world * glm::vec4(view.view_position(float(x), float(y), d.visible_depth[o]), 1.0f));
        // Local coordinates in the quads' frame: (u, v) in-plane, w along n.
        glm::vec3 local = glm::vec3(glm::inverse(tilt) * glm::vec4(pw, 1.0f));
        float half_other = a == 1 ? 1.4f : 0.8f;
        float margin = 0.1f;  // a few fragment spacings at this distance
        if (std::fabs(local.x) > half_other - margin || std::fabs(local.y) > half_other - margin) continue;
        EXPECT_GE(ex.d[o], gap - 2e-3f) << to_string(mode) << " " << x << "," << y;
        EXPECT_LE(ex.d[o], gap + 0.02f) << to_string(mode) << " " << x << "," << y;
        EXPECT_EQ(ex.id[o], a == 1 ? 2u : 1u);
        ++checked;
      }
    EXPECT_GT(checked, 300) << to_string(mode);
  }
}

TEST(Kernels, RejectsBadParameters) {
  ViewParams view = make_test_view(16, 16);
  FragmentBufferData d = build_scene(view, random_scene(3, 4));
  FragmentBuffer fb = upload_fragment_buffer(d);
  EXPECT_THROW(kernels().run(fb, make_test_view(17, 16), params(KernelType::Grid, 1.0f), false),
               std::invalid_argument);
  EXPECT_THROW(kernels().run(fb, view, params(KernelType::Grid, 0.0f), false), std::invalid_argument);
  EXPECT_THROW(kernels().run(fb, view, params(KernelType::Halton, 1.0f, 0), false), std::invalid_argument);
}

}  // namespace
