// Shared by tests/server/test_server_*.cpp: server::Server over real
// loopback sockets with the fake backend (fake_backend.hpp), and helpers to
// talk to it. (test_ssdfd.cpp runs the real ssdfd binary with the real
// renderer.)
#pragma once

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

namespace test {

using namespace protocol;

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

inline RenderRequest small_render(float px = 0.0f, int size = 16) {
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

inline ErrorCode code_of(const Frame& f) {
  if (f.type() != MessageType::Error) return ErrorCode::None;
  auto e = decode_error(f);
  return e.ok() ? e.value().code : ErrorCode::None;
}

inline void expect_render_ok(SyncClient& c, float px = 0.0f) {
  auto r = c.render(small_render(px));
  ASSERT_EQ(r.index(), 0u) << std::get<1>(r).message;
  const RenderResult& res = std::get<0>(r);
  ASSERT_EQ(res.distance.size(), 256u);
  for (size_t i = 0; i < res.distance.size(); ++i) ASSERT_EQ(res.distance[i], test::fake_distance(px, i, 0));
}

// A proper request from a fresh connection must still succeed.
inline void expect_server_healthy(Fixture& fx) {
  SyncClient c = fx.client();
  expect_render_ok(c, 0.25f);
}

inline Frame send_and_receive(SyncClient& c, const std::vector<uint8_t>& bytes) {
  c.send(bytes);
  return c.receive(5000);
}

}  // namespace test
