// The client library against the real ssdfd: the clearance report, deadlines,
// cancellation and the asynchronous interface.
#include "client_fixture.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

// The clearance report against what the images imply: A(x) from query-set
// renders (pixels of query set {k} are exactly those whose visible object is
// k), n(x) and d(x) from the plain render; the same report from the per-pixel
// truth (protocol version 2, one pass) and by sphere tracing (point queries).
TEST(ClientLibrary, ClearanceReportEqualsWhatTheDistanceImageImplies) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
  ASSERT_EQ(c.welcome().version, 2);
  const protocol::SceneInfo si = c.scene_info();
  protocol::RenderRequest req;
  req.camera = test_camera(48);
  req.kernel = "grid";
  req.radius_m = 0.5f;
  req.threshold_m = 0.4f;
  const client::RenderOutput all = c.render(req);
  std::vector<uint32_t> visible(all.distance.pixels.size(), 0);
  for (uint32_t k : {1u, 2u}) {
    protocol::RenderRequest q = req;
    q.query_set = {k};
    const client::RenderOutput only = c.render(q);
    for (size_t i = 0; i < visible.size(); ++i)
      if (!std::isnan(only.distance.pixels[i])) visible[i] = k;
  }
  protocol::RenderRequest with_truth = req;
  with_truth.outputs |= protocol::kOutTruth | protocol::kOutErrorBound;
  const client::RenderOutput truth_out = c.render(with_truth);
  ASSERT_EQ(truth_out.visible_id.pixels.size(), visible.size());
  EXPECT_EQ(truth_out.visible_id.pixels, visible);  // A(x) as the query sets imply
  EXPECT_TRUE(same_bits(truth_out.distance.pixels, all.distance.pixels));
  struct Truth {
    float min = INFINITY;
    uint64_t pixels = 0;
  };
  std::map<std::pair<uint32_t, uint32_t>, Truth> truth;
  uint64_t under = 0;
  for (size_t i = 0; i < visible.size(); ++i) {
    const float d = all.distance.pixels[i];
    if (!(std::isfinite(d) && d < req.threshold_m)) continue;
    ++under;
    const uint32_t v = visible[i], n = all.nearest_id.pixels[i];
    Truth& t = truth[{std::min(v, n), std::max(v, n)}];
    ++t.pixels;
    t.min = std::min(t.min, d);
  }
  ASSERT_GT(under, 0u);
  auto on_box = [](const protocol::Vec3& p, uint32_t id, float tol) {
    const float lo = id == 1 ? -0.5f : 0.8f, hi = id == 1 ? 0.5f : 1.8f;
    const float c = 0.5f * (lo + hi);
    const float cheb = std::max({std::abs(p[0] - c), std::abs(p[1]), std::abs(p[2])});
    return std::abs(cheb - 0.5f) <= tol;
  };
  const client::ClearanceReport traced = client::clearance_report(c, req.camera, all, req.threshold_m, &si);
  const client::ClearanceReport direct = client::clearance_report(c, req.camera, truth_out, req.threshold_m, &si);
  for (const client::ClearanceReport* rep : {&traced, &direct}) {
    EXPECT_EQ(rep->pixels_under, under);
    EXPECT_EQ(rep->pixels_unresolved, 0u);
    ASSERT_EQ(rep->pairs.size(), truth.size());
    for (const auto& p : rep->pairs) {
      auto it = truth.find({p.a, p.b});
      ASSERT_NE(it, truth.end()) << p.a << "," << p.b;
      EXPECT_LT(p.a, p.b);
      EXPECT_EQ(p.min_m, it->second.min);
      EXPECT_EQ(p.pixels, it->second.pixels);
      EXPECT_EQ(all.distance.at(p.pixel_x, p.pixel_y), it->second.min);
      EXPECT_EQ(p.name_a, p.a == 1 ? "box_a" : "box_b");
      // Both witnesses lie on their boxes, about d apart (the kernel's
      // witness is on the fragment mesh: within the error bound).
      EXPECT_TRUE(on_box(p.witness_a, p.a, 2e-3f)) << p.witness_a[0] << " " << p.witness_a[1] << " " << p.witness_a[2];
      EXPECT_TRUE(on_box(p.witness_b, p.b, 2e-3f)) << p.witness_b[0] << " " << p.witness_b[1] << " " << p.witness_b[2];
      const float sep = std::hypot(p.witness_a[0] - p.witness_b[0], p.witness_a[1] - p.witness_b[1],
                                   p.witness_a[2] - p.witness_b[2]);
      EXPECT_NEAR(sep, p.min_m, 0.02f);
    }
  }
  // The grid's error bound: stated, and every finite pixel is within it of
  // the exact distance from its visible point (the server's point queries).
  ASSERT_GT(truth_out.error_bound_m, 0.0f);
  EXPECT_NE(truth_out.stats_json.find("\"error_bound\""), std::string::npos);
  protocol::PointQuery q;
  std::vector<size_t> idx;
  for (size_t i = 0; i < visible.size(); ++i) {
    const float d = truth_out.distance.pixels[i];
    if (!std::isfinite(d)) continue;
    const client::PixelRay ray = client::pixel_ray(req.camera, float(i % 48), float(i / 48));
    const float z = truth_out.depth.pixels[i];
    q.points.push_back({ray.origin[0] + z * ray.dir[0], ray.origin[1] + z * ray.dir[1], ray.origin[2] + z * ray.dir[2]});
    q.exclude_object = 0;
    idx.push_back(i);
  }
  ASSERT_FALSE(idx.empty());
  for (uint32_t obj : {1u, 2u}) {
    protocol::PointQuery qo = q;
    qo.environment_set = {obj == 1 ? 2u : 1u};
    const auto res = c.point_query(qo);
    for (size_t j = 0; j < idx.size(); ++j) {
      if (truth_out.visible_id.pixels[idx[j]] != obj) continue;
      const float d = truth_out.distance.pixels[idx[j]], exact = res.distance[j];
      EXPECT_GE(d, exact - 1e-4f) << "pixel " << idx[j];
      EXPECT_LE(d, exact + truth_out.error_bound.pixels[idx[j]] + 1e-4f) << "pixel " << idx[j];
    }
  }
  // CSV: header + one row per pair; JSON: the model-wide report's fields.
  const std::string csv = client::clearance_csv(direct);
  EXPECT_EQ(size_t(std::count(csv.begin(), csv.end(), '\n')), direct.pairs.size() + 1);
  const auto j = nlohmann::json::parse(client::clearance_json(direct));
  for (const char* field : {"objects", "object_names", "distance_m", "witness_a", "witness_b", "kind"})
    EXPECT_TRUE(j["pairs"][0].contains(field)) << field;
}

