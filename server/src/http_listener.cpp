// `ssdfd --http`: the page and the WebSocket bridge on the HTTP thread, with
// Boost.Beast (see http_listener.hpp; docs/architecture.md §11).
#include "http_listener.hpp"

#include <server/log.hpp>

#include "server_embedded.hpp"  // server::web::index_html, app_js, style_css (cmake/Embed.cmake)

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <list>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <thread>

namespace server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

namespace {

struct Asset {
  std::string_view path, type, body;
};
// The page, embedded at build time (server/CMakeLists.txt bundles client/web).
constexpr Asset kAssets[] = {
    {"/", "text/html; charset=utf-8", web::index_html},
    {"/index.html", "text/html; charset=utf-8", web::index_html},
    {"/app.js", "text/javascript; charset=utf-8", web::app_js},
    {"/style.css", "text/css; charset=utf-8", web::style_css},
};

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return out;
}

// "host:port" / "[v6]:port" -> host, as it is spelled.
std::string host_of(std::string_view authority) {
  if (!authority.empty() && authority.front() == '[') {
    const size_t close = authority.find(']');
    return std::string(authority.substr(0, close == std::string_view::npos ? authority.size() : close + 1));
  }
  return std::string(authority.substr(0, authority.find(':')));
}

// A name DNS could point anywhere (rebinding), as opposed to an address.
bool is_literal_or_localhost(const std::string& host) {
  if (host == "localhost") return true;
  std::string h = host;
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  boost::system::error_code ec;
  net::ip::make_address(h, ec);
  return !ec;
}

}  // namespace

// Cross-origin WebSocket upgrades are refused (a page elsewhere must not
// drive this server through a reviewer's browser). Browsers always send
// Origin on a WebSocket upgrade; programs that send none are not browsers and
// pass (the token still guards the session). Same-origin means the page was
// served here: Origin equals http://Host — when Host names an address or
// localhost; a DNS name could be rebound to this address, so it needs
// --allow-origin like any other origin.
static bool origin_allowed(std::string_view origin, std::string_view host_header,
                           const std::vector<std::string>& allowed) {
  if (origin.empty()) return true;
  const std::string o = lower(origin);
  for (const std::string& a : allowed)
    if (lower(a) == o) return true;
  if (host_header.empty()) return false;
  return o == "http://" + lower(host_header) && is_literal_or_localhost(host_of(lower(host_header)));
}

struct HttpListener::State : std::enable_shared_from_this<HttpListener::State> {
  State(HttpConfig c, WsSink& s) : cfg(std::move(c)), sink(s) {}
  HttpConfig cfg;
  WsSink& sink;
  net::io_context ioc{1};
  std::optional<net::executor_work_guard<net::io_context::executor_type>> work;
  std::optional<tcp::acceptor> acceptor;
  std::thread thread;
  int connections = 0;                                  // plain HTTP ones, HTTP thread only
  std::list<std::weak_ptr<struct HttpConn>> conns;      // for stop()
  bool stopped = false;
  void accept();
};

class WsLink : public std::enable_shared_from_this<WsLink> {
 public:
  WsLink(std::shared_ptr<HttpListener::State> st, tcp::socket sock, std::string peer)
      : st_(std::move(st)), ws_(std::move(sock)), peer_(std::move(peer)) {}

