// ssdfd's sessions on the event-loop thread: writing with back-pressure,
// reading frames, closing, accepting a connection, and the handshake (Hello:
// version range, token). See server.hpp for the semantics.
#include "server_impl.hpp"

#include <algorithm>

#include <server/log.hpp>

namespace server {

namespace {
// "10.0.0.7:51234" -> "10.0.0.7", "[::1]:5" -> "[::1]"; Unix peers as they are.
std::string peer_host(const std::string& peer) {
  if (peer.rfind("unix:", 0) == 0) return peer;
  const size_t colon = peer.rfind(':');
  return colon == std::string::npos ? peer : peer.substr(0, colon);
}
}  // namespace

using protocol::ErrorCode;
using protocol::ProtocolError;

// ---- writing ---------------------------------------------------------------
void Server::Impl::send(const SessionPtr& s, std::vector<uint8_t> frame) {
  if (s->closed) return;
  if (s->version != protocol::kProtocolVersion) protocol::set_frame_version(frame, s->version);
  // The write-stall clock starts when there is something to write.
  if (s->wq.empty()) s->last_write_progress = Clock::now();
  s->wq_bytes += frame.size();
  s->wq.push_back(std::move(frame));
  if (s->wq_bytes > cfg.max_write_queue_bytes && !s->paused) {
    s->paused = true;
    log_event(LogLevel::Warn, "backpressure", {{"session", s->id}, {"queued_bytes", s->wq_bytes}});
  }
  if (!s->writing) do_write(s);
}

void Server::Impl::send_error(const SessionPtr& s, uint64_t request, ErrorCode code, const std::string& message) {
  ++errors_by_code[protocol::to_string(code)];
  log_event(LogLevel::Info, "request_error",
            {{"session", s->id}, {"request", request}, {"code", protocol::to_string(code)}, {"message", message}});
  send(s, protocol::encode(request, ProtocolError{code, message}));
}

void Server::Impl::do_write(const SessionPtr& s) {
  s->writing = true;
  if (s->ws) {  // one frame, one binary message (the HTTP thread writes a copy)
    ws_write(s->ws, s, s->wq.front());
    return;
  }
  asio::async_write(s->sock, asio::buffer(s->wq.front()), [this, s](const asio::error_code& ec, size_t) {
    on_written(s, ec ? "write: " + ec.message() : std::string());
  });
}

void Server::Impl::on_written(const SessionPtr& s, const std::string& error) {
  s->writing = false;
  if (s->closed) return;
  if (!error.empty()) {
    close_session(s, error);
    return;
  }
  s->wq_bytes -= s->wq.front().size();
  s->wq.pop_front();
  s->last_activity = s->last_write_progress = Clock::now();
  if (!s->wq.empty()) {
    do_write(s);
  } else if (s->close_after_write) {
    close_session(s, s->close_reason);
    return;
  }
  if (s->paused && s->wq_bytes <= cfg.max_write_queue_bytes / 2) {
    s->paused = false;
    log_event(LogLevel::Debug, "backpressure_released", {{"session", s->id}});
    process_frames(s);
  }
}

// Sends what is queued, then closes (framing errors, bad token, refusals).
void Server::Impl::close_after_flush(const SessionPtr& s, const std::string& reason) {
  if (s->closed) return;
  if (s->wq.empty() && !s->writing) {
    close_session(s, reason);
    return;
  }
  s->close_after_write = true;
  s->close_reason = reason;
}

void Server::Impl::close_session(const SessionPtr& s, const std::string& reason) {
  if (s->closed) return;
  s->closed = true;
  asio::error_code ignored;
  s->sock.shutdown(asio::socket_base::shutdown_both, ignored);
  s->sock.close(ignored);
  if (s->ws) ws_close(s->ws, reason);
  size_t dropped = 0;
  if (s->id != 0) {
    dropped = queue.remove_session(s->id) + analysis_queue.remove_session(s->id);
    // A running analysis of this session stops at its next batch.
    for (auto it = analysis_stops.lower_bound({s->id, 0}); it != analysis_stops.end() && it->first.first == s->id;) {
      it->second->store(true);
      it = analysis_stops.erase(it);
    }
    sessions.erase(s->id);
  }
  log_event(LogLevel::Info, "session_close",
            {{"session", s->id}, {"reason", reason}, {"requests", s->requests},
             {"dropped_jobs", dropped}, {"pending", s->pending.size()}});
  s->pending.clear();
  s->wq.clear();
  s->wq_bytes = 0;
}

// ---- reading ---------------------------------------------------------------
void Server::Impl::start_read(const SessionPtr& s) {
  if (s->closed || s->reading || s->paused || s->close_after_write) return;
  s->reading = true;
  if (s->ws) {  // answered by on_ws_message (ws_sessions.cpp)
    ws_read_next(s->ws, s);
    return;
  }
  s->sock.async_read_some(asio::buffer(s->rbuf), [this, s](const asio::error_code& ec, size_t n) {
    s->reading = false;
    if (s->closed) return;
    if (ec) {
      if (s->decoder->buffered() > 0)
        log_event(LogLevel::Warn, "truncated_frame",
                  {{"session", s->id}, {"buffered_bytes", s->decoder->buffered()},
                   {"wanted_bytes", s->decoder->wanted()}});
      close_session(s, ec == asio::error::eof ? "peer closed" : "read: " + ec.message());
      return;
    }
    s->last_activity = Clock::now();
    s->decoder->feed(std::span<const uint8_t>(s->rbuf.data(), n));
    process_frames(s);
  });
}

// Handles every complete frame in the decoder unless back-pressure pauses
// the session (the rest waits in the decoder), then reads more.
void Server::Impl::process_frames(const SessionPtr& s) {
  while (!s->closed && !s->paused && !s->close_after_write) {
    std::optional<protocol::Frame> f = s->decoder->next();
    if (!f) break;
    handle_frame(s, *f);
  }
  if (s->closed || s->close_after_write) return;
  if (s->decoder->error()) {
    // The stream cannot be resynchronised after a framing error: answer
    // (with the request id if the header got that far) and close.
    const ProtocolError& e = *s->decoder->error();
    send_error(s, s->decoder->error_request_id(), e.code, e.message);
    close_after_flush(s, std::string("framing error: ") + protocol::to_string(e.code));
    return;
  }
  start_read(s);
}

size_t Server::Impl::authed_sessions(const std::string* host) const {
  size_t n = 0;
  for (const auto& [id, x] : sessions)
    if (x->authed && !x->closed && (!host || peer_host(x->peer) == *host)) ++n;
  return n;
}

void Server::Impl::make_handshake_room(const std::string& host) {
  size_t all = 0, of_peer = 0;
  SessionPtr oldest, oldest_of_peer;
  for (const auto& [id, x] : sessions) {
    if (x->authed || x->closed) continue;
    ++all;
    if (!oldest || x->opened < oldest->opened) oldest = x;
    if (peer_host(x->peer) != host) continue;
    ++of_peer;
    if (!oldest_of_peer || x->opened < oldest_of_peer->opened) oldest_of_peer = x;
  }
  // Evict rather than refuse: the newcomer may be the real client.
  if (cfg.max_handshakes_per_peer > 0 && int(of_peer) >= cfg.max_handshakes_per_peer && oldest_of_peer)
    close_session(oldest_of_peer, "handshake slots of this address full (--max-handshakes-per-peer): oldest dropped");
  else if (cfg.max_handshakes > 0 && int(all) >= cfg.max_handshakes && oldest)
    close_session(oldest, "handshake slots full (--max-handshakes): oldest dropped");
}

void Server::Impl::on_accept(Socket sock, const std::string& peer, std::shared_ptr<WsLink> ws) {
  auto s = std::make_shared<Session>(std::move(sock));
  s->peer = peer;
  s->ws = std::move(ws);
  protocol::FrameLimits fl;
  fl.max_payload_bytes = cfg.max_frame_bytes;
  fl.max_frame_bytes = cfg.max_frame_bytes;
  fl.accept_blobs = false;
  s->decoder.emplace(fl);
  if (shutting_down) {
    send_error(s, 0, ErrorCode::ShuttingDown, "server is shutting down");
    close_after_flush(s, "shutting down");
    return;
  }
  const std::string host = peer_host(peer);
  if (int(authed_sessions()) >= cfg.max_sessions) {
    send_error(s, 0, ErrorCode::TooManySessions,
               "session limit reached (" + std::to_string(cfg.max_sessions) + ", --max-sessions)");
    close_after_flush(s, "too many sessions");
    return;
  }
  make_handshake_room(host);
  s->id = ++next_session;
  ++sessions_total;
  sessions[s->id] = s;
  log_event(LogLevel::Info, "session_open", {{"session", s->id}, {"peer", peer}, {"transport", s->ws ? "websocket" : "stream"}});
  start_read(s);
}

// The handshake: version range, then the token (constant-time compare).
void Server::Impl::handle_hello(const SessionPtr& s, const protocol::Frame& f) {
  const uint64_t rid = f.request_id();
  if (s->authed) return send_error(s, rid, ErrorCode::InvalidValue, "hello: session is already authenticated");
  s->version = f.header.version;  // the decoder accepted it: answer in the client's version
  auto d = protocol::decode_hello(f, cfg.limits);
  if (!d.ok()) {
    send_error(s, rid, d.error().code, d.error().message);
    close_after_flush(s, "bad hello");
    return;
  }
  const protocol::Hello& h = d.value();
  // The highest version both speak.
  const uint16_t agreed = std::min(protocol::kProtocolVersion, h.max_version);
  if (agreed < h.min_version || agreed < protocol::kMinProtocolVersion) {
    send_error(s, rid, ErrorCode::VersionMismatch,
               "protocol version mismatch: client speaks [" + std::to_string(h.min_version) + ", " +
                   std::to_string(h.max_version) + "], server speaks [" +
                   std::to_string(protocol::kMinProtocolVersion) + ", " +
                   std::to_string(protocol::kProtocolVersion) + "]");
    close_after_flush(s, "version mismatch");
    return;
  }
  if (!cfg.token.empty() && !constant_time_equal(h.token, cfg.token)) {
    send_error(s, rid, ErrorCode::BadToken, "hello: wrong token");
    close_after_flush(s, "bad token");
    return;
  }
  // The session limits count authenticated sessions only (a crowd of silent
  // connections never locks reviewers out); checked again here because
  // several handshakes may finish together.
  const std::string host = peer_host(s->peer);
  if (int(authed_sessions()) >= cfg.max_sessions ||
      (cfg.max_sessions_per_peer > 0 && int(authed_sessions(&host)) >= cfg.max_sessions_per_peer)) {
    const bool per_peer = int(authed_sessions()) < cfg.max_sessions;
    send_error(s, rid, ErrorCode::TooManySessions,
               per_peer ? "session limit of this address reached (" + std::to_string(cfg.max_sessions_per_peer) +
                              ", --max-sessions-per-peer)"
                        : "session limit reached (" + std::to_string(cfg.max_sessions) + ", --max-sessions)");
    close_after_flush(s, "too many sessions");
    return;
  }
  s->authed = true;
  s->version = agreed;
  protocol::Welcome w;
  w.version = agreed;
  w.server_name = cfg.server_name;
  w.session_id = s->id;
  w.max_width = cfg.limits.max_width;
  w.max_height = cfg.limits.max_height;
  w.max_samples = cfg.limits.max_samples;
  w.max_frame_bytes = cfg.max_frame_bytes;
  w.max_queued = cfg.max_queued_per_session;
  log_event(LogLevel::Info, "hello", {{"session", s->id}, {"client", h.client_name}});
  send(s, protocol::encode(rid, w));
}

}  // namespace server
