// ssdfd's health endpoint on the event-loop thread: a minimal HTTP/1.x
// responder on a listener of its own (server.hpp, health). It reads one
// request head, answers and closes: GET /health (/ready, /) is 200 when the
// start-up probe render succeeded and the server is not draining, else 503;
// GET /live is 200 unless the probe failed. Small on purpose: load balancers
// (HAProxy's httpchk) and Kubernetes probes need nothing more, and it stays
// apart from any richer HTTP front end.
#include "server_impl.hpp"

#include <server/log.hpp>

#include <sstream>

namespace server {

struct HealthConn {
  HealthConn(asio::ip::tcp::socket s, asio::io_context& io) : sock(std::move(s)), timer(io) {}
  asio::ip::tcp::socket sock;
  asio::steady_timer timer;        // the whole exchange must finish within it
  std::array<char, 1024> buf{};
  std::string head, reply;
};

namespace {

constexpr size_t kMaxHead = 8192;           // a probe's request is a few hundred bytes
constexpr int kMaxHealthConnections = 64;   // beyond it new ones are closed at once
constexpr auto kHealthTimeout = std::chrono::seconds(2);

std::string json_escape(const std::string& s) {
  std::string o;
  for (char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      o += '\\';
      o += ch;
    } else if (c < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else {
      o += ch;
    }
  }
  return o;
}

std::string http_answer(int status, const char* reason, const std::string& body, bool head_only) {
  std::ostringstream o;
  o << "HTTP/1.1 " << status << ' ' << reason << "\r\nContent-Type: application/json\r\nContent-Length: "
    << body.size() << "\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
  if (!head_only) o << body;
  return o.str();
}

}  // namespace

std::string Server::Impl::health_reply(const std::string& head) {
  // Request line: METHOD SP TARGET SP VERSION.
  const std::string line = head.substr(0, head.find_first_of("\r\n"));
  const size_t sp1 = line.find(' '), sp2 = sp1 == std::string::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp1 == std::string::npos || sp2 == std::string::npos || line.compare(sp2 + 1, 5, "HTTP/") != 0)
    return http_answer(400, "Bad Request", "{\"error\":\"expected an HTTP/1.x request line\"}\n", false);
  const std::string method = line.substr(0, sp1);
  std::string path = line.substr(sp1 + 1, sp2 - sp1 - 1);
  if (const size_t q = path.find('?'); q != std::string::npos) path.resize(q);
  const bool head_only = method == "HEAD";
  if (method != "GET" && !head_only)
    return http_answer(405, "Method Not Allowed", "{\"error\":\"GET or HEAD only\"}\n", false);
  const auto probe = ProbeState(probe_state.load());
  std::string message;
  double pms = 0;
  {
    std::lock_guard lock(stats_mutex);
    message = probe_message;
    pms = probe_ms;
  }
  const char* status = probe == ProbeState::Failed    ? "failed"
                       : probe == ProbeState::Pending ? "starting"
                       : shutting_down                ? "draining"
                                                      : "ready";
  size_t authed = authed_sessions();
  std::ostringstream body;
  body << "{\"status\":\"" << status << "\",\"ready\":" << (is_ready() ? "true" : "false")
       << ",\"live\":" << (probe != ProbeState::Failed ? "true" : "false") << ",\"sessions\":" << authed
       << ",\"queue_depth\":" << queue.depth() << ",\"probe_ms\":" << pms;
  if (!message.empty()) body << ",\"message\":\"" << json_escape(message) << "\"";
  body << "}\n";
  bool ok;
  if (path == "/" || path == "/health" || path == "/ready" || path == "/readyz")
    ok = is_ready();
  else if (path == "/live" || path == "/livez")
    ok = probe != ProbeState::Failed;
  else
    return http_answer(404, "Not Found", "{\"error\":\"paths: /health /ready /live\"}\n", head_only);
  return ok ? http_answer(200, "OK", body.str(), head_only)
            : http_answer(503, "Service Unavailable", body.str(), head_only);
}

void Server::Impl::serve_health(const std::shared_ptr<HealthConn>& c) {
  c->sock.async_read_some(asio::buffer(c->buf), [this, c](const asio::error_code& ec, size_t n) {
    if (ec) {
      c->timer.cancel();
      health_conns.erase(c);
      return;
    }
    c->head.append(c->buf.data(), n);
    const bool complete = c->head.find("\r\n\r\n") != std::string::npos || c->head.find("\n\n") != std::string::npos;
    if (!complete && c->head.size() <= kMaxHead) return serve_health(c);
    ++health_checks;
    c->reply = complete ? health_reply(c->head)
                        : http_answer(431, "Request Header Fields Too Large",
                                      "{\"error\":\"request head too large\"}\n", false);
    asio::async_write(c->sock, asio::buffer(c->reply), [this, c](const asio::error_code&, size_t) {
      asio::error_code ignored;
      c->sock.shutdown(asio::socket_base::shutdown_both, ignored);
      c->sock.close(ignored);
      c->timer.cancel();
      health_conns.erase(c);
    });
  });
}

void Server::Impl::accept_health() {
  health_acceptor->async_accept([this](const asio::error_code& ec, asio::ip::tcp::socket sock) {
    if (ec) {
      if (ec != asio::error::operation_aborted && health_acceptor && health_acceptor->is_open()) {
        log_event(LogLevel::Warn, "health_accept_failed", {{"error", ec.message()}});
        accept_health();
      }
      return;
    }
    if (int(health_conns.size()) < kMaxHealthConnections) {
      auto c = std::make_shared<HealthConn>(std::move(sock), io);
      health_conns.insert(c);
      c->timer.expires_after(kHealthTimeout);
      c->timer.async_wait([this, c](const asio::error_code& tec) {
        if (tec) return;  // cancelled: the exchange finished
        asio::error_code ignored;
        c->sock.close(ignored);
        health_conns.erase(c);
      });
      serve_health(c);
    }  // else: the socket closes here; a prober retries
    accept_health();
  });
}

void Server::Impl::listen_health() {
  if (cfg.health_port < 0) return;
  asio::ip::address addr = cfg.health_host == "localhost" ? asio::ip::address_v4::loopback()
                                                          : asio::ip::make_address(cfg.health_host);
  asio::ip::tcp::endpoint ep(addr, uint16_t(cfg.health_port));
  health_acceptor.emplace(io);
  health_acceptor->open(ep.protocol());
  health_acceptor->set_option(asio::socket_base::reuse_address(true));
  asio::error_code ec;
  health_acceptor->bind(ep, ec);
  if (ec)
    throw std::runtime_error("bind --health " + cfg.health_host + ":" + std::to_string(cfg.health_port) + ": " +
                             ec.message());
  health_acceptor->listen(asio::socket_base::max_listen_connections);
  bound_health_port = health_acceptor->local_endpoint().port();
  accept_health();
}

void Server::Impl::close_health() {
  asio::error_code ignored;
  if (health_acceptor) health_acceptor->close(ignored);
  for (const auto& c : health_conns) {
    c->sock.close(ignored);
    c->timer.cancel();
  }
  health_conns.clear();
}

}  // namespace server
