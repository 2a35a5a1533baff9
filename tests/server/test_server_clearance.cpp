// server::Server with the fake backend: clearance analyses on the analysis
// thread — progress frames then one answer, renders served meanwhile,
// Cancel answered with the partial report, a closed session stops its
// analysis, refusals.
#include "server_fixture.hpp"

using namespace protocol;
using namespace test;

namespace {

bool wait_for(const std::function<bool()>& cond, int timeout_ms = 5000) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!cond()) {
    if (std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(timeout_ms)) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

}  // namespace

TEST(ServerClearance, ProgressFramesThenTheResult) {
  Fixture fx;
  SyncClient c = fx.client();
  ClearanceRequest q;
  q.threshold_m = 0.1f;
  int progress = 0;
  uint64_t last = 0;
  auto r = c.clearance(q, [&](const ClearanceProgress& p) {
    EXPECT_GT(p.chunk_pairs_done, last);
    last = p.chunk_pairs_done;
    ++progress;
    return true;
  });
  ASSERT_EQ(r.index(), 0u) << std::get<1>(r).message;
  EXPECT_EQ(progress, 3);
  const ClearanceResult& res = std::get<0>(r);
  ASSERT_EQ(res.pairs.size(), 1u);
  EXPECT_EQ(res.pairs[0].distance_m, 0.05f);
  EXPECT_TRUE(res.complete);
  EXPECT_FALSE(res.cancelled);
}

TEST(ServerClearance, RendersAreServedWhileAnAnalysisRunsAndCancelGivesThePartialReport) {
  Fixture fx;
  fx.fake->hold_clearance_ = true;
  SyncClient a = fx.client(), b = fx.client();
  ClearanceRequest q;
  q.threshold_m = 0.2f;
  a.send(encode(1, q));
  Frame f = a.receive(5000);
  ASSERT_EQ(f.type(), MessageType::ClearanceProgress);
  // Another reviewer (and the same one) still render.
  expect_render_ok(b, 1.0f);
  a.send(encode(2, small_render(2.0f)));  // progress frames of request 1 interleave: skip them
  for (;;) {
    Frame g = a.receive(5000);
    if (g.type() == MessageType::ClearanceProgress) continue;
    ASSERT_EQ(g.request_id(), 2u);
    ASSERT_EQ(g.type(), MessageType::RenderResult) << to_string(code_of(g));
    break;
  }
  a.send(encode(9, Cancel{1}));
  bool cancel_result = false, answered = false;
  for (int i = 0; i < 10000 && !(cancel_result && answered); ++i) {
    Frame g = a.receive(5000);
    if (g.type() == MessageType::ClearanceProgress) continue;
    if (g.type() == MessageType::CancelResult) {
      EXPECT_TRUE(decode_cancel_result(g).value().cancelled);
      cancel_result = true;
      continue;
    }
    ASSERT_EQ(g.type(), MessageType::ClearanceResult) << to_string(code_of(g));
    auto d = decode_clearance_result(g);
    ASSERT_TRUE(d.ok());
    EXPECT_TRUE(d.value().cancelled);
    EXPECT_FALSE(d.value().complete);
    EXPECT_EQ(d.value().pairs.size(), 1u);
    answered = true;
  }
  EXPECT_TRUE(cancel_result && answered);
  EXPECT_EQ(fx.fake->clearance_stopped_.load(), 1);
}

TEST(ServerClearance, AClosedSessionStopsItsAnalysis) {
  Fixture fx;
  fx.fake->hold_clearance_ = true;
  {
    SyncClient a = fx.client();
    ClearanceRequest q;
    a.send(encode(1, q));
    ASSERT_EQ(a.receive(5000).type(), MessageType::ClearanceProgress);
  }  // disconnects
  EXPECT_TRUE(wait_for([&] { return fx.fake->clearance_stopped_.load() == 1; }));
  // The analysis thread is free again.
  fx.fake->hold_clearance_ = false;
  SyncClient c = fx.client();
  auto r = c.clearance(ClearanceRequest{});
  EXPECT_EQ(r.index(), 0u);
}

TEST(ServerClearance, RefusesUnknownObjectsAndBadValues) {
  Fixture fx;
  SyncClient c = fx.client();
  ClearanceRequest q;
  q.set_b = {77};
  auto r = c.clearance(q);
  ASSERT_EQ(r.index(), 1u);
  EXPECT_EQ(std::get<1>(r).code, ErrorCode::UnknownObject);
  EXPECT_NE(std::get<1>(r).message.find("77"), std::string::npos);
  q.set_b.clear();
  q.threshold_m = -0.5f;
  r = c.clearance(q);
  ASSERT_EQ(r.index(), 1u);
  EXPECT_EQ(std::get<1>(r).code, ErrorCode::InvalidValue);
  expect_render_ok(c);
}
