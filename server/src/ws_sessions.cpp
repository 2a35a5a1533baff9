// A WebSocket connection's Session on the loop thread (docs/architecture.md
// §11): the HTTP thread's events posted to the loop, and the one rule the
// WebSocket adds — a binary message carries exactly one protocol frame —
// before the frame goes through the session's ordinary FrameDecoder.
#include "server_impl.hpp"

#include <server/log.hpp>

namespace server {

using protocol::ErrorCode;

void Server::Impl::ws_opened(std::shared_ptr<WsLink> link, std::string peer) {
  asio::post(io, [this, link = std::move(link), peer = std::move(peer)]() mutable {
    // The same admission as a TCP connection: shutdown, session and
    // handshake limits, the handshake deadline.
    on_accept(Socket(io), peer, std::move(link));
  });
}

void Server::Impl::ws_message(std::weak_ptr<Session> session, std::vector<uint8_t> message, bool binary) {
  asio::post(io, [this, session = std::move(session), message = std::move(message), binary] {
    if (SessionPtr s = session.lock()) on_ws_message(s, message, binary);
  });
}

void Server::Impl::ws_read_failed(std::weak_ptr<Session> session, std::string reason) {
  asio::post(io, [this, session = std::move(session), reason = std::move(reason)] {
    SessionPtr s = session.lock();
    if (!s) return;
    s->reading = false;
    close_session(s, reason);
  });
}

void Server::Impl::ws_written(std::weak_ptr<Session> session, std::string error) {
  asio::post(io, [this, session = std::move(session), error = std::move(error)] {
    if (SessionPtr s = session.lock()) on_written(s, error);
  });
}

void Server::Impl::on_ws_message(const SessionPtr& s, const std::vector<uint8_t>& message, bool binary) {
  s->reading = false;
  if (s->closed) return;
  s->last_activity = Clock::now();
  if (!binary) {
    send_error(s, 0, ErrorCode::InvalidValue, "websocket: protocol frames travel as binary messages, not text");
    close_after_flush(s, "websocket text message");
    return;
  }
  // Reads stop while a message's frame waits (back-pressure), so the decoder
  // holds nothing else: the message is fed whole and must be one frame. A bad
  // header is the decoder's to report (process_frames answers and closes).
  s->decoder->feed(message);
  const uint64_t expected = message.size() >= protocol::kHeaderSize
                                ? protocol::kHeaderSize + protocol::decode_header(message.data()).body_length()
                                : uint64_t(protocol::kHeaderSize);
  if (expected != message.size()) {
    // The decoder judges the header first (magic, version, type, limits);
    // a frame it returns from an overlong message is dropped with it.
    if (message.size() >= protocol::kHeaderSize) (void)s->decoder->next();
    if (!s->decoder->error()) {
      const bool short_message = message.size() < expected;
      send_error(s, 0, short_message ? ErrorCode::Truncated : ErrorCode::InvalidValue,
                 "websocket: a message carries exactly one frame; this one has " + std::to_string(message.size()) +
                     " bytes, its frame " + std::to_string(expected));
      close_after_flush(s, short_message ? "websocket message ends inside its frame"
                                         : "websocket message holds more than one frame");
      return;
    }
  }
  process_frames(s);
}

}  // namespace server
