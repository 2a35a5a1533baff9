// server::Server with the fake backend: the render queue end to end
// (supersede, cancel, deadlines, per-session limit); job_queue.hpp alone is
// in test_job_queue.cpp.
#include "server_fixture.hpp"

using namespace protocol;
using namespace test;

TEST(ServerLogic, NewerRenderSupersedesQueuedOlder) {
  Fixture fx;
  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render(0.0f)));
  ASSERT_TRUE(fx.fake->wait_started(1));  // 1 is "on the GPU"
  c.send(encode(2, small_render(1.0f)));  // queued
  c.send(encode(3, small_render(2.0f)));  // supersedes 2
  Frame f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 2u);
  EXPECT_EQ(code_of(f), ErrorCode::Superseded);
  fx.fake->release();
  std::set<uint64_t> ok;
  for (int i = 0; i < 2; ++i) {
    Frame g = c.receive(5000);
    ASSERT_EQ(g.type(), MessageType::RenderResult) << to_string(code_of(g));
    auto d = decode_render_result(g);
    ASSERT_TRUE(d.ok());
    const float px = g.request_id() == 1 ? 0.0f : 2.0f;
    EXPECT_EQ(d.value().distance[5], test::fake_distance(px, 5, 0));
    ok.insert(g.request_id());
  }
  EXPECT_EQ(ok, (std::set<uint64_t>{1, 3}));
  EXPECT_EQ(fx.fake->finished(), 2);  // 2 never rendered
}

TEST(ServerLogic, CancelQueuedAndRunning) {
  Fixture fx;
  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render()));
  ASSERT_TRUE(fx.fake->wait_started(1));
  c.send(encode(2, small_render(1.0f)));
  c.send(encode(3, Cancel{2}));  // queued: removed now
  Frame f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 2u);
  EXPECT_EQ(code_of(f), ErrorCode::Cancelled);
  f = c.receive(5000);
  ASSERT_EQ(f.type(), MessageType::CancelResult);
  EXPECT_TRUE(decode_cancel_result(f).value().cancelled);
  c.send(encode(4, Cancel{1}));  // running: answered Cancelled when it finishes
  f = c.receive(5000);
  ASSERT_EQ(f.type(), MessageType::CancelResult);
  EXPECT_TRUE(decode_cancel_result(f).value().cancelled);
  c.send(encode(5, Cancel{77}));  // nothing pending
  f = c.receive(5000);
  ASSERT_EQ(f.type(), MessageType::CancelResult);
  EXPECT_FALSE(decode_cancel_result(f).value().cancelled);
  fx.fake->release();
  f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 1u);
  EXPECT_EQ(code_of(f), ErrorCode::Cancelled);
  expect_render_ok(c);
}

TEST(ServerLogic, DeadlineExpiresWhileQueued) {
  Fixture fx;
  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render()));
  ASSERT_TRUE(fx.fake->wait_started(1));
  RenderRequest r = small_render(1.0f);
  r.deadline_ms = 50;
  c.send(encode(2, r));
  Frame f = c.receive(5000);  // answered by the sweep while 1 is still held
  EXPECT_EQ(f.request_id(), 2u);
  EXPECT_EQ(code_of(f), ErrorCode::DeadlineExceeded);
  fx.fake->release();
  f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 1u);
  EXPECT_EQ(f.type(), MessageType::RenderResult);
}

TEST(ServerLogic, PerSessionQueueLimit) {
  server::ServerConfig cfg;
  cfg.max_queued_per_session = 1;
  Fixture fx(cfg);
  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render()));
  ASSERT_TRUE(fx.fake->wait_started(1));
  Frame f = send_and_receive(c, encode(2, small_render()));
  EXPECT_EQ(f.request_id(), 2u);
  EXPECT_EQ(code_of(f), ErrorCode::QueueFull);
  // Duplicate id of a pending request.
  f = send_and_receive(c, encode(1, StatsRequest{}));
  EXPECT_EQ(code_of(f), ErrorCode::DuplicateRequestId);
  fx.fake->release();
  EXPECT_EQ(c.receive(5000).type(), MessageType::RenderResult);
}
