// server::Server with the fake backend: the handshake (Hello, token, version),
// what a session may ask before and after it, and hostile inputs.
#include "server_fixture.hpp"

using namespace protocol;
using namespace test;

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

// A version-1 client is served in version 1: its Welcome and every answer
// carry version-1 headers and no blob table; the version-2 outputs are
// refused for it by name. A version-2 client gets them.
TEST(ServerLogic, VersionOneClientsAreStillServed) {
  Fixture fx;
  SyncClient old = SyncClient::connect(fx.address);
  auto hello = encode(1, Hello{1, 1, {}, "v1"});
  set_frame_version(hello, 1);
  old.send_bytes(hello);
  Frame w = old.receive(5000);
  ASSERT_EQ(w.type(), MessageType::Welcome);
  EXPECT_EQ(w.header.version, 1);
  EXPECT_EQ(decode_welcome(w).value().version, 1);
  auto render = encode(2, small_render());
  set_frame_version(render, 1);
  old.send_bytes(render);
  Frame r = old.receive(5000);
  ASSERT_EQ(r.type(), MessageType::RenderResult) << to_string(code_of(r));
  EXPECT_EQ(r.header.version, 1);
  EXPECT_EQ(r.header.flags, 0u);
  RenderRequest truth = small_render();
  truth.outputs |= kOutVisibleId;
  auto bad = encode(3, truth);
  set_frame_version(bad, 1);
  old.send_bytes(bad);
  Frame e = old.receive(5000);
  EXPECT_EQ(code_of(e), ErrorCode::InvalidValue);
  EXPECT_EQ(e.header.version, 1);
  // The same request from a version-2 client: the fake has no per-pixel
  // truth, which the server says instead of sending a broken frame.
  SyncClient now = fx.client();
  EXPECT_EQ(now.protocol_version(), 2);
  auto res = now.render(truth);
  ASSERT_EQ(res.index(), 1u);
  EXPECT_EQ(std::get<1>(res).code, ErrorCode::Unsupported) << std::get<1>(res).message;
  expect_render_ok(now);
}

TEST(ServerLogic, VersionMismatchIsClear) {
  Fixture fx;
  {
    SyncClient c = SyncClient::connect(fx.address);
    auto w = c.hello({}, "future", 3, 4);
    ASSERT_EQ(w.index(), 1u);
    EXPECT_EQ(std::get<1>(w).code, ErrorCode::VersionMismatch);
    EXPECT_NE(std::get<1>(w).message.find("server speaks [1, 2]"), std::string::npos) << std::get<1>(w).message;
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
