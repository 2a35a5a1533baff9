// Internal to the server library: the state behind server::Server, shared by
// its translation units (server.hpp has the semantics):
//   sessions.cpp          writing, reading, closing, accepting, the handshake
//   request_handlers.cpp  one handler per request type, stats, answers of jobs
//   render_thread.cpp     the render thread: backend calls, refinement
//   analysis_thread.cpp   the analysis thread: clearance analyses, progress
//   listeners.cpp         acceptors, the sweep timer, graceful shutdown
//   health.cpp            the HTTP health listener (ready / draining)
//   http_listener.cpp     --http: the page and WebSocket connections (HTTP thread)
//   ws_sessions.cpp       a WebSocket connection's Session: one frame per message
//   server.cpp            Server's public methods, auth and listen policy
// Threads: everything here is the event-loop thread's, except `queue`,
// `analysis_queue` and the stats under `stats_mutex` (shared with the render
// and analysis threads) and what render_loop() and analysis_loop() keep on
// their own stacks.
#pragma once

#include <server/job_queue.hpp>
#include <server/server.hpp>

#include "http_listener.hpp"

#include <asio.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace server {

using Socket = asio::generic::stream_protocol::socket;

inline double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// One connection (loop thread only).
struct Session {
  explicit Session(Socket s) : sock(std::move(s)) {}
  uint64_t id = 0;
  Socket sock;                     // unopened for a WebSocket session
  std::shared_ptr<WsLink> ws;      // set: a WebSocket connection (--http); reads and writes go through it
  std::string peer;
  std::optional<protocol::FrameDecoder> decoder;
  std::array<uint8_t, 64 * 1024> rbuf{};
  bool authed = false;
  uint16_t version = protocol::kMinProtocolVersion;  // of its Hello frame, then as negotiated: answers' headers
  bool closed = false;
  bool reading = false;
  bool paused = false;             // back-pressure: reads stopped
  bool close_after_write = false;
  std::string close_reason;
  std::deque<std::vector<uint8_t>> wq;
  size_t wq_bytes = 0;
  bool writing = false;
  PendingJobs pending;             // answered later by the render thread
  const Clock::time_point opened = Clock::now();  // the handshake deadline counts from here
  Clock::time_point last_activity = Clock::now();
  Clock::time_point last_write_progress = Clock::now();
  uint64_t requests = 0;
  SessionScene scene;              // SetAnimationTime / SetObjectTransform of this session
};
using SessionPtr = std::shared_ptr<Session>;

// Per-session accumulated image for refinement (render thread only).
struct RefineState {
  bool valid = false;
  std::string key;                 // camera + parameters + scene state
  int frames = 0;                  // frames accumulated so far
  BackendImage image;              // min-combined image
};

struct HealthConn;  // health.cpp

struct Server::Impl final : WsSink {
  ServerConfig cfg;
  // Before `io`: the HTTP thread's handlers may hold WebSocket links that the
  // loop's queued handlers also hold, so the Beast side is destroyed last.
  std::unique_ptr<HttpListener> http;
  int http_port = -1;
  std::unique_ptr<RenderBackend> backend;
  std::unordered_set<uint32_t> object_ids;

  asio::io_context io;
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  std::optional<asio::ip::tcp::acceptor> tcp_acceptor;
  std::optional<asio::local::stream_protocol::acceptor> unix_acceptor;
  asio::signal_set signals{io};
  asio::steady_timer sweep_timer{io};
  std::unordered_map<uint64_t, SessionPtr> sessions;
  uint64_t next_session = 0;
  uint64_t sessions_total = 0;
  bool shutting_down = false;
  bool finished = false;
  Clock::time_point shutdown_started{};
  std::optional<Clock::time_point> drained_since;  // shutdown: when nothing was left to do
  std::atomic<bool> draining{false};               // shutting_down, readable from any thread
  const Clock::time_point started_at = Clock::now();
  int bound_port = -1;

  JobQueue queue;
  // Clearance analyses: CPU work of seconds to minutes, on their own thread
  // so that renders go on; one at a time, FIFO.
  JobQueue analysis_queue{16};
  std::thread loop_thread, render_thread, analysis_thread;
  bool started = false;
  std::mutex wait_mutex;
  bool joined = false;

