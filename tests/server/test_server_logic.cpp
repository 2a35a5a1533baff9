// server::Server over real loopback sockets with the fake backend: sessions,
// auth, limits, supersede, cancel, deadlines, refinement, back-pressure,
// disconnects and shutdown. (tests/server/test_ssdfd.cpp runs the real
// ssdfd binary with the real renderer.)
#include "fake_backend.hpp"

#include <server/server.hpp>

#include <protocol/sync_client.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <future>
#include <random>
#include <set>
#include <thread>

#include <sys/socket.h>

using namespace protocol;
using test::FakeBackend;

namespace {

struct Fixture {
  FakeBackend* fake = nullptr;
  std::unique_ptr<server::Server> srv;
  std::string address;

  explicit Fixture(server::ServerConfig cfg = {}) {
    cfg.listen_host = "127.0.0.1";
    cfg.listen_port = 0;
    cfg.handle_signals = false;
    auto b = std::make_unique<FakeBackend>();
    fake = b.get();
    srv = std::make_unique<server::Server>(cfg, std::move(b));
    srv->start();
    address = srv->tcp_endpoint();
  }
  ~Fixture() {
    fake->release();
    srv.reset();
  }
  SyncClient client(const std::string& token = {}) {
    SyncClient c = SyncClient::connect(address);
    auto w = c.hello(token);
    EXPECT_EQ(w.index(), 0u) << (w.index() ? std::get<1>(w).message : "");
    return c;
  }
};

RenderRequest small_render(float px = 0.0f, int size = 16) {
  RenderRequest r;
  r.camera.position = {px, 1, 6};
  r.camera.target = {0, 0, 0};
  r.camera.width = size;
  r.camera.height = size;
  r.kernel = "random";
  r.samples = 8;
  r.radius_m = 0.5f;
  return r;
}

ErrorCode code_of(const Frame& f) {
  if (f.type() != MessageType::Error) return ErrorCode::None;
  auto e = decode_error(f);
  return e.ok() ? e.value().code : ErrorCode::None;
}

void expect_render_ok(SyncClient& c, float px = 0.0f) {
  auto r = c.render(small_render(px));
  ASSERT_EQ(r.index(), 0u) << std::get<1>(r).message;
  const RenderResult& res = std::get<0>(r);
  ASSERT_EQ(res.distance.size(), 256u);
  for (size_t i = 0; i < res.distance.size(); ++i) ASSERT_EQ(res.distance[i], test::fake_distance(px, i, 0));
}

// A proper request from a fresh connection must still succeed.
void expect_server_healthy(Fixture& fx) {
  SyncClient c = fx.client();
  expect_render_ok(c, 0.25f);
}

Frame send_and_receive(SyncClient& c, const std::vector<uint8_t>& bytes) {
  c.send(bytes);
  return c.receive(5000);
}

}  // namespace

TEST(ServerLogic, HandshakeSceneInfoStatsRender) {
  Fixture fx;
  SyncClient c = SyncClient::connect(fx.address);
  auto w = c.hello();
  ASSERT_EQ(w.index(), 0u);
  EXPECT_EQ(std::get<0>(w).version, kProtocolVersion);
  EXPECT_GT(std::get<0>(w).session_id, 0u);
  auto si = c.scene_info();
  ASSERT_EQ(si.index(), 0u);
  EXPECT_EQ(std::get<0>(si).objects.size(), 3u);
  expect_render_ok(c);
  auto st = c.stats();
  ASSERT_EQ(st.index(), 0u);
  EXPECT_EQ(std::get<0>(st).sessions, 1);
  EXPECT_EQ(std::get<0>(st).renders, 1u);
  EXPECT_GT(std::get<0>(st).resident_bytes, 0u);
  EXPECT_NE(std::get<0>(st).json.find("\"queue_depth\":0"), std::string::npos) << std::get<0>(st).json;
}

