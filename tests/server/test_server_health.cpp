// The health endpoint (server.hpp, health) and the drain on shutdown, with
// the fake backend: 503 while the start-up probe runs or after it failed,
// 200 once it succeeded, 503 while draining; under load every request a
// client sends is answered (its result or ShuttingDown), none is cut off.
#include "server_fixture.hpp"

#include "support/http_get.hpp"

using namespace test;
using ssdf_test::http_get;

namespace {

server::ServerConfig health_config() {
  server::ServerConfig cfg;
  cfg.health_port = 0;
  return cfg;
}

std::string health_address(server::Server& srv) { return "127.0.0.1:" + std::to_string(srv.health_port()); }

// Polls until GET path answers `status` (or 5 s pass); returns the last answer.
ssdf_test::HttpAnswer wait_for_status(const std::string& address, const std::string& path, int status) {
  ssdf_test::HttpAnswer a;
  for (int i = 0; i < 500; ++i) {
    a = http_get(address, path);
    if (a.status == status) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return a;
}

}  // namespace

TEST(ServerHealth, ReadyOnceProbedThenDrainingWhileShuttingDown) {
  Fixture fx(health_config());
  const std::string h = health_address(*fx.srv);
  auto a = wait_for_status(h, "/health", 200);
  ASSERT_EQ(a.status, 200) << a.body;
  EXPECT_NE(a.body.find("\"status\":\"ready\""), std::string::npos) << a.body;
  EXPECT_TRUE(fx.srv->ready());
  EXPECT_EQ(fx.fake->probes_.load(), 1);
  EXPECT_EQ(http_get(h, "/ready?x=1").status, 200);
  EXPECT_EQ(http_get(h, "/live").status, 200);
  EXPECT_EQ(http_get(h, "/health", 3000, "HEAD").status, 200);
  EXPECT_EQ(http_get(h, "/nope").status, 404);
  EXPECT_EQ(http_get(h, "/health", 3000, "POST").status, 405);
  // The probe never counted as a render (the fake's counters are the jobs').
  EXPECT_EQ(fx.fake->started(), 0);

  SyncClient c = fx.client();
  fx.fake->hold();
  c.send(encode(1, small_render()));
  ASSERT_TRUE(fx.fake->wait_started(1));
  fx.srv->request_shutdown();
  a = wait_for_status(h, "/health", 503);
  EXPECT_EQ(a.status, 503);
  EXPECT_NE(a.body.find("\"status\":\"draining\""), std::string::npos) << a.body;
  EXPECT_EQ(http_get(h, "/live").status, 200);  // draining is alive: no restart wanted
  EXPECT_FALSE(fx.srv->ready());
  fx.fake->release();
  Frame f = c.receive(5000);
  EXPECT_EQ(f.request_id(), 1u);
  EXPECT_EQ(f.type(), MessageType::RenderResult);
  fx.srv->wait();
  EXPECT_EQ(http_get(h, "/health").status, 0);  // gone with the server
}

TEST(ServerHealth, StartingThenReady) {
  auto b = std::make_unique<FakeBackend>();
  b->probe_delay_ms_ = 400;
  server::ServerConfig cfg = health_config();
  cfg.listen_port = 0;
  cfg.handle_signals = false;
  server::Server srv(cfg, std::move(b));
  srv.start();
  auto a = http_get(health_address(srv), "/health");
  EXPECT_EQ(a.status, 503);
  EXPECT_NE(a.body.find("\"status\":\"starting\""), std::string::npos) << a.body;
  EXPECT_EQ(http_get(health_address(srv), "/live").status, 200);
  EXPECT_EQ(wait_for_status(health_address(srv), "/health", 200).status, 200);
}

TEST(ServerHealth, AFailedProbeIsUnhealthyAndSaysWhy) {
  auto b = std::make_unique<FakeBackend>();
  b->fail_probe_ = true;
  server::ServerConfig cfg = health_config();
  cfg.listen_port = 0;
  cfg.handle_signals = false;
  server::Server srv(cfg, std::move(b));
  srv.start();
  auto a = wait_for_status(health_address(srv), "/live", 503);
  EXPECT_EQ(a.status, 503);
  EXPECT_NE(a.body.find("\"status\":\"failed\""), std::string::npos) << a.body;
  EXPECT_NE(a.body.find("fake probe failure"), std::string::npos) << a.body;
  EXPECT_EQ(http_get(health_address(srv), "/health").status, 503);
  EXPECT_FALSE(srv.ready());
}

TEST(ServerHealth, SilentAndGarbageProbesDoNotDisturbIt) {
  Fixture fx(health_config());
  const std::string h = health_address(*fx.srv);
  ASSERT_EQ(wait_for_status(h, "/health", 200).status, 200);
  // Connections that say nothing, and one that sends garbage.
  std::vector<int> silent;
  for (int i = 0; i < 80; ++i) {  // more than the health listener holds at once
    int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(uint16_t(fx.srv->health_port()));
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa), 0);
    silent.push_back(fd);
  }
  EXPECT_EQ(http_get(h, "garbage-without-a-request-line").status, 0);
  // The silent ones time out (2 s); meanwhile the protocol port serves.
  SyncClient c = fx.client();
  expect_render_ok(c);
  EXPECT_EQ(wait_for_status(h, "/health", 200).status, 200);
  for (int fd : silent) ::close(fd);
}