  void accept(http::request<http::empty_body> req) {
    websocket::stream_base::timeout t = websocket::stream_base::timeout::suggested(beast::role_type::server);
    t.handshake_timeout = std::chrono::seconds(5);  // opening and closing handshakes
    ws_.set_option(t);
    ws_.read_message_max(st_->cfg.max_message_bytes);  // larger: refused by Beast with close code 1009
    ws_.binary(true);
    // One WebSocket frame per message, written at once: Beast's default
    // auto-fragment cuts a message into frames of write_buffer_bytes (4 KiB),
    // each its own write, so a 400x400 render answer (about 4.6 MB with the
    // per-pixel truth) went out as over a thousand small writes for the
    // browser to reassemble (bench/web_latency.py).
    ws_.auto_fragment(false);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& r) { r.set(http::field::server, "ssdfd"); }));
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec) {
        log_event(LogLevel::Info, "ws_upgrade_failed", {{"peer", self->peer_}, {"error", ec.message()}});
        return;
      }
      self->st_->sink.ws_opened(self, self->peer_);
    });
  }

  void read_next(std::weak_ptr<Session> s) {
    if (closed_) return st_->sink.ws_read_failed(std::move(s), "websocket closed");
    rbuf_.clear();
    ws_.async_read(rbuf_, [self = shared_from_this(), s](beast::error_code ec, size_t) {
      if (ec) {
        std::string why = ec == websocket::error::closed ? std::string("peer closed")
                          : ec == websocket::error::message_too_big
                              ? "websocket message larger than the frame limit (--max-frame-bytes)"
                              : "websocket read: " + ec.message();
        self->st_->sink.ws_read_failed(s, std::move(why));
        return;
      }
      const auto data = self->rbuf_.cdata();
      const auto* p = static_cast<const uint8_t*>(data.data());
      self->st_->sink.ws_message(s, std::vector<uint8_t>(p, p + data.size()), self->ws_.got_binary());
    });
  }

  void write(std::weak_ptr<Session> s, std::vector<uint8_t> frame) {
    if (closed_) return st_->sink.ws_written(std::move(s), "websocket closed");
    out_ = std::move(frame);
    writing_ = true;
    ws_.async_write(net::buffer(out_), [self = shared_from_this(), s](beast::error_code ec, size_t) {
      self->writing_ = false;
      self->out_.clear();
      self->st_->sink.ws_written(s, ec ? "websocket write: " + ec.message() : std::string());
    });
  }

  void close(const std::string& reason) {
    if (closed_) return;
    closed_ = true;
    if (writing_ || !ws_.is_open()) {  // a close frame cannot overtake a message under way
      beast::error_code ignored;
      beast::get_lowest_layer(ws_).socket().close(ignored);
      return;
    }
    // A close frame's reason is at most 123 bytes.
    websocket::close_reason cr(websocket::close_code::normal, reason.substr(0, 123));
    ws_.async_close(cr, [self = shared_from_this()](beast::error_code) {
      beast::error_code ignored;
      beast::get_lowest_layer(self->ws_).socket().close(ignored);
    });
  }

  net::any_io_executor executor() { return ws_.get_executor(); }

 private:
  std::shared_ptr<HttpListener::State> st_;
  websocket::stream<beast::tcp_stream> ws_;
  std::string peer_;
  beast::flat_buffer rbuf_;
  std::vector<uint8_t> out_;
  bool writing_ = false;
  bool closed_ = false;
};

void ws_read_next(const std::shared_ptr<WsLink>& link, std::weak_ptr<Session> session) {
  net::post(link->executor(), [link, session = std::move(session)]() mutable { link->read_next(std::move(session)); });
}
void ws_write(const std::shared_ptr<WsLink>& link, std::weak_ptr<Session> session, std::vector<uint8_t> frame) {
  net::post(link->executor(), [link, session = std::move(session), frame = std::move(frame)]() mutable {
    link->write(std::move(session), std::move(frame));
  });
}
void ws_close(const std::shared_ptr<WsLink>& link, const std::string& reason) {
  net::post(link->executor(), [link, reason] { link->close(reason); });
}

// One plain HTTP connection: GET of the page's files, or the upgrade at /ws.
struct HttpConn : std::enable_shared_from_this<HttpConn> {
  HttpConn(std::shared_ptr<HttpListener::State> st, tcp::socket sock, std::string peer)
      : st(std::move(st)), stream(std::move(sock)), peer(std::move(peer)) {}
  ~HttpConn() {
    --st->connections;
  }
  std::shared_ptr<HttpListener::State> st;
  beast::tcp_stream stream;
  std::string peer;
  beast::flat_buffer buf;
  std::optional<http::request_parser<http::empty_body>> parser;
  http::response<http::string_body> res;

  void read() {
    parser.emplace();
    parser->header_limit(16 * 1024);
    parser->body_limit(0);  // requests here have no body
    stream.expires_after(std::chrono::seconds(10));
    http::async_read(stream, buf, *parser, [self = shared_from_this()](beast::error_code ec, size_t) {
      self->on_read(ec);
    });
  }

  void respond(http::status status, std::string_view type, std::string body, bool keep_alive) {
    res = {};
    res.version(11);
    res.result(status);
    res.set(http::field::server, "ssdfd");
    res.set(http::field::content_type, beast::string_view(type.data(), type.size()));
    res.set(http::field::cache_control, "no-store");
    res.set("X-Content-Type-Options", "nosniff");
    res.set("Referrer-Policy", "no-referrer");
    res.set("Content-Security-Policy",
            "default-src 'self'; connect-src 'self'; img-src 'self' blob: data:; style-src 'self'; "
            "frame-ancestors 'none'");
    res.keep_alive(keep_alive);
    res.body() = std::move(body);
    res.prepare_payload();
    http::async_write(stream, res, [self = shared_from_this()](beast::error_code ec, size_t) {
      if (ec || !self->res.keep_alive() || self->st->stopped) {
        beast::error_code ignored;
        self->stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
        return;
      }
      self->read();
    });
  }

