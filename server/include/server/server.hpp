// server/server.hpp — ssdfd's core: connections, sessions, auth, limits,
// the bounded render queue and the render thread (docs/architecture.md §7, the protocol server).
//
// Threads:
//   * one Asio event-loop thread owns every socket and all session state
//     (no locks on it);
//   * one render thread owns the RenderBackend (and so the EGL context) and
//     pops jobs from the bounded queue; results are posted back to the loop.
// Only the queue (mutex + condition variable) and the stats counters are
// shared between them.
//
// Semantics (the contract the integration tests check):
//   * every request gets exactly one answer frame with its request id: its
//     result or an Error (code + message);
//   * before a successful Hello only Hello is served (Unauthenticated);
//     with a token configured, Hello must carry it (constant-time compare;
//     BadToken closes the connection);
//   * a session has at most one *queued* render: a newer render supersedes
//     the queued older one (which gets Error Superseded); the render already
//     running is never interrupted;
//   * Cancel(target) removes a queued target (Error Cancelled) or marks a
//     running one so that its result is replaced by Error Cancelled; the
//     Cancel itself gets CancelResult{cancelled};
//   * deadline_ms: a render that cannot start within it gets
//     DeadlineExceeded (GL work is not pre-empted once started); once
//     started, what is left of it bounds the renderer's wait for missing
//     chunks: at the bound the frame is drawn with what is resident and the
//     result says complete = false. progressive = true does not wait at all;
//   * scene state is per session: SetAnimationTime / SetObjectTransform
//     (answered Ack; an empty matrix restores the scene's own pose) apply to
//     that session's later renders and point queries, never to other
//     sessions; a request is answered in the state its session had when it
//     arrived;
//   * refine = true with the same camera/parameters/scene state as the
//     session's previous render min-combines the new frame(s) with the
//     accumulated image (docs/architecture.md §4 refinement);
//   * back-pressure: while a session's unsent answers exceed
//     max_write_queue_bytes the server stops reading that socket; other
//     sessions are unaffected. A session idle (no bytes in or out, nothing
//     pending) for idle_timeout is closed; so is one whose writes make no
//     progress for idle_timeout;
//   * a dropped connection frees the session, its queued jobs and its
//     refinement state;
//   * shutdown (SIGTERM/SIGINT or request_shutdown()): stop accepting, refuse
//     new requests (ShuttingDown), finish what is queued or running, flush,
//     keep the sessions open for drain_linger more (every request that
//     arrives meanwhile is answered ShuttingDown, so a client between two
//     requests is told rather than cut off), then exit;
//   * health (health_port >= 0): a plain HTTP listener of its own answers
//     GET /health (or /ready, /) 200 once the start-up probe — one small
//     real render of the scene on the render thread — succeeded, 503 while
//     starting, after a failed probe and while draining; GET /live 200
//     unless the probe failed (draining is alive). Load balancers and
//     Kubernetes probe it (server/deploy/, docs/architecture.md §7).
#pragma once

#include <server/backend.hpp>

#include <protocol/messages.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace server {

struct ServerConfig {
  std::string listen_host = "127.0.0.1";   // "" = no TCP listener
  int listen_port = 7450;                  // 0 = ephemeral
  std::string unix_path;                   // "" = no Unix socket
  std::string token;                       // "" = no token required (loopback only)
  int max_sessions = 64;
  int max_queued_per_session = 4;          // pending (queued + running) requests per session
  int max_queue_total = 256;               // all sessions
  protocol::Limits limits;                 // resolution, samples, frames, id lists
  uint32_t max_frame_bytes = 1u << 20;     // incoming frame (requests are small)
  size_t max_write_queue_bytes = 64u << 20;// per session, unsent answers before reads pause
  std::chrono::milliseconds idle_timeout{std::chrono::seconds(300)};
  std::chrono::milliseconds drain_timeout{std::chrono::seconds(30)};  // shutdown
  // Connections that have not completed the handshake (Hello/Welcome): they
  // are closed after handshake_timeout, and at most max_handshakes of them
  // (max_handshakes_per_peer from one address) are held — a new connection
  // beyond that evicts the oldest one instead of being refused, so silent or
  // half-sent connections can never lock a real client out. Only
  // authenticated sessions count against max_sessions (and, if > 0,
  // max_sessions_per_peer).
  std::chrono::milliseconds handshake_timeout{std::chrono::seconds(10)};
  int max_handshakes = 128;
  int max_handshakes_per_peer = 32;
  int max_sessions_per_peer = 0;           // 0 = no per-address cap
  // --http (docs/architecture.md §11): the browser page at / and the protocol
  // over a WebSocket at /ws, one frame per binary message; the same
  // loopback / token rule as listen_host. "" = off.
  std::string http_host;
  int http_port = 0;                       // 0 = ephemeral
  std::vector<std::string> allow_origins;  // cross-origin pages allowed to open /ws, "http://host:port"
  bool handle_signals = true;              // SIGTERM/SIGINT start a graceful shutdown
  // After the drain (nothing queued, running or unsent) sessions stay open
  // this long, answering ShuttingDown, before the server exits.
  std::chrono::milliseconds drain_linger{std::chrono::milliseconds(500)};
  // Health endpoint (see above): health_port < 0 = none, 0 = ephemeral. Not
  // subject to the token policy: it says nothing but ready / not ready.
  std::string health_host = "127.0.0.1";
  int health_port = -1;
  std::string server_name = "ssdfd";
};

// Throws std::invalid_argument if a non-loopback listen or HTTP address is
// configured without a token (or the host is not a literal address /
// "localhost").
void check_listen_policy(const ServerConfig& config);

class Server {
 public:
  Server(ServerConfig config, std::unique_ptr<RenderBackend> backend);
  ~Server();  // shuts down (waits for the threads)
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Starts the render thread (backend->start(), waited for), binds the
  // listeners and starts the event loop thread. Throws std::runtime_error
  // (backend failure, bind failure).
  void start();
  // Bound TCP port (after start(); useful with port 0), or -1.
  int port() const;
  std::string tcp_endpoint() const;   // "127.0.0.1:PORT"
  int http_port() const;              // bound --http port, or -1
  // Bound port of the health listener (after start()), or -1.
  int health_port() const;
  // True once the start-up probe render succeeded and while not draining
  // (what GET /health answers 200 to). Any thread.
  bool ready() const;
  // Blocks until the server has shut down (signal or request_shutdown()).
  void wait();
  // Starts a graceful shutdown from any thread.
  void request_shutdown();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Constant-time comparison (the time depends on the lengths only).
bool constant_time_equal(const std::string& a, const std::string& b);

}  // namespace server