  // Stats shared with the render thread.
  std::mutex stats_mutex;
  std::atomic<uint64_t> renderer_cpu_bytes{0}, renderer_gpu_bytes{0};  // the backend's caches after the last render
  uint64_t renders = 0;
  double frame_ms_last = 0, frame_ms_sum = 0, frame_ms_max = 0;
  // Loop-thread-only counters.
  std::unordered_map<std::string, uint64_t> errors_by_code;
  // Stop flags of the clearance jobs not answered yet, by (session, request).
  std::map<std::pair<uint64_t, uint64_t>, std::shared_ptr<std::atomic<bool>>> analysis_stops;
  uint64_t requests_total = 0;

  Impl(ServerConfig c, std::unique_ptr<RenderBackend> b);

  // sessions.cpp
  void send(const SessionPtr& s, std::vector<uint8_t> frame);
  void send_error(const SessionPtr& s, uint64_t request, protocol::ErrorCode code, const std::string& message);
  void do_write(const SessionPtr& s);
  void close_after_flush(const SessionPtr& s, const std::string& reason);  // sends what is queued, then closes
  void close_session(const SessionPtr& s, const std::string& reason);
  void start_read(const SessionPtr& s);
  void process_frames(const SessionPtr& s);
  void on_accept(Socket sock, const std::string& peer, std::shared_ptr<WsLink> ws = nullptr);
  void on_written(const SessionPtr& s, const std::string& error);  // a write finished ("" = sent)
  void handle_hello(const SessionPtr& s, const protocol::Frame& f);
  // Authenticated sessions (from `host` only, if given), handshakes under way.
  size_t authed_sessions(const std::string* host = nullptr) const;
  // Makes room for one more handshake: closes the oldest one (of `host`'s
  // when that address holds max_handshakes_per_peer) if the caps are reached.
  void make_handshake_room(const std::string& host);

  // request_handlers.cpp
  void handle_frame(const SessionPtr& s, protocol::Frame& f);
  bool check_known(const SessionPtr& s, uint64_t rid, const char* field, const std::vector<uint32_t>& ids);
  bool admit(const SessionPtr& s, uint64_t rid, Job job);
  void handle_render(const SessionPtr& s, const protocol::Frame& f);
  void handle_point_query(const SessionPtr& s, const protocol::Frame& f);
  void handle_cancel(const SessionPtr& s, const protocol::Frame& f);
  void handle_clearance(const SessionPtr& s, const protocol::Frame& f);
  protocol::Stats make_stats();
  void on_job_done(uint64_t session, uint64_t request, std::vector<uint8_t> frame, protocol::ErrorCode code,
                   const std::string& message);
  // From the render or analysis thread: hands a finished job's answer to the loop.
  void post_job_done(const Job& job, std::vector<uint8_t> frame, protocol::ErrorCode code, std::string message);

  // render_thread.cpp
  void render_loop(std::promise<void>& ready);
  std::vector<uint8_t> run_render(const Job& job, RefineState& st, Clock::time_point t0);

  // analysis_thread.cpp
  void analysis_loop();
  void on_clearance_progress(uint64_t session, uint64_t request, std::vector<uint8_t> frame);

  // health.cpp. The start-up probe (RenderBackend::probe) runs on the render
  // thread; its outcome is read by the health listener on the loop thread.
  enum class ProbeState : int { Pending, Ok, Failed };
  std::atomic<int> probe_state{int(ProbeState::Pending)};
  std::string probe_message;       // under stats_mutex: why the probe failed
  double probe_ms = 0.0;           // under stats_mutex
  std::optional<asio::ip::tcp::acceptor> health_acceptor;
  int bound_health_port = -1;
  std::unordered_set<std::shared_ptr<HealthConn>> health_conns;
  uint64_t health_checks = 0;
  bool is_ready() const {
    return probe_state.load() == int(ProbeState::Ok) && !draining.load();
  }
  void listen_health();
  void accept_health();
  void serve_health(const std::shared_ptr<HealthConn>& c);
  std::string health_reply(const std::string& head);
  void close_health();
  // render_thread.cpp
  void run_probe();
  // ws_sessions.cpp (WsSink: called on the HTTP thread, posted to the loop)
  void ws_opened(std::shared_ptr<WsLink> link, std::string peer) override;
  void ws_message(std::weak_ptr<Session> session, std::vector<uint8_t> message, bool binary) override;
  void ws_read_failed(std::weak_ptr<Session> session, std::string reason) override;
  void ws_written(std::weak_ptr<Session> session, std::string error) override;
  void on_ws_message(const SessionPtr& s, const std::vector<uint8_t>& message, bool binary);

  // listeners.cpp
  void sweep();
  void begin_shutdown(const std::string& why);
  void finish_shutdown(bool drained);
  void accept_tcp();
  void accept_unix();
  void listen();
};

}  // namespace server
