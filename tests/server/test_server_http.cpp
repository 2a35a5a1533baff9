// ssdfd --http (docs/architecture.md §11): the embedded page over HTTP and the
// protocol over a WebSocket at /ws, one frame per binary message, with the
// fake backend. Hostile WebSocket input is refused like hostile TCP input and
// the server keeps serving.
#include "server_fixture.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using namespace test;

server::ServerConfig http_config(std::vector<std::string> allow = {}) {
  server::ServerConfig c;
  c.http_host = "127.0.0.1";
  c.http_port = 0;
  c.allow_origins = std::move(allow);
  c.max_frame_bytes = 4096;
  return c;
}

http::response<http::string_body> http_get(int port, const std::string& target, http::verb verb = http::verb::get) {
  net::io_context ioc;
  beast::tcp_stream s(ioc);
  s.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), uint16_t(port)));
  http::request<http::string_body> req(verb, target, 11);
  req.set(http::field::host, "127.0.0.1:" + std::to_string(port));
  http::write(s, req);
  beast::flat_buffer buf;
  http::response<http::string_body> res;
  http::read(s, buf, res);
  return res;
}

// A WebSocket client speaking frames; origin "" sends none.
struct Ws {
  net::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  Ws(int port, const std::string& origin, const std::string& host_header = {}) {
    beast::get_lowest_layer(ws).connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), uint16_t(port)));
    beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(10));
    ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& r) {
      if (!origin.empty()) r.set(http::field::origin, origin);
    }));
    ws.handshake(host_header.empty() ? "127.0.0.1:" + std::to_string(port) : host_header, "/ws");
    ws.binary(true);
  }
  void send(const std::vector<uint8_t>& bytes) { ws.write(net::buffer(bytes)); }
  void send_text(const std::string& text) {
    ws.text(true);
    ws.write(net::buffer(text));
    ws.binary(true);
  }
  // The next frame; nullopt when the server closed the connection.
  std::optional<Frame> receive() {
    beast::flat_buffer buf;
    beast::error_code ec;
    ws.read(buf, ec);
    if (ec) return std::nullopt;
    FrameLimits fl;
    fl.accept_blobs = true;
    fl.max_frame_bytes = fl.max_payload_bytes = 64u << 20;
    FrameDecoder d(fl);
    const auto data = buf.cdata();
    d.feed(std::span<const uint8_t>(static_cast<const uint8_t*>(data.data()), data.size()));
    auto f = d.next();
    EXPECT_TRUE(f.has_value()) << "a message that is not one frame";
    EXPECT_EQ(d.buffered(), 0u) << "a message with more than one frame";
    return f;
  }
  bool closed_by_server() {
    beast::flat_buffer buf;
    beast::error_code ec;
    ws.read(buf, ec);
    return bool(ec);
  }
  void hello() {
    send(encode(1, Hello{}));
    auto f = receive();
    ASSERT_TRUE(f);
    ASSERT_EQ(f->type(), MessageType::Welcome);
  }
};

std::string origin_of(Fixture& fx) { return "http://127.0.0.1:" + std::to_string(fx.srv->http_port()); }

TEST(HttpServer, ServesTheEmbeddedPage) {
  Fixture fx(http_config());
  const int port = fx.srv->http_port();
  ASSERT_GT(port, 0);
  auto page = http_get(port, "/");
  EXPECT_EQ(page.result(), http::status::ok);
  EXPECT_NE(page[http::field::content_type].find("text/html"), beast::string_view::npos);
  EXPECT_NE(page.body().find("<script type=\"module\" src=\"app.js\">"), std::string::npos);
  EXPECT_NE(page["Content-Security-Policy"].find("connect-src 'self'"), beast::string_view::npos);
  auto app = http_get(port, "/app.js?token=secret");  // the query is not the path
  EXPECT_EQ(app.result(), http::status::ok);
  EXPECT_NE(app.body().find("getRootAsRenderResult"), std::string::npos);  // the bundled flatc --ts code
  EXPECT_EQ(http_get(port, "/style.css").result(), http::status::ok);
  EXPECT_EQ(http_get(port, "/../etc/passwd").result(), http::status::not_found);
  EXPECT_EQ(http_get(port, "/", http::verb::post).result(), http::status::method_not_allowed);
  // The TCP listener is unaffected.
  expect_server_healthy(fx);
}

TEST(HttpServer, WebSocketCarriesTheProtocol) {
  Fixture fx(http_config());
  Ws ws(fx.srv->http_port(), origin_of(fx));
  ws.hello();
  ws.send(encode(2, SceneInfoRequest{}));
  auto info = ws.receive();
  ASSERT_TRUE(info);
  ASSERT_EQ(info->type(), MessageType::SceneInfo);
  EXPECT_TRUE(decode_scene_info(*info).ok());
  ws.send(encode(3, small_render(0.5f)));
  auto r = ws.receive();
  ASSERT_TRUE(r);
  ASSERT_EQ(r->type(), MessageType::RenderResult);
  EXPECT_EQ(r->request_id(), 3u);
  auto res = decode_render_result(*r);
  ASSERT_TRUE(res.ok()) << res.error().message;
  ASSERT_EQ(res.value().distance.size(), 256u);
  for (size_t i = 0; i < 256; ++i) ASSERT_EQ(res.value().distance[i], fake_distance(0.5f, i, 0));
  // A program without an Origin (not a browser) may connect too.
  Ws plain(fx.srv->http_port(), "");
  plain.hello();
}

