// Internal to the server library: `ssdfd --http` (docs/architecture.md §11).
// HTTP serves the page embedded at build time; a WebSocket at /ws carries the
// protocol, one frame per binary message, into an ordinary Session (the same
// decoder, limits, handshake and request handlers as a TCP connection).
//
// Boost.Beast runs on Boost.Asio while the sessions live on the standalone
// Asio loop, so HTTP and the WebSocket streams get a thread of their own (the
// HTTP thread). The loop talks to a connection only through the ws_* calls
// below, which post to the HTTP thread; the HTTP thread answers by posting to
// the loop (Server::Impl::on_ws_*), holding sessions only as weak pointers so
// that a Session is only ever destroyed on the loop thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace server {

struct Session;
class WsLink;  // one WebSocket connection (http_listener.cpp)

// Loop thread: reads the next message (answered by Impl::on_ws_message or
// on_ws_read_failed), writes one frame as one binary message (answered by
// Impl::on_ws_written), closes (a close frame with the reason, or at once
// while a write is under way). After close, reads and writes fail.
void ws_read_next(const std::shared_ptr<WsLink>& link, std::weak_ptr<Session> session);
void ws_write(const std::shared_ptr<WsLink>& link, std::weak_ptr<Session> session, std::vector<uint8_t> frame);
void ws_close(const std::shared_ptr<WsLink>& link, const std::string& reason);

// The loop's side, implemented by Server::Impl: called on the HTTP thread,
// each posts its work to the loop.
class WsSink {
 public:
  virtual void ws_opened(std::shared_ptr<WsLink> link, std::string peer) = 0;  // upgrade accepted
  virtual void ws_message(std::weak_ptr<Session> session, std::vector<uint8_t> message, bool binary) = 0;
  virtual void ws_read_failed(std::weak_ptr<Session> session, std::string reason) = 0;
  virtual void ws_written(std::weak_ptr<Session> session, std::string error) = 0;  // "" = sent

 protected:
  ~WsSink() = default;
};

struct HttpConfig {
  std::string host;                        // literal address or localhost
  int port = 0;                            // 0 = ephemeral
  std::vector<std::string> allow_origins;  // cross-origin pages allowed to open /ws ("http://host:port")
  uint32_t max_message_bytes = 1u << 20;   // a WebSocket message (= one frame): the frame limit
  int max_connections = 64;                // plain HTTP connections at once; WebSockets count as sessions
};

class HttpListener {
 public:
  struct State;
  HttpListener(HttpConfig config, WsSink& sink);
  ~HttpListener();
  HttpListener(const HttpListener&) = delete;
  HttpListener& operator=(const HttpListener&) = delete;
  // Binds cfg.http_host:cfg.http_port and starts the HTTP thread; returns the
  // bound port. Throws std::runtime_error on a bind failure.
  int start();
  // Any thread: stops accepting and closes plain HTTP connections; the
  // WebSocket ones close with their sessions. join() waits for the thread.
  void stop();
  void join();

 private:
  std::shared_ptr<State> st_;
};

}  // namespace server