TEST(ServerLogic, OutputsSelectBlobs) {
  Fixture fx;
  SyncClient c = fx.client();
  RenderRequest r = small_render();
  r.outputs = kOutColor;
  auto res = c.render(r);
  ASSERT_EQ(res.index(), 0u) << std::get<1>(res).message;
  EXPECT_TRUE(std::get<0>(res).distance.empty());
  EXPECT_TRUE(std::get<0>(res).nearest_id.empty());
  ASSERT_GT(std::get<0>(res).color_png.size(), 8u);
  EXPECT_EQ(std::get<0>(res).color_png[1], 'P');
}

TEST(ServerLogic, UnauthenticatedRequestRefused) {
  Fixture fx;
  SyncClient c = SyncClient::connect(fx.address);
  Frame f = send_and_receive(c, encode(1, small_render()));
  EXPECT_EQ(f.request_id(), 1u);
  EXPECT_EQ(code_of(f), ErrorCode::Unauthenticated);
  f = send_and_receive(c, encode(2, StatsRequest{}));
  EXPECT_EQ(code_of(f), ErrorCode::Unauthenticated);
  expect_server_healthy(fx);
}

TEST(ServerLogic, TokenCheckedInConstantTime) {
  EXPECT_TRUE(server::constant_time_equal("abc", "abc"));
  EXPECT_FALSE(server::constant_time_equal("abc", "abd"));
  EXPECT_FALSE(server::constant_time_equal("abc", "abcd"));
  EXPECT_FALSE(server::constant_time_equal("", "a"));
  server::ServerConfig cfg;
  cfg.token = "s3cret-token";
  Fixture fx(cfg);
  {
    SyncClient c = SyncClient::connect(fx.address);
    auto w = c.hello("wrong");
    ASSERT_EQ(w.index(), 1u);
    EXPECT_EQ(std::get<1>(w).code, ErrorCode::BadToken);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  {
    SyncClient c = SyncClient::connect(fx.address);
    auto w = c.hello("");
    ASSERT_EQ(w.index(), 1u);
    EXPECT_EQ(std::get<1>(w).code, ErrorCode::BadToken);
  }
  SyncClient ok = fx.client("s3cret-token");
  expect_render_ok(ok);
}

TEST(ServerLogic, NonLoopbackListenNeedsToken) {
  server::ServerConfig cfg;
  cfg.listen_host = "0.0.0.0";
  EXPECT_THROW(server::check_listen_policy(cfg), std::invalid_argument);
  cfg.token = "t";
  EXPECT_NO_THROW(server::check_listen_policy(cfg));
  cfg.token.clear();
  cfg.listen_host = "::1";
  EXPECT_NO_THROW(server::check_listen_policy(cfg));
  cfg.listen_host = "example.com";
  EXPECT_THROW(server::check_listen_policy(cfg), std::invalid_argument);
}

TEST(ServerLogic, VersionMismatchIsClear) {
  Fixture fx;
  {
    SyncClient c = SyncClient::connect(fx.address);
    auto w = c.hello({}, "future", 2, 3);
    ASSERT_EQ(w.index(), 1u);
    EXPECT_EQ(std::get<1>(w).code, ErrorCode::VersionMismatch);
    EXPECT_NE(std::get<1>(w).message.find("server speaks 1"), std::string::npos) << std::get<1>(w).message;
    EXPECT_TRUE(c.wait_closed(2000));
  }
  {
    SyncClient c = SyncClient::connect(fx.address);
    auto bytes = encode(7, Hello{});
    bytes[4] = 9;  // header version 9
    Frame f = send_and_receive(c, bytes);
    EXPECT_EQ(code_of(f), ErrorCode::VersionMismatch);
    EXPECT_EQ(f.request_id(), 7u);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  expect_server_healthy(fx);
}

TEST(ServerLogic, HostileInputsEachFollowedByAHealthyRequest) {
  server::ServerConfig cfg;
  cfg.max_frame_bytes = 4096;
  Fixture fx(cfg);
  // Bad magic: answered and closed.
  {
    SyncClient c = SyncClient::connect(fx.address);
    const std::string http = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
    Frame f = send_and_receive(c, std::vector<uint8_t>(http.begin(), http.end()));
    EXPECT_EQ(code_of(f), ErrorCode::BadMagic);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  expect_server_healthy(fx);
  // Length over the limit: rejected from the header alone.
  {
    SyncClient c = fx.client();
    FrameHeader h;
    h.type = uint16_t(MessageType::RenderRequest);
    h.request_id = 5;
    h.payload_length = 100000000;
    std::vector<uint8_t> b(kHeaderSize);
    encode_header(h, b.data());
    Frame f = send_and_receive(c, b);
    EXPECT_EQ(code_of(f), ErrorCode::FrameTooLarge);
    EXPECT_EQ(f.request_id(), 5u);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  expect_server_healthy(fx);
  // Truncated frame, then the client goes away.
  {
    SyncClient c = fx.client();
    auto b = encode(3, small_render());
    c.send_bytes(std::span<const uint8_t>(b.data(), b.size() / 2));
    c.close();
  }
  expect_server_healthy(fx);
  // Random bytes.
  {
    std::mt19937 rng(7);
    std::vector<uint8_t> junk(3000);
    for (auto& x : junk) x = uint8_t(rng());
    SyncClient c = SyncClient::connect(fx.address);
    Frame f = send_and_receive(c, junk);
    EXPECT_NE(code_of(f), ErrorCode::None);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  expect_server_healthy(fx);
  // Verifier failure: the frame boundary is intact, so the session survives.
  {
    SyncClient c = fx.client();
    std::vector<uint8_t> junk(64, 0xAB);
    Frame f = send_and_receive(c, encode_frame(MessageType::RenderRequest, 11, junk));
    EXPECT_EQ(code_of(f), ErrorCode::VerifierFailed);
    EXPECT_EQ(f.request_id(), 11u);
    expect_render_ok(c);
  }
  // Values: NaN camera, resolution 0 and 100000, unknown object id.
  {
    SyncClient c = fx.client();
    RenderRequest r = small_render();
    r.camera.position[0] = std::nanf("");
    EXPECT_EQ(code_of(send_and_receive(c, encode(20, r))), ErrorCode::InvalidValue);
    r = small_render();
    r.camera.width = 0;
    EXPECT_EQ(code_of(send_and_receive(c, encode(21, r))), ErrorCode::InvalidValue);
    r = small_render();
    r.camera.width = r.camera.height = 100000;
    EXPECT_EQ(code_of(send_and_receive(c, encode(22, r))), ErrorCode::InvalidValue);
    r = small_render();
    r.environment_set = {2, 99};
    Frame f = send_and_receive(c, encode(23, r));
    EXPECT_EQ(code_of(f), ErrorCode::UnknownObject);
    EXPECT_NE(decode_error(f).value().message.find("99"), std::string::npos);
    // An answer type sent as a request.
    EXPECT_EQ(code_of(send_and_receive(c, encode(24, Ack{}))), ErrorCode::UnknownMessage);
    // Duplicate hello.
    EXPECT_EQ(code_of(send_and_receive(c, encode(25, Hello{}))), ErrorCode::InvalidValue);
    expect_render_ok(c);
  }
  expect_server_healthy(fx);
}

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

TEST(ServerLogic, EightClientsTimesTwentyRequests) {
  Fixture fx;
  std::vector<std::future<int>> done;
  for (int k = 0; k < 8; ++k)
    done.push_back(std::async(std::launch::async, [&, k] {
      SyncClient c = fx.client();
      int good = 0;
      for (int i = 0; i < 20; ++i) {
        const float px = float(k) + 0.01f * float(i);
        auto res = c.render(small_render(px));
        if (res.index() != 0) continue;
        const RenderResult& r = std::get<0>(res);
        bool match = r.distance.size() == 256;
        for (size_t p = 0; match && p < 256; ++p) match = r.distance[p] == test::fake_distance(px, p, 0);
        good += match ? 1 : 0;
      }
      return good;
    }));
  for (auto& f : done) EXPECT_EQ(f.get(), 20);
  SyncClient c = fx.client();
  auto st = c.stats();
  EXPECT_EQ(std::get<0>(st).renders, 160u);
}

TEST(ServerLogic, DisconnectMidRequestFreesTheSession) {
  Fixture fx;
  fx.fake->hold();
  {
    SyncClient c = fx.client();
    c.send(encode(1, small_render()));
    ASSERT_TRUE(fx.fake->wait_started(1));
    c.send(encode(2, small_render(1.0f)));  // queued, dropped with the session
  }
  SyncClient watcher = fx.client();
  // Wait until the server has noticed the drop.
  for (int i = 0; i < 200; ++i) {
    if (std::get<0>(watcher.stats()).sessions == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  auto st = std::get<0>(watcher.stats());
  EXPECT_EQ(st.sessions, 1);
  EXPECT_EQ(st.queue_depth, 0);  // the queued render went with the session
  fx.fake->release();
  expect_render_ok(watcher);
  EXPECT_EQ(fx.fake->finished(), 2);  // the running one finished, the queued one never started
}

TEST(ServerLogic, ClientThatNeverReadsDoesNotStallOthers) {
  server::ServerConfig cfg;
  cfg.max_write_queue_bytes = 64 * 1024;
  cfg.idle_timeout = std::chrono::milliseconds(1500);
  Fixture fx(cfg);
  SyncClient hog = fx.client();
  std::thread sender;
  // Pipelined scene-info and stats requests: each answer is small, but
  // thousands of them never read fill the socket buffers, then the server's
  // bounded write queue, and the server stops reading the hog.
  {
    std::vector<uint8_t> burst;
    for (uint64_t i = 0; i < 60000; ++i) {
      auto f = encode(100 + i, SceneInfoRequest{});
      burst.insert(burst.end(), f.begin(), f.end());
    }
    // Sent from a thread: it blocks once the server stops reading.
    sender = std::thread([&hog, burst = std::move(burst)] {
      try {
        hog.send_bytes(burst);
      } catch (...) {
      }
    });
  }
  SyncClient other = fx.client();
  bool saw_pause = false;
  for (int i = 0; i < 100 && !saw_pause; ++i) {
    auto st = std::get<0>(other.stats());
    saw_pause = st.json.find("\"paused_sessions\":1") != std::string::npos;
    if (!saw_pause) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(saw_pause);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) expect_render_ok(other, float(i));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  // The hog's writes make no progress: it is dropped after the idle timeout.
  bool dropped = false;
  for (int i = 0; i < 300 && !dropped; ++i) {
    dropped = std::get<0>(other.stats()).sessions == 1;
    if (!dropped) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(dropped);
  ::shutdown(hog.fd(), SHUT_RDWR);  // unblocks the sender if it is still in send()
  sender.join();
  hog.close();
}

TEST(ServerLogic, SessionLimitAndIdleTimeout) {
  server::ServerConfig cfg;
  cfg.max_sessions = 2;
  cfg.idle_timeout = std::chrono::milliseconds(300);
  Fixture fx(cfg);
  SyncClient a = fx.client();
  SyncClient b = fx.client();
  {
    SyncClient c = SyncClient::connect(fx.address);
    Frame f = c.receive(5000);
    EXPECT_EQ(code_of(f), ErrorCode::TooManySessions);
    EXPECT_TRUE(c.wait_closed(2000));
  }
  // Both idle sessions time out, freeing the slots.
  EXPECT_TRUE(a.wait_closed(3000));
  EXPECT_TRUE(b.wait_closed(3000));
  SyncClient d = fx.client();
  expect_render_ok(d);
}

TEST(ServerLogic, GracefulShutdownFinishesInFlightAndRefusesNew) {
  Fixture fx;
  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render()));
  ASSERT_TRUE(fx.fake->wait_started(1));
  fx.srv->request_shutdown();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  Frame f = send_and_receive(c, encode(2, small_render()));
  EXPECT_EQ(f.request_id(), 2u);
  EXPECT_EQ(code_of(f), ErrorCode::ShuttingDown);
  EXPECT_THROW(SyncClient::connect(fx.address).hello(), ClientError);  // listener closed
  fx.fake->release();
  f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 1u);
  EXPECT_EQ(f.type(), MessageType::RenderResult);
  fx.srv->wait();
  EXPECT_TRUE(c.wait_closed(2000));
}