TEST(ClientLibrary, DeadlineCancellationAndAsync) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
  protocol::RenderRequest big;
  big.camera = test_camera(256);
  big.kernel = "random";
  big.samples = 512;
  big.radius_m = 0.5f;
  client::CallOptions quick;
  quick.timeout_ms = 1;
  try {
    c.render(big, quick);
    ADD_FAILURE() << "a 256^2 render answered within 1 ms";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Timeout) << e.what();
  }
  client::CallOptions cancelled;
  cancelled.cancel = client::CancelToken();
  cancelled.cancel->cancel();
  try {
    c.render(big, cancelled);
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::Cancelled) << e.what();
  }
  // The connection is still in step: late answers of both were dropped.
  protocol::RenderRequest small;
  small.camera = test_camera(16);
  small.radius_m = 0.5f;
  EXPECT_EQ(c.render(small).distance.pixels.size(), 256u);

  // Async: two submits; the second supersedes the first if it was still queued.
  const uint64_t a = c.submit_render(big), b = c.submit_render(small);
  std::map<uint64_t, bool> answers;
  while (answers.size() < 2) {
    auto ans = c.poll(60000);
    ASSERT_TRUE(ans.has_value());
    if (!ans->ok()) {
      const auto& e = std::get<client::Error>(ans->result);
      EXPECT_TRUE(e.code() == protocol::ErrorCode::Superseded) << e.what();
    }
    answers[ans->request_id] = ans->ok();
  }
  EXPECT_TRUE(answers.count(a) && answers.count(b));
  EXPECT_TRUE(answers[b]);
  EXPECT_EQ(c.outstanding(), 0u);
}

#endif  // SSDF_HAVE_SSDFD
