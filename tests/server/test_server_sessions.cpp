// server::Server with the fake backend: many clients, disconnects,
// back-pressure, session limit and idle timeout, graceful shutdown.
#include "server_fixture.hpp"

using namespace protocol;
using namespace test;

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

// Hundreds of connections that send half a frame header and then nothing
// (the hardening review's lock-out): the server holds at most its handshake
// slots, evicting the oldest, so a real client that connects afterwards is
// greeted and served within a second; the stats say how many handshakes it
// holds. The silent ones are closed at the handshake deadline.
TEST(ServerLogic, HalfOpenConnectionsNeverLockOutARealClient) {
  server::ServerConfig cfg;
  cfg.max_sessions = 64;
  cfg.handshake_timeout = std::chrono::milliseconds(1500);
  Fixture fx(cfg);
  const auto half_header = encode(1, Hello{});
  std::vector<SyncClient> silent;
  for (int i = 0; i < 300; ++i) {
    silent.push_back(SyncClient::connect(fx.address));
    silent.back().send_bytes(std::span<const uint8_t>(half_header.data(), 20));
  }
  const auto t0 = std::chrono::steady_clock::now();
  SyncClient real = SyncClient::connect(fx.address);
  auto w = real.hello();
  ASSERT_EQ(w.index(), 0u) << std::get<1>(w).message;
  expect_render_ok(real);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  auto st = real.stats();
  ASSERT_EQ(st.index(), 0u);
  const std::string& json = std::get<0>(st).json;
  const size_t at = json.find("\"handshaking\":");
  ASSERT_NE(at, std::string::npos) << json;
  EXPECT_LE(std::stoi(json.substr(at + 14)), cfg.max_handshakes_per_peer);  // all from 127.0.0.1
  // The oldest were dropped at once; the rest go at the handshake deadline.
  EXPECT_TRUE(silent.front().wait_closed(1000));
  EXPECT_TRUE(silent.back().wait_closed(4000));
  expect_render_ok(real);  // the authenticated session is untouched
}

// Only authenticated sessions count against --max-sessions-per-peer.
TEST(ServerLogic, PerPeerSessionCap) {
  server::ServerConfig cfg;
  cfg.max_sessions_per_peer = 2;
  Fixture fx(cfg);
  SyncClient a = fx.client(), b = fx.client();
  SyncClient c = SyncClient::connect(fx.address);
  auto w = c.hello();
  ASSERT_EQ(w.index(), 1u);
  EXPECT_EQ(std::get<1>(w).code, ErrorCode::TooManySessions);
  EXPECT_NE(std::get<1>(w).message.find("--max-sessions-per-peer"), std::string::npos) << std::get<1>(w).message;
  expect_render_ok(a);
}