// SIGTERM under load, with the fake backend (10 ms per render): clients that
// send one request at a time and clients that keep three in flight. Every
// request gets exactly one answer — its result, or ShuttingDown once the
// drain began — and the connection closes only after that.
TEST(ServerLogic, DrainAnswersEveryRequestUnderLoad) {
  server::ServerConfig cfg;
  cfg.drain_linger = std::chrono::milliseconds(300);
  Fixture fx(cfg);
  fx.fake->delay_ms_ = 10;
  struct Tally {
    int sent = 0, results = 0, refused = 0, superseded = 0, other = 0;
    bool cut_off = false;
  };
  std::atomic<int> answered_total{0};
  auto client_loop = [&](int in_flight) {
    Tally t;
    SyncClient c = fx.client();
    uint64_t next = 1;
    std::set<uint64_t> outstanding;
    bool stop = false;
    while (!stop || !outstanding.empty()) {
      while (!stop && int(outstanding.size()) < in_flight) {
        try {
          // Pipelined clients mix in stats requests (a session keeps one queued render: more would supersede).
          if (in_flight > 1 && next % 2 == 0)
            c.send(encode(next, StatsRequest{}));
          else
            c.send(encode(next, small_render(0.0f, 8)));
        } catch (const ClientError&) {
          t.cut_off = true;  // the server closed while this client still had work to send
          return t;
        }
        outstanding.insert(next++);
        ++t.sent;
      }
      Frame f;
      try {
        f = c.receive(10000);
      } catch (const ClientError&) {
        t.cut_off = true;
        return t;
      }
      if (!outstanding.erase(f.request_id())) {
        ++t.other;
        continue;
      }
      ++answered_total;
      if (f.type() == MessageType::RenderResult || f.type() == MessageType::Stats) {
        ++t.results;
      } else if (code_of(f) == ErrorCode::ShuttingDown) {
        ++t.refused;
        stop = true;  // a well-behaved client stops sending here (and would reconnect elsewhere)
      } else if (code_of(f) == ErrorCode::Superseded) {
        ++t.superseded;  // a pipelined render replaced by the next one: answered too
      } else {
        ++t.other;
      }
    }
    t.cut_off = !c.wait_closed(5000);  // the server closes once it is done
    return t;
  };
  std::vector<std::future<Tally>> clients;
  for (int k = 0; k < 6; ++k) clients.push_back(std::async(std::launch::async, client_loop, k < 3 ? 1 : 3));
  while (answered_total.load() < 60) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  fx.srv->request_shutdown();
  int results = 0, refused = 0;
  for (auto& f : clients) {
    const Tally t = f.get();
    EXPECT_FALSE(t.cut_off) << "a connection closed with requests unanswered";
    EXPECT_EQ(t.other, 0);
    EXPECT_EQ(t.sent, t.results + t.refused + t.superseded);
    EXPECT_GE(t.refused, 1);
    results += t.results;
    refused += t.refused;
  }
  fx.srv->wait();
  EXPECT_GE(results, 10);
  EXPECT_GE(refused, 6);  // every client was told (each expectation above has one)
}
