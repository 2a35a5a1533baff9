// The client library against the real ssdfd: the clearance report, deadlines,
// cancellation and the asynchronous interface.
#include "client_fixture.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

// The clearance report against what the images imply: A(x) from query-set
// renders (pixels of query set {k} are exactly those whose visible object is
// k), n(x) and d(x) from the plain render.
TEST(ClientLibrary, ClearanceReportEqualsWhatTheDistanceImageImplies) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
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
  struct Truth {
    float min = INFINITY;
    int px = -1, py = -1;
    uint64_t pixels = 0;
  };
  std::map<std::pair<uint32_t, uint32_t>, Truth> truth;
  uint64_t under = 0;
  for (size_t i = 0; i < visible.size(); ++i) {
    const float d = all.distance.pixels[i];
    if (!(std::isfinite(d) && d < req.threshold_m)) continue;
    ++under;
    Truth& t = truth[{visible[i], all.nearest_id.pixels[i]}];
    ++t.pixels;
    if (d < t.min) {
      t.min = d;
      t.px = int(i % 48);
      t.py = int(i / 48);
    }
  }
  ASSERT_GT(under, 0u);
  const client::ClearanceReport rep = client::clearance_report(c, req.camera, all, req.threshold_m, &si);
  EXPECT_EQ(rep.pixels_under, under);
  EXPECT_EQ(rep.pixels_unresolved, 0u);
  ASSERT_EQ(rep.pairs.size(), truth.size());
  for (const auto& p : rep.pairs) {
    auto it = truth.find({p.a, p.b});
    ASSERT_NE(it, truth.end()) << p.a << "," << p.b;
    EXPECT_EQ(p.min_m, it->second.min);
    EXPECT_EQ(p.pixels, it->second.pixels);
    EXPECT_EQ(all.distance.at(p.pixel_x, p.pixel_y), it->second.min);
    EXPECT_EQ(p.name_a, p.a == 1 ? "box_a" : "box_b");
    // The witness point lies on the visible box's surface.
    const float lo = p.a == 1 ? -0.5f : 0.8f, hi = p.a == 1 ? 0.5f : 1.8f;
    EXPECT_GE(p.world[0], lo - 1e-3f);
    EXPECT_LE(p.world[0], hi + 1e-3f);
    EXPECT_NEAR(std::max({std::abs(p.world[1]), std::abs(p.world[2]), std::abs(p.world[0] - 0.5f * (lo + hi))}),
                0.5f, 1e-3f);
  }
  // CSV: header + one row per pair.
  const std::string csv = client::clearance_csv(rep);
  EXPECT_EQ(size_t(std::count(csv.begin(), csv.end(), '\n')), rep.pairs.size() + 1);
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