TEST(HttpServer, TokenAppliesToWebSocketSessions) {
  server::ServerConfig c = http_config();
  c.token = "s3cret";
  Fixture fx(c);
  Ws bad(fx.srv->http_port(), origin_of(fx));
  bad.send(encode(1, Hello{kProtocolVersion, kProtocolVersion, "wrong", "t"}));
  auto f = bad.receive();
  ASSERT_TRUE(f);
  EXPECT_EQ(code_of(*f), ErrorCode::BadToken);
  EXPECT_TRUE(bad.closed_by_server());
  Ws good(fx.srv->http_port(), origin_of(fx));
  good.send(encode(1, Hello{kProtocolVersion, kProtocolVersion, "s3cret", "t"}));
  auto w = good.receive();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->type(), MessageType::Welcome);
}

TEST(HttpServer, RefusesCrossOriginUpgrades) {
  Fixture fx(http_config({"http://review.example:8080"}));
  const int port = fx.srv->http_port();
  auto refused = [&](const std::string& origin, const std::string& host = {}) {
    try {
      Ws ws(port, origin, host);
    } catch (const beast::system_error& e) {
      return e.code() == websocket::error::upgrade_declined;
    }
    return false;
  };
  EXPECT_TRUE(refused("http://evil.example"));
  EXPECT_TRUE(refused("null"));
  // A DNS name pointing here (rebinding) is not same-origin by itself.
  EXPECT_TRUE(refused("http://rebind.example:" + std::to_string(port), "rebind.example:" + std::to_string(port)));
  EXPECT_FALSE(refused("http://review.example:8080"));  // --allow-origin
  EXPECT_FALSE(refused(origin_of(fx)));
  EXPECT_FALSE(refused("http://localhost:" + std::to_string(port), "localhost:" + std::to_string(port)));
  Ws ws(port, origin_of(fx));
  ws.hello();
}

TEST(HttpServer, HostileWebSocketInputIsRefused) {
  Fixture fx(http_config());
  const int port = fx.srv->http_port();
  const std::string origin = origin_of(fx);
  {  // garbage: the decoder's refusal, then the close
    Ws ws(port, origin);
    ws.send(std::vector<uint8_t>(64, 0xAB));
    auto f = ws.receive();
    ASSERT_TRUE(f);
    EXPECT_EQ(code_of(*f), ErrorCode::BadMagic);
    EXPECT_TRUE(ws.closed_by_server());
  }
  {  // a frame before Hello
    Ws ws(port, origin);
    ws.send(encode(5, SceneInfoRequest{}));
    auto f = ws.receive();
    ASSERT_TRUE(f);
    EXPECT_EQ(code_of(*f), ErrorCode::Unauthenticated);
  }
  {  // text instead of a binary frame
    Ws ws(port, origin);
    ws.send_text("{\"hello\":1}");
    auto f = ws.receive();
    ASSERT_TRUE(f);
    EXPECT_EQ(code_of(*f), ErrorCode::InvalidValue);
    EXPECT_TRUE(ws.closed_by_server());
  }
  {  // two frames in one message
    Ws ws(port, origin);
    std::vector<uint8_t> two = encode(1, Hello{});
    const std::vector<uint8_t> again = encode(2, SceneInfoRequest{});
    two.insert(two.end(), again.begin(), again.end());
    ws.send(two);
    auto f = ws.receive();
    ASSERT_TRUE(f);
    EXPECT_EQ(code_of(*f), ErrorCode::InvalidValue);
    EXPECT_TRUE(ws.closed_by_server());
  }
  {  // half a frame
    Ws ws(port, origin);
    std::vector<uint8_t> half = encode(1, Hello{});
    half.resize(half.size() - 3);
    ws.send(half);
    auto f = ws.receive();
    ASSERT_TRUE(f);
    EXPECT_EQ(code_of(*f), ErrorCode::Truncated);
    EXPECT_TRUE(ws.closed_by_server());
  }
  {  // a message over the frame limit: Beast refuses it (close code 1009) before buffering it
    Ws ws(port, origin);
    ws.hello();
    // The server may close while the 64 KiB are still being written (the
    // write then fails with a broken pipe, and a reset can discard the close
    // frame on its way): the close itself is what must happen; its code is
    // checked whenever the close frame arrived.
    beast::error_code write_ec;
    ws.ws.write(net::buffer(std::vector<uint8_t>(64 * 1024, 0)), write_ec);
    EXPECT_TRUE(ws.closed_by_server());
    if (!write_ec || ws.ws.reason().code != websocket::close_code::none)
      EXPECT_EQ(ws.ws.reason().code, websocket::close_code::too_big) << write_ec.message();
  }
  {  // not HTTP at all on the HTTP port
    net::io_context ioc;
    tcp::socket s(ioc);
    s.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), uint16_t(port)));
    const std::string junk(5000, '\x01');
    beast::error_code ec;
    net::write(s, net::buffer(junk), ec);  // the server may close before all of it is read
    char c;
    s.read_some(net::buffer(&c, 1), ec);
    EXPECT_TRUE(ec);  // closed without an answer
  }
  // Still serving, on both listeners.
  expect_server_healthy(fx);
  Ws ws(port, origin);
  ws.hello();
  ws.send(encode(9, small_render(0.25f)));
  auto r = ws.receive();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->type(), MessageType::RenderResult);
}

}  // namespace