  void on_read(beast::error_code ec) {
    if (ec) return;  // closed, timed out, or not HTTP (Beast refused the header)
    const auto& req = parser->get();
    const std::string_view target(req.target().data(), req.target().size());
    // The path only: a query string could hold anything, the token included.
    const std::string path(target.substr(0, target.find_first_of("?#")));
    if (websocket::is_upgrade(req)) {
      const std::string_view origin(req[http::field::origin].data(), req[http::field::origin].size());
      const std::string_view host(req[http::field::host].data(), req[http::field::host].size());
      if (path != "/ws") return respond(http::status::not_found, "text/plain", "no WebSocket here: use /ws\n", false);
      if (!origin_allowed(origin, host, st->cfg.allow_origins)) {
        log_event(LogLevel::Warn, "ws_origin_refused", {{"peer", peer}, {"origin", std::string(origin.substr(0, 200))}});
        return respond(http::status::forbidden, "text/plain",
                       "cross-origin WebSocket refused (ssdfd --allow-origin names the allowed origins)\n", false);
      }
      stream.expires_never();  // the WebSocket has its own timeouts; the session its idle timeout
      auto link = std::make_shared<WsLink>(st, stream.release_socket(), peer);
      link->accept(parser->release());
      return;
    }
    if (req.method() != http::verb::get && req.method() != http::verb::head)
      return respond(http::status::method_not_allowed, "text/plain", "only GET\n", false);
    for (const Asset& a : kAssets)
      if (a.path == path) {
        respond(http::status::ok, a.type, req.method() == http::verb::head ? std::string() : std::string(a.body),
                req.keep_alive());
        return;
      }
    respond(http::status::not_found, "text/plain", "not found\n", req.keep_alive());
  }
};

void HttpListener::State::accept() {
  acceptor->async_accept([self = shared_from_this()](beast::error_code ec, tcp::socket sock) {
    if (ec) {
      if (ec != net::error::operation_aborted && !self->stopped) {
        log_event(LogLevel::Warn, "http_accept_failed", {{"error", ec.message()}});
        self->accept();
      }
      return;
    }
    beast::error_code ignored;
    const auto ep = sock.remote_endpoint(ignored);
    std::string peer = ep.address().to_string() + ":" + std::to_string(ep.port());
    if (self->connections >= self->cfg.max_connections) {
      sock.close(ignored);  // a crowd of idle HTTP connections gets no more descriptors
    } else {
      sock.set_option(tcp::no_delay(true), ignored);
      ++self->connections;
      auto c = std::make_shared<HttpConn>(self, std::move(sock), std::move(peer));
      self->conns.remove_if([](const std::weak_ptr<HttpConn>& w) { return w.expired(); });
      self->conns.push_back(c);
      c->read();
    }
    self->accept();
  });
}

HttpListener::HttpListener(HttpConfig config, WsSink& sink) : st_(std::make_shared<State>(std::move(config), sink)) {}

HttpListener::~HttpListener() {
  stop();
  join();
  // What is still queued after the loop ended (a stop() posted once the
  // thread had finished, a handler of a connection closed at the end) holds
  // the state it lives in: run it here (each sees `stopped` and returns), or
  // the state, its io_context and those handlers keep each other alive
  // (LeakSanitizer found exactly that cycle).
  if (!st_->thread.joinable()) {
    st_->ioc.restart();
    st_->ioc.poll();
  }
  st_->conns.clear();
}

int HttpListener::start() {
  State& s = *st_;
  boost::system::error_code ec;
  const net::ip::address addr =
      s.cfg.host == "localhost" ? net::ip::address(net::ip::address_v4::loopback()) : net::ip::make_address(s.cfg.host, ec);
  if (ec) throw std::runtime_error("--http: \"" + s.cfg.host + "\" is not an IP address (or localhost)");
  const tcp::endpoint ep(addr, uint16_t(s.cfg.port));
  s.acceptor.emplace(s.ioc);
  s.acceptor->open(ep.protocol());
  s.acceptor->set_option(net::socket_base::reuse_address(true));
  s.acceptor->bind(ep, ec);
  if (ec) throw std::runtime_error("bind --http " + s.cfg.host + ":" + std::to_string(s.cfg.port) + ": " + ec.message());
  s.acceptor->listen(net::socket_base::max_listen_connections);
  const int port = s.acceptor->local_endpoint().port();
  s.work.emplace(net::make_work_guard(s.ioc));
  s.accept();
  s.thread = std::thread([st = st_] { st->ioc.run(); });
  return port;
}

void HttpListener::stop() {
  net::post(st_->ioc, [st = st_] {
    if (st->stopped) return;
    st->stopped = true;
    beast::error_code ignored;
    if (st->acceptor) st->acceptor->close(ignored);
    for (auto& w : st->conns)
      if (auto c = w.lock()) c->stream.socket().close(ignored);
    st->work.reset();  // the thread ends once the WebSocket closes are done
  });
}

void HttpListener::join() {
  if (st_->thread.joinable() && st_->thread.get_id() != std::this_thread::get_id()) st_->thread.join();
}

}  // namespace server
