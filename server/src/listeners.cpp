// ssdfd's listeners and timers on the event-loop thread: TCP and Unix
// acceptors, the sweep (deadlines of queued jobs, idle sessions, drain on
// shutdown) and graceful shutdown. See server.hpp for the semantics.
#include "server_impl.hpp"

#include <server/log.hpp>

#include <sys/stat.h>
#include <unistd.h>

namespace server {

using protocol::ErrorCode;

void Server::Impl::sweep() {
  const auto now = Clock::now();
  for (Job& j : queue.take_expired(now)) {
    auto sit = sessions.find(j.session);
    if (sit == sessions.end()) continue;
    SessionPtr s = sit->second;
    s->pending.forget(j.request);
    send_error(s, j.request, ErrorCode::DeadlineExceeded,
               "render could not start within its deadline of " + std::to_string(j.render.deadline_ms) + " ms");
  }
  std::vector<SessionPtr> idle;
  for (auto& [id, s] : sessions) {
    const bool stalled_writes = !s->wq.empty() && now - s->last_write_progress > cfg.idle_timeout;
    const bool idle_session = s->wq.empty() && s->pending.empty() && now - s->last_activity > cfg.idle_timeout;
    if (stalled_writes || idle_session) idle.push_back(s);
  }
  for (auto& s : idle) close_session(s, "idle timeout");
  std::vector<SessionPtr> slow;
  for (auto& [id, s] : sessions)
    if (!s->authed && !s->closed && now - s->opened > cfg.handshake_timeout) slow.push_back(s);
  for (auto& s : slow) close_session(s, "no hello within the handshake timeout (--handshake-timeout)");
  if (shutting_down) {
    bool drained = queue.idle() && analysis_queue.idle();
    for (auto& [id, s] : sessions) drained = drained && s->pending.empty() && s->wq.empty();
    // Drained: linger so that a client that sends its next request now is
    // answered ShuttingDown instead of finding the connection gone (it
    // cannot tell whether a request lost that way was served). Over as soon
    // as every client has gone.
    if (!drained) drained_since.reset();
    else if (!drained_since) drained_since = now;
    const bool lingered = drained && (sessions.empty() || now - *drained_since >= cfg.drain_linger);
    if (lingered || now - shutdown_started > cfg.drain_timeout) {
      finish_shutdown(drained);
      return;
    }
  }
  sweep_timer.expires_after(std::chrono::milliseconds(10));
  sweep_timer.async_wait([this](const asio::error_code& ec) {
    if (!ec) sweep();
  });
}

void Server::Impl::begin_shutdown(const std::string& why) {
  if (shutting_down) return;
  shutting_down = true;
  draining = true;  // the health check answers 503 from now on
  shutdown_started = Clock::now();
  log_event(LogLevel::Info, "shutdown_begin",
            {{"reason", why}, {"sessions", sessions.size()}, {"queue_depth", queue.depth()}});
  asio::error_code ignored;
  if (tcp_acceptor) tcp_acceptor->close(ignored);
  if (unix_acceptor) unix_acceptor->close(ignored);
  if (http) http->stop();
}

void Server::Impl::finish_shutdown(bool drained) {
  if (finished) return;
  finished = true;
  std::vector<SessionPtr> all;
  for (auto& [id, s] : sessions) all.push_back(s);
  for (auto& s : all) close_session(s, "server shutdown");
  close_health();
  queue.stop();
  analysis_queue.stop();
  asio::error_code ignored;
  signals.cancel(ignored);
  sweep_timer.cancel();
  if (!cfg.unix_path.empty()) ::unlink(cfg.unix_path.c_str());
  if (http) http->stop();
  log_event(LogLevel::Info, "shutdown_done", {{"drained", drained ? "true" : "false"}});
  work.reset();
}

void Server::Impl::accept_tcp() {
  tcp_acceptor->async_accept([this](const asio::error_code& ec, asio::ip::tcp::socket sock) {
    if (ec) {
      if (ec != asio::error::operation_aborted && !shutting_down) {
        log_event(LogLevel::Warn, "accept_failed", {{"error", ec.message()}});
        accept_tcp();
      }
      return;
    }
    asio::error_code ignored;
    sock.set_option(asio::ip::tcp::no_delay(true), ignored);
    auto ep = sock.remote_endpoint(ignored);
    std::string peer = ep.address().to_string() + ":" + std::to_string(ep.port());
    on_accept(Socket(std::move(sock)), peer);
    accept_tcp();
  });
}

void Server::Impl::accept_unix() {
  unix_acceptor->async_accept([this](const asio::error_code& ec, asio::local::stream_protocol::socket sock) {
    if (ec) {
      if (ec != asio::error::operation_aborted && !shutting_down) {
        log_event(LogLevel::Warn, "accept_failed", {{"error", ec.message()}});
        accept_unix();
      }
      return;
    }
    on_accept(Socket(std::move(sock)), "unix:" + cfg.unix_path);
    accept_unix();
  });
}

void Server::Impl::listen() {
  if (!cfg.listen_host.empty()) {
    asio::ip::address addr =
        cfg.listen_host == "localhost" ? asio::ip::address_v4::loopback() : asio::ip::make_address(cfg.listen_host);
    asio::ip::tcp::endpoint ep(addr, uint16_t(cfg.listen_port));
    tcp_acceptor.emplace(io);
    tcp_acceptor->open(ep.protocol());
    tcp_acceptor->set_option(asio::socket_base::reuse_address(true));
    asio::error_code ec;
    tcp_acceptor->bind(ep, ec);
    if (ec)
      throw std::runtime_error("bind " + cfg.listen_host + ":" + std::to_string(cfg.listen_port) + ": " +
                               ec.message());
    tcp_acceptor->listen(asio::socket_base::max_listen_connections);
    bound_port = tcp_acceptor->local_endpoint().port();
    accept_tcp();
  }
  if (!cfg.unix_path.empty()) {
    struct stat st {};
    if (::lstat(cfg.unix_path.c_str(), &st) == 0) {
      if (!S_ISSOCK(st.st_mode))
        throw std::runtime_error("--unix " + cfg.unix_path + ": exists and is not a socket");
      ::unlink(cfg.unix_path.c_str());  // stale socket of an earlier run
    }
    unix_acceptor.emplace(io);
    asio::local::stream_protocol::endpoint ep(cfg.unix_path);
    unix_acceptor->open(ep.protocol());
    asio::error_code ec;
    unix_acceptor->bind(ep, ec);
    if (ec) throw std::runtime_error("bind unix:" + cfg.unix_path + ": " + ec.message());
    unix_acceptor->listen(asio::socket_base::max_listen_connections);
    accept_unix();
  }
  if (!cfg.http_host.empty()) {
    HttpConfig hc;
    hc.host = cfg.http_host;
    hc.port = cfg.http_port;
    hc.allow_origins = cfg.allow_origins;
    hc.max_message_bytes = cfg.max_frame_bytes;
    http = std::make_unique<HttpListener>(std::move(hc), *this);
    http_port = http->start();
  }
  if (!tcp_acceptor && !unix_acceptor && !http) throw std::runtime_error("no listener configured");
  listen_health();
}

}  // namespace server
