// server::Server with the fake backend: per-session scene state, what reaches
// the renderer (progressive, deadline, failures) and refinement.
#include "server_fixture.hpp"

using namespace protocol;
using namespace test;

TEST(ServerLogic, SceneStateIsPerSessionAndReachesTheRenderer) {
  Fixture fx;
  SyncClient a = fx.client(), b = fx.client();
  const std::array<float, 16> moved{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 2, 0, 0, 1};  // +2 m in x
  Frame f = send_and_receive(a, encode(1, SetObjectTransform{2, moved}));
  EXPECT_EQ(f.type(), MessageType::Ack);
  EXPECT_EQ(send_and_receive(a, encode(2, SetAnimationTime{0.25})).type(), MessageType::Ack);
  // a renders in its state (fake: distance shifted by time + moved objects) ...
  auto ra = a.render(small_render(0.0f));
  ASSERT_EQ(ra.index(), 0u) << std::get<1>(ra).message;
  for (size_t i = 0; i < 256; ++i)
    ASSERT_EQ(std::get<0>(ra).distance[i], 0.25f + 1.0f + test::fake_distance(0.0f, i, 0)) << i;
  server::SessionScene seen = fx.fake->last_scene();
  EXPECT_EQ(seen.time_s, 0.25);
  ASSERT_EQ(seen.transforms.count(2), 1u);
  EXPECT_EQ(seen.transforms.at(2), moved);
  // ... b is untouched by a's state.
  expect_render_ok(b);
  EXPECT_EQ(fx.fake->last_scene(), server::SessionScene{});
  // Refinement keys on the scene state: a new pose starts over.
  RenderRequest r = small_render(0.0f);
  r.refine = true;
  ASSERT_EQ(a.render(r).index(), 0u);
  auto again = a.render(r);
  ASSERT_EQ(again.index(), 0u);
  EXPECT_TRUE(std::get<0>(again).refined);
  EXPECT_EQ(send_and_receive(a, encode(3, SetAnimationTime{0.5})).type(), MessageType::Ack);
  auto after = a.render(r);
  ASSERT_EQ(after.index(), 0u);
  EXPECT_FALSE(std::get<0>(after).refined);
  // An empty matrix restores the scene's own pose for that object.
  SetObjectTransform reset;
  reset.object_id = 2;
  reset.reset = true;
  EXPECT_EQ(send_and_receive(a, encode(4, reset)).type(), MessageType::Ack);
  ASSERT_EQ(a.render(small_render(0.0f)).index(), 0u);
  EXPECT_TRUE(fx.fake->last_scene().transforms.empty());
  EXPECT_EQ(fx.fake->last_scene().time_s, 0.5);
}

TEST(ServerLogic, SceneStateRequestsAreValidated) {
  Fixture fx;
  SyncClient c = fx.client();
  SetObjectTransform t{42, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}};
  EXPECT_EQ(code_of(send_and_receive(c, encode(1, t))), ErrorCode::UnknownObject);
  t.object_id = 2;
  t.matrix[3] = 0.5f;  // projective
  Frame f = send_and_receive(c, encode(2, t));
  EXPECT_EQ(code_of(f), ErrorCode::InvalidValue);
  EXPECT_NE(decode_error(f).value().message.find("affine"), std::string::npos);
  t.matrix = {0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // singular
  f = send_and_receive(c, encode(3, t));
  EXPECT_EQ(code_of(f), ErrorCode::InvalidValue);
  EXPECT_NE(decode_error(f).value().message.find("singular"), std::string::npos);
  t.matrix = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, NAN, 0, 0, 1};
  EXPECT_EQ(code_of(send_and_receive(c, encode(4, t))), ErrorCode::InvalidValue);
  EXPECT_EQ(code_of(send_and_receive(c, encode(5, SetAnimationTime{INFINITY}))), ErrorCode::InvalidValue);
  // Nothing of that reached the state.
  expect_render_ok(c);
  EXPECT_EQ(fx.fake->last_scene(), server::SessionScene{});
  PointQuery q;
  q.points = {{0, 0, 0}};
  EXPECT_EQ(code_of(send_and_receive(c, encode(6, q))), ErrorCode::Unsupported);  // the fake has no Embree
}

TEST(ServerLogic, ProgressiveAndDeadlineReachTheRenderer) {
  Fixture fx;
  SyncClient c = fx.client();
  RenderRequest r = small_render();
  auto res = c.render(r);
  ASSERT_EQ(res.index(), 0u);
  EXPECT_TRUE(std::get<0>(res).complete);
  EXPECT_EQ(fx.fake->last_wait_ms(), 0.0);  // no deadline: wait until complete
  r.progressive = true;
  res = c.render(r);
  ASSERT_EQ(res.index(), 0u);
  EXPECT_FALSE(std::get<0>(res).complete);  // the fake's "missing chunks" when asked not to wait
  r.progressive = false;
  r.deadline_ms = 5000;
  res = c.render(r);
  ASSERT_EQ(res.index(), 0u);
  EXPECT_GT(fx.fake->last_wait_ms(), 0.0);  // what is left of the deadline bounds the chunk wait
  EXPECT_LE(fx.fake->last_wait_ms(), 5000.0);
}

TEST(ServerLogic, BackendFailureIsAnInternalError) {
  Fixture fx;
  SyncClient c = fx.client();
  RenderRequest r = small_render();
  r.samples = 999;
  auto res = c.render(r);
  ASSERT_EQ(res.index(), 1u);
  EXPECT_EQ(std::get<1>(res).code, ErrorCode::Internal);
  EXPECT_NE(std::get<1>(res).message.find("fake renderer failure"), std::string::npos);
  expect_render_ok(c);
}

TEST(ServerLogic, RefinementAccumulatesFramesForTheSameView) {
  Fixture fx;
  SyncClient c = fx.client();
  RenderRequest r = small_render(0.5f);
  r.refine = true;
  std::vector<float> expect(256, INFINITY);
  for (int frame = 0; frame < 4; ++frame) {
    auto res = c.render(r);
    ASSERT_EQ(res.index(), 0u);
    const RenderResult& rr = std::get<0>(res);
    EXPECT_EQ(rr.refined, frame > 0);
    EXPECT_EQ(rr.frames_accumulated, frame + 1);
    EXPECT_EQ(rr.accumulated_samples, uint64_t(8 * (frame + 1)));
    for (size_t i = 0; i < 256; ++i) {
      expect[i] = std::min(expect[i], test::fake_distance(0.5f, i, uint32_t(frame)));
      ASSERT_EQ(rr.distance[i], expect[i]) << "frame " << frame << " pixel " << i;
    }
  }
  // A changed camera starts over.
  r.camera.position[1] = 2.0f;
  auto res = c.render(r);
  ASSERT_EQ(res.index(), 0u);
  EXPECT_FALSE(std::get<0>(res).refined);
  EXPECT_EQ(std::get<0>(res).frames_accumulated, 1);
  // refine = false never accumulates.
  r.refine = false;
  res = c.render(r);
  EXPECT_FALSE(std::get<0>(res).refined);
  // Refinement state is per session: another session starts fresh.
  SyncClient other = fx.client();
  r.refine = true;
  res = other.render(r);
  EXPECT_FALSE(std::get<0>(res).refined);
}
