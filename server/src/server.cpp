// ssdfd core: sessions on one Asio loop thread, jobs on one render thread.
// See server.hpp for the semantics this file implements.
//
// [SECTION] job queue (shared: mutex + condition variable)
// [SECTION] sessions (loop thread only)
// [SECTION] request handlers (loop thread)
// [SECTION] render thread: refinement state, backend calls
// [SECTION] timers, shutdown, listeners
#include <server/server.hpp>

#include <server/log.hpp>

#include <vgr/format/png.hpp>

#include <asio.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <fstream>
#include <future>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include <sys/stat.h>
#include <unistd.h>

namespace server {

using protocol::ErrorCode;
using protocol::MessageType;
using protocol::ProtocolError;
using Clock = std::chrono::steady_clock;
using Socket = asio::generic::stream_protocol::socket;

namespace {
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
uint64_t resident_bytes() {
  std::ifstream f("/proc/self/statm");
  uint64_t pages_total = 0, pages_resident = 0;
  if (!(f >> pages_total >> pages_resident)) return 0;
  return pages_resident * uint64_t(sysconf(_SC_PAGESIZE));
}
}  // namespace

bool constant_time_equal(const std::string& a, const std::string& b) {
  // Every byte of the longer string is visited whatever the contents, so the
  // time leaks at most the lengths.
  const size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (size_t i = 0; i < n; ++i) {
    const unsigned ca = i < a.size() ? uint8_t(a[i]) : 0u;
    const unsigned cb = i < b.size() ? uint8_t(b[i]) : 0u;
    diff |= ca ^ cb;
  }
  volatile unsigned sink = diff;  // keep the loop from being short-circuited
  return sink == 0;
}

void check_listen_policy(const ServerConfig& c) {
  if (c.listen_host.empty()) return;
  bool loopback = false;
  if (c.listen_host == "localhost") {
    loopback = true;
  } else {
    asio::error_code ec;
    asio::ip::address a = asio::ip::make_address(c.listen_host, ec);
    if (ec) throw std::invalid_argument("--listen: \"" + c.listen_host + "\" is not an IP address (or localhost)");
    loopback = a.is_loopback();
  }
  if (!loopback && c.token.empty())
    throw std::invalid_argument("--listen " + c.listen_host +
                                ": refusing a non-loopback listen address without --token-file");
}

// ===========================================================================
// [SECTION] job queue
// ===========================================================================
namespace {

struct Job {
  enum class Kind { Render, Point } kind = Kind::Render;
  uint64_t session = 0, request = 0;
  protocol::RenderRequest render;
  protocol::PointQuery point;
  SessionScene scene;              // the session's scene state when the request arrived
  Clock::time_point received{};
  Clock::time_point deadline = Clock::time_point::max();
};

// Bounded FIFO of jobs. A session has at most one queued render (supersede
// is done by the loop through remove()), so FIFO order is also fair.
class JobQueue {
 public:
  explicit JobQueue(size_t capacity) : capacity_(capacity) {}

  bool push(Job job) {
    std::lock_guard lock(m_);
    if (q_.size() >= capacity_ || stopped_) return false;
    q_.push_back(std::move(job));
    cv_.notify_one();
    return true;
  }
  std::optional<Job> remove(uint64_t session, uint64_t request) {
    std::lock_guard lock(m_);
    for (auto it = q_.begin(); it != q_.end(); ++it)
      if (it->session == session && it->request == request) {
        Job j = std::move(*it);
        q_.erase(it);
        return j;
      }
    return std::nullopt;
  }
  size_t remove_session(uint64_t session) {
    std::lock_guard lock(m_);
    const size_t before = q_.size();
    q_.erase(std::remove_if(q_.begin(), q_.end(), [&](const Job& j) { return j.session == session; }), q_.end());
    dropped_.push_back(session);
    cv_.notify_one();
    return before - q_.size();
  }
  std::vector<Job> take_expired(Clock::time_point now) {
    std::lock_guard lock(m_);
    std::vector<Job> out;
    for (auto it = q_.begin(); it != q_.end();)
      if (it->deadline <= now) {
        out.push_back(std::move(*it));
        it = q_.erase(it);
      } else {
        ++it;
      }
    return out;
  }
  // Render thread. Blocks until a job, dropped sessions to forget, or stop.
  // Returns false once stopped and empty.
  bool pop(std::optional<Job>& job, std::vector<uint64_t>& dropped) {
    std::unique_lock lock(m_);
    cv_.wait(lock, [&] { return !q_.empty() || !dropped_.empty() || stopped_; });
    dropped.swap(dropped_);
    dropped_.clear();
    if (!q_.empty()) {
      job = std::move(q_.front());
      q_.pop_front();
      ++running_;
      return true;
    }
    job.reset();
    return !stopped_ || !dropped.empty();
  }
  void finish_one() {
    std::lock_guard lock(m_);
    --running_;
  }
  void stop() {
    std::lock_guard lock(m_);
    stopped_ = true;
    cv_.notify_all();
  }
  size_t depth() {
    std::lock_guard lock(m_);
    return q_.size();
  }
  bool idle() {
    std::lock_guard lock(m_);
    return q_.empty() && running_ == 0;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> q_;
  std::vector<uint64_t> dropped_;
  size_t capacity_;
  int running_ = 0;
  bool stopped_ = false;
};

// Per-session accumulated image for refinement (render thread only).
struct RefineState {
  bool valid = false;
  std::string key;                 // camera + parameters + scene state
  int frames = 0;                  // frames accumulated so far
  BackendImage image;              // min-combined image
};

// Canonical bytes of everything that makes two renders "the same view"
// (docs/architecture.md §4 refinement): camera, kernel parameters, A-buffer mode, guard
// band, scene state (time and every transform the session set).
// Not: refine/progressive/deadline/outputs/frames.
std::string refine_key(const protocol::RenderRequest& r, const SessionScene& scene) {
  std::string k;
  auto put = [&](const void* p, size_t n) { k.append(static_cast<const char*>(p), n); };
  put(&r.camera, sizeof r.camera);  // plain floats/ints, no padding (3*12 + 12 + 8 bytes)
  k += r.kernel;
  k += '\0';
  put(&r.samples, sizeof r.samples);
  put(&r.radius_m, sizeof r.radius_m);
  const uint64_t nq = r.query_set.size(), ne = r.environment_set.size();
  put(&nq, 8);
  put(r.query_set.data(), nq * 4);
  put(&ne, 8);
  put(r.environment_set.data(), ne * 4);
  k += r.abuffer;
  k += '\0';
  put(&r.guard_px, sizeof r.guard_px);
  put(&r.threshold_m, sizeof r.threshold_m);
  put(&r.directed_cone, sizeof r.directed_cone);
  put(&r.cone_half_angle_deg, sizeof r.cone_half_angle_deg);
  put(&r.subpixel, sizeof r.subpixel);
  put(&scene.time_s, sizeof scene.time_s);
  for (const auto& [id, m] : scene.transforms) {
    put(&id, sizeof id);
    put(m.data(), sizeof(float) * 16);
  }
  return k;
}
static_assert(sizeof(protocol::CameraMsg) == 3 * 12 + 12 + 8, "CameraMsg must have no padding for refine_key");

bool is_sampling_kernel(const std::string& k) { return k == "random" || k == "halton" || k == "directed"; }

}  // namespace

// ===========================================================================
// [SECTION] sessions
// ===========================================================================
struct Session {
  explicit Session(Socket s) : sock(std::move(s)) {}
  uint64_t id = 0;
  Socket sock;
  std::string peer;
  std::optional<protocol::FrameDecoder> decoder;
  std::array<uint8_t, 64 * 1024> rbuf{};
  bool authed = false;
  bool closed = false;
  bool reading = false;
  bool paused = false;             // back-pressure: reads stopped
  bool close_after_write = false;
  std::string close_reason;
  std::deque<std::vector<uint8_t>> wq;
  size_t wq_bytes = 0;
  bool writing = false;
  struct Pending {
    Job::Kind kind;
    bool cancelled = false;
  };
  std::unordered_map<uint64_t, Pending> pending;  // answered later by the render thread
  Clock::time_point last_activity = Clock::now();
  Clock::time_point last_write_progress = Clock::now();
  uint64_t requests = 0;
  SessionScene scene;              // SetAnimationTime / SetObjectTransform of this session
};
using SessionPtr = std::shared_ptr<Session>;

struct Server::Impl {
  ServerConfig cfg;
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
  const Clock::time_point started_at = Clock::now();
  int bound_port = -1;

  JobQueue queue;
  std::thread loop_thread, render_thread;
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
  uint64_t requests_total = 0;

  Impl(ServerConfig c, std::unique_ptr<RenderBackend> b)
      : cfg(std::move(c)), backend(std::move(b)), queue(size_t(std::max(1, cfg.max_queue_total))) {
    for (const auto& o : backend->scene_info().objects) object_ids.insert(o.id);
  }

  // ---- writing ---------------------------------------------------------------
  void send(const SessionPtr& s, std::vector<uint8_t> frame) {
    if (s->closed) return;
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

  void send_error(const SessionPtr& s, uint64_t request, ErrorCode code, const std::string& message) {
    ++errors_by_code[protocol::to_string(code)];
    log_event(LogLevel::Info, "request_error",
              {{"session", s->id}, {"request", request}, {"code", protocol::to_string(code)}, {"message", message}});
    send(s, protocol::encode(request, ProtocolError{code, message}));
  }

  void do_write(const SessionPtr& s) {
    s->writing = true;
    asio::async_write(s->sock, asio::buffer(s->wq.front()), [this, s](const asio::error_code& ec, size_t) {
      s->writing = false;
      if (s->closed) return;
      if (ec) {
        close_session(s, "write: " + ec.message());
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
    });
  }

  // Sends what is queued, then closes (framing errors, bad token, refusals).
  void close_after_flush(const SessionPtr& s, const std::string& reason) {
    if (s->closed) return;
    if (s->wq.empty() && !s->writing) {
      close_session(s, reason);
      return;
    }
    s->close_after_write = true;
    s->close_reason = reason;
  }

  void close_session(const SessionPtr& s, const std::string& reason) {
    if (s->closed) return;
    s->closed = true;
    asio::error_code ignored;
    s->sock.shutdown(asio::socket_base::shutdown_both, ignored);
    s->sock.close(ignored);
    size_t dropped = 0;
    if (s->id != 0) {
      dropped = queue.remove_session(s->id);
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
  void start_read(const SessionPtr& s) {
    if (s->closed || s->reading || s->paused || s->close_after_write) return;
    s->reading = true;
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
  void process_frames(const SessionPtr& s) {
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

  void on_accept(Socket sock, const std::string& peer) {
    auto s = std::make_shared<Session>(std::move(sock));
    s->peer = peer;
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
    if (int(sessions.size()) >= cfg.max_sessions) {
      send_error(s, 0, ErrorCode::TooManySessions,
                 "session limit reached (" + std::to_string(cfg.max_sessions) + ", --max-sessions)");
      close_after_flush(s, "too many sessions");
      return;
    }
    s->id = ++next_session;
    ++sessions_total;
    sessions[s->id] = s;
    log_event(LogLevel::Info, "session_open", {{"session", s->id}, {"peer", peer}});
    start_read(s);
  }

  // ===========================================================================
  // [SECTION] request handlers
  // ===========================================================================
  void handle_frame(const SessionPtr& s, protocol::Frame& f) {
    const uint64_t rid = f.request_id();
    ++s->requests;
    ++requests_total;
    if (!protocol::is_request(f.type())) {
      send_error(s, rid, ErrorCode::UnknownMessage,
                 std::string("a ") + protocol::to_string(f.type()) + " frame is not a request");
      return;
    }
    if (f.type() == MessageType::Hello) {
      handle_hello(s, f);
      return;
    }
    if (!s->authed) {
      send_error(s, rid, ErrorCode::Unauthenticated,
                 std::string(protocol::to_string(f.type())) + " before a successful hello");
      return;
    }
    if (shutting_down) {
      send_error(s, rid, ErrorCode::ShuttingDown, "server is shutting down; no new requests");
      return;
    }
    if (s->pending.count(rid)) {
      send_error(s, rid, ErrorCode::DuplicateRequestId,
                 "request id " + std::to_string(rid) + " is still pending on this session");
      return;
    }
    switch (f.type()) {
      case MessageType::SceneInfoRequest: {
        auto d = protocol::decode_scene_info_request(f, cfg.limits);
        if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
        send(s, protocol::encode(rid, backend->scene_info()));
        return;
      }
      case MessageType::StatsRequest: {
        auto d = protocol::decode_stats_request(f, cfg.limits);
        if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
        send(s, protocol::encode(rid, make_stats()));
        return;
      }
      case MessageType::RenderRequest: return handle_render(s, f);
      case MessageType::PointQuery: return handle_point_query(s, f);
      case MessageType::Cancel: return handle_cancel(s, f);
      case MessageType::SetObjectTransform: {
        auto d = protocol::decode_set_object_transform(f, cfg.limits);
        if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
        const protocol::SetObjectTransform& t = d.value();
        if (!object_ids.count(t.object_id))
          return send_error(s, rid, ErrorCode::UnknownObject,
                            "set_object_transform: object " + std::to_string(t.object_id) + " is not in the scene");
        // Applies to this session's later requests; queued ones keep the
        // state they were sent in (requests are answered in arrival state).
        if (t.reset)
          s->scene.transforms.erase(t.object_id);
        else
          s->scene.transforms[t.object_id] = t.matrix;
        log_event(LogLevel::Info, "set_object_transform",
                  {{"session", s->id}, {"object", t.object_id}, {"reset", t.reset ? "true" : "false"}});
        send(s, protocol::encode(rid, protocol::Ack{}));
        return;
      }
      case MessageType::SetAnimationTime: {
        auto d = protocol::decode_set_animation_time(f, cfg.limits);
        if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
        s->scene.time_s = d.value().time_s;
        send(s, protocol::encode(rid, protocol::Ack{}));
        return;
      }
      default:
        return send_error(s, rid, ErrorCode::UnknownMessage,
                          std::string("unhandled request ") + protocol::to_string(f.type()));
    }
  }

  void handle_hello(const SessionPtr& s, const protocol::Frame& f) {
    const uint64_t rid = f.request_id();
    if (s->authed) return send_error(s, rid, ErrorCode::InvalidValue, "hello: session is already authenticated");
    auto d = protocol::decode_hello(f, cfg.limits);
    if (!d.ok()) {
      send_error(s, rid, d.error().code, d.error().message);
      close_after_flush(s, "bad hello");
      return;
    }
    const protocol::Hello& h = d.value();
    if (protocol::kProtocolVersion < h.min_version || protocol::kProtocolVersion > h.max_version) {
      send_error(s, rid, ErrorCode::VersionMismatch,
                 "protocol version mismatch: client speaks [" + std::to_string(h.min_version) + ", " +
                     std::to_string(h.max_version) + "], server speaks " +
                     std::to_string(protocol::kProtocolVersion));
      close_after_flush(s, "version mismatch");
      return;
    }
    if (!cfg.token.empty() && !constant_time_equal(h.token, cfg.token)) {
      send_error(s, rid, ErrorCode::BadToken, "hello: wrong token");
      close_after_flush(s, "bad token");
      return;
    }
    s->authed = true;
    protocol::Welcome w;
    w.version = protocol::kProtocolVersion;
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

  bool check_known(const SessionPtr& s, uint64_t rid, const char* field, const std::vector<uint32_t>& ids) {
    for (uint32_t id : ids)
      if (!object_ids.count(id)) {
        send_error(s, rid, ErrorCode::UnknownObject,
                   std::string(field) + ": object " + std::to_string(id) + " is not in the scene");
        return false;
      }
    return true;
  }

  bool admit(const SessionPtr& s, uint64_t rid, Job job) {
    if (int(s->pending.size()) >= cfg.max_queued_per_session) {
      send_error(s, rid, ErrorCode::QueueFull,
                 "session has " + std::to_string(s->pending.size()) + " pending requests (--max-queued " +
                     std::to_string(cfg.max_queued_per_session) + ")");
      return false;
    }
    const Job::Kind kind = job.kind;
    if (!queue.push(std::move(job))) {
      send_error(s, rid, ErrorCode::QueueFull, "server render queue is full");
      return false;
    }
    s->pending[rid] = Session::Pending{kind, false};
    return true;
  }

  void handle_render(const SessionPtr& s, const protocol::Frame& f) {
    const uint64_t rid = f.request_id();
    auto d = protocol::decode_render_request(f, cfg.limits);
    if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
    protocol::RenderRequest& r = d.value();
    if (!check_known(s, rid, "render.query_set", r.query_set)) return;
    if (!check_known(s, rid, "render.environment_set", r.environment_set)) return;
    // Supersede: a session keeps at most one queued render.
    for (auto it = s->pending.begin(); it != s->pending.end();) {
      if (it->second.kind == Job::Kind::Render && queue.remove(s->id, it->first)) {
        const uint64_t old = it->first;
        it = s->pending.erase(it);
        send_error(s, old, ErrorCode::Superseded, "superseded by render request " + std::to_string(rid));
      } else {
        ++it;
      }
    }
    Job job;
    job.kind = Job::Kind::Render;
    job.session = s->id;
    job.request = rid;
    job.received = Clock::now();
    if (r.deadline_ms > 0) job.deadline = job.received + std::chrono::milliseconds(r.deadline_ms);
    job.render = std::move(r);
    job.scene = s->scene;
    admit(s, rid, std::move(job));
  }

  void handle_point_query(const SessionPtr& s, const protocol::Frame& f) {
    const uint64_t rid = f.request_id();
    auto d = protocol::decode_point_query(f, cfg.limits);
    if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
    if (!check_known(s, rid, "point_query.environment_set", d.value().environment_set)) return;
    if (d.value().exclude_object != 0 && !object_ids.count(d.value().exclude_object))
      return send_error(s, rid, ErrorCode::UnknownObject,
                        "point_query.exclude_object: object " + std::to_string(d.value().exclude_object) +
                            " is not in the scene");
    if (!backend->supports_point_query())
      return send_error(s, rid, ErrorCode::Unsupported,
                        "point_query: needs the Embree ground truth (ssdf/reference/groundtruth.hpp), not in this build");
    Job job;
    job.kind = Job::Kind::Point;
    job.session = s->id;
    job.request = rid;
    job.received = Clock::now();
    job.point = std::move(d.value());
    job.scene = s->scene;
    admit(s, rid, std::move(job));
  }

  void handle_cancel(const SessionPtr& s, const protocol::Frame& f) {
    const uint64_t rid = f.request_id();
    auto d = protocol::decode_cancel(f, cfg.limits);
    if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
    const uint64_t target = d.value().target_request_id;
    auto it = s->pending.find(target);
    protocol::CancelResult cr{target, false};
    if (it != s->pending.end() && !it->second.cancelled) {
      cr.cancelled = true;
      if (queue.remove(s->id, target)) {
        s->pending.erase(it);
        send_error(s, target, ErrorCode::Cancelled, "cancelled by request " + std::to_string(rid));
      } else {
        // Running: its result is replaced by Error Cancelled when it completes.
        it->second.cancelled = true;
      }
    }
    send(s, protocol::encode(rid, cr));
  }

  protocol::Stats make_stats() {
    protocol::Stats st;
    st.sessions = int(sessions.size());
    st.sessions_total = sessions_total;
    st.queue_depth = int(queue.depth());
    {
      std::lock_guard lock(stats_mutex);
      st.renders = renders;
      st.frame_ms_last = frame_ms_last;
      st.frame_ms_mean = renders ? frame_ms_sum / double(renders) : 0.0;
      st.frame_ms_max = frame_ms_max;
    }
    st.resident_bytes = resident_bytes();
    st.uptime_s = std::chrono::duration<double>(Clock::now() - started_at).count();
    size_t write_bytes = 0, paused = 0, pending = 0;
    for (auto& [id, s] : sessions) {
      write_bytes += s->wq_bytes;
      paused += s->paused ? 1 : 0;
      pending += s->pending.size();
    }
    std::ostringstream j;
    j << "{\"sessions\":" << st.sessions << ",\"sessions_total\":" << st.sessions_total
      << ",\"queue_depth\":" << st.queue_depth << ",\"pending_requests\":" << pending
      << ",\"renders\":" << st.renders << ",\"requests\":" << requests_total
      << ",\"frame_ms\":{\"last\":" << st.frame_ms_last << ",\"mean\":" << st.frame_ms_mean
      << ",\"max\":" << st.frame_ms_max << "},\"resident_bytes\":" << st.resident_bytes
      << ",\"renderer_cpu_resident_bytes\":" << renderer_cpu_bytes.load()
      << ",\"renderer_gpu_resident_bytes\":" << renderer_gpu_bytes.load()
      << ",\"write_queue_bytes\":" << write_bytes << ",\"paused_sessions\":" << paused
      << ",\"uptime_s\":" << st.uptime_s << ",\"shutting_down\":" << (shutting_down ? "true" : "false")
      << ",\"errors\":{";
    bool first = true;
    for (auto& [code, n] : errors_by_code) {
      j << (first ? "" : ",") << "\"" << code << "\":" << n;
      first = false;
    }
    j << "},\"limits\":{\"max_sessions\":" << cfg.max_sessions << ",\"max_queued\":" << cfg.max_queued_per_session
      << ",\"max_width\":" << cfg.limits.max_width << ",\"max_height\":" << cfg.limits.max_height
      << ",\"max_samples\":" << cfg.limits.max_samples << ",\"max_frame_bytes\":" << cfg.max_frame_bytes
      << ",\"idle_timeout_ms\":" << cfg.idle_timeout.count() << "}}";
    st.json = j.str();
    return st;
  }

  // Back on the loop thread with a finished job's answer.
  void on_job_done(uint64_t session, uint64_t request, std::vector<uint8_t> frame, ErrorCode code,
                   const std::string& message) {
    auto sit = sessions.find(session);
    if (sit == sessions.end()) return;  // the client left; nothing to answer
    SessionPtr s = sit->second;
    auto pit = s->pending.find(request);
    if (pit == s->pending.end()) return;
    const bool cancelled = pit->second.cancelled;
    s->pending.erase(pit);
    if (cancelled) return send_error(s, request, ErrorCode::Cancelled, "cancelled while rendering");
    if (code != ErrorCode::None) return send_error(s, request, code, message);
    send(s, std::move(frame));
  }

  // ===========================================================================
  // [SECTION] render thread
  // ===========================================================================
  void render_loop(std::promise<void>& ready) {
    try {
      backend->start();
      ready.set_value();
    } catch (...) {
      ready.set_exception(std::current_exception());
      return;
    }
    std::unordered_map<uint64_t, RefineState> refine;
    std::optional<Job> job;
    std::vector<uint64_t> dropped;
    while (queue.pop(job, dropped)) {
      for (uint64_t sid : dropped) refine.erase(sid);
      dropped.clear();
      if (!job) continue;
      std::vector<uint8_t> frame;
      ErrorCode code = ErrorCode::None;
      std::string message;
      const auto t0 = Clock::now();
      if (t0 > job->deadline) {
        code = ErrorCode::DeadlineExceeded;
        message = "render could not start within its deadline of " + std::to_string(job->render.deadline_ms) +
                  " ms (waited " + std::to_string(int(ms_between(job->received, t0))) + " ms)";
      } else {
        try {
          if (job->kind == Job::Kind::Render) {
            frame = run_render(*job, refine[job->session], t0);
          } else {
            frame = protocol::encode(job->request, backend->point_query(job->point, job->scene));
          }
        } catch (const BackendError& e) {
          code = e.code;
          message = e.message;
        } catch (const std::exception& e) {
          code = ErrorCode::Internal;
          message = std::string("renderer: ") + e.what();
        }
      }
      queue.finish_one();
      asio::post(io, [this, sid = job->session, rid = job->request, frame = std::move(frame), code,
                      message = std::move(message)]() mutable {
        on_job_done(sid, rid, std::move(frame), code, message);
      });
    }
    try {
      backend->stop();
    } catch (const std::exception& e) {
      log_event(LogLevel::Error, "backend_stop_failed", {{"what", e.what()}});
    }
  }

  std::vector<uint8_t> run_render(const Job& job, RefineState& st, Clock::time_point t0) {
    const protocol::RenderRequest& r = job.render;
    const std::string key = refine_key(r, job.scene);
    const bool refined = r.refine && st.valid && st.key == key;
    const uint32_t seed = refined ? uint32_t(st.frames) : 0u;
    // What is left of the deadline bounds the renderer's wait for chunks
    // (docs/architecture.md §5 completeness: at the bound the frame is drawn with what is
    // resident and flagged incomplete, never silently).
    double wait_ms = 0.0;
    if (job.deadline != Clock::time_point::max()) wait_ms = std::max(1.0, ms_between(t0, job.deadline));
    BackendImage img = backend->render(r, job.scene, seed, wait_ms);
    renderer_cpu_bytes = img.cpu_resident_bytes;
    renderer_gpu_bytes = img.gpu_resident_bytes;
    const size_t n = size_t(r.camera.width) * size_t(r.camera.height);
    if (img.width != r.camera.width || img.height != r.camera.height || img.distance.size() != n ||
        img.nearest_id.size() != n || img.color_height < img.height ||
        img.color_rgba.size() != size_t(img.width) * size_t(img.color_height) * 4)
      throw std::runtime_error("backend returned an image of the wrong size");
    if (refined) {
      // Min-combine (docs/architecture.md §4). The colour map is a pointwise function of
      // the distance, so taking the colour of the frame that won each pixel
      // is exactly the colour of the combined distance.
      BackendImage& acc = st.image;
      for (size_t i = 0; i < n; ++i) {
        const float d = img.distance[i];
        if (d < acc.distance[i]) {  // NaN never wins: no-surface pixels stay NaN in both
          acc.distance[i] = d;
          acc.nearest_id[i] = img.nearest_id[i];
          std::memcpy(&acc.color_rgba[4 * i], &img.color_rgba[4 * i], 4);
        }
      }
      acc.stats_json = std::move(img.stats_json);
      acc.complete = acc.complete && img.complete;
      st.frames += r.frames;
    } else {
      st.valid = true;
      st.key = key;
      st.frames = r.frames;
      st.image = std::move(img);
    }
    const BackendImage& a = st.image;
    protocol::RenderResult out;
    out.width = a.width;
    out.height = a.height;
    out.color_height = a.color_height;
    out.complete = a.complete;
    out.refined = refined;
    out.frames_accumulated = st.frames;
    out.accumulated_samples = is_sampling_kernel(r.kernel) ? uint64_t(r.samples) * uint64_t(st.frames) : 0;
    out.outputs = r.outputs;
    if (r.outputs & protocol::kOutDistance) out.distance = a.distance;
    if (r.outputs & protocol::kOutNearestId) out.nearest_id = a.nearest_id;
    if (r.outputs & protocol::kOutColor) out.color_png = vgr::encode_png(a.color_rgba, a.width, a.color_height);
    out.stats_json = a.stats_json;
    const auto t1 = Clock::now();
    out.queue_ms = ms_between(job.received, t0);
    out.render_ms = ms_between(t0, t1);
    {
      std::lock_guard lock(stats_mutex);
      ++renders;
      frame_ms_last = out.render_ms;
      frame_ms_sum += out.render_ms;
      frame_ms_max = std::max(frame_ms_max, out.render_ms);
    }
    log_event(LogLevel::Info, "render",
              {{"session", job.session}, {"request", job.request}, {"kernel", r.kernel},
               {"size", std::to_string(r.camera.width) + "x" + std::to_string(r.camera.height)},
               {"refined", refined ? "true" : "false"}, {"frames", st.frames},
               {"queue_ms", std::to_string(out.queue_ms)}, {"render_ms", std::to_string(out.render_ms)}});
    return protocol::encode(job.request, out);
  }

  // ===========================================================================
  // [SECTION] timers, shutdown, listeners
  // ===========================================================================
  void sweep() {
    const auto now = Clock::now();
    for (Job& j : queue.take_expired(now)) {
      auto sit = sessions.find(j.session);
      if (sit == sessions.end()) continue;
      SessionPtr s = sit->second;
      s->pending.erase(j.request);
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
    if (shutting_down) {
      bool drained = queue.idle();
      for (auto& [id, s] : sessions) drained = drained && s->pending.empty() && s->wq.empty();
      if (drained || now - shutdown_started > cfg.drain_timeout) {
        finish_shutdown(drained);
        return;
      }
    }
    sweep_timer.expires_after(std::chrono::milliseconds(10));
    sweep_timer.async_wait([this](const asio::error_code& ec) {
      if (!ec) sweep();
    });
  }

  void begin_shutdown(const std::string& why) {
    if (shutting_down) return;
    shutting_down = true;
    shutdown_started = Clock::now();
    log_event(LogLevel::Info, "shutdown_begin",
              {{"reason", why}, {"sessions", sessions.size()}, {"queue_depth", queue.depth()}});
    asio::error_code ignored;
    if (tcp_acceptor) tcp_acceptor->close(ignored);
    if (unix_acceptor) unix_acceptor->close(ignored);
  }

  void finish_shutdown(bool drained) {
    if (finished) return;
    finished = true;
    std::vector<SessionPtr> all;
    for (auto& [id, s] : sessions) all.push_back(s);
    for (auto& s : all) close_session(s, "server shutdown");
    queue.stop();
    asio::error_code ignored;
    signals.cancel(ignored);
    sweep_timer.cancel();
    if (!cfg.unix_path.empty()) ::unlink(cfg.unix_path.c_str());
    log_event(LogLevel::Info, "shutdown_done", {{"drained", drained ? "true" : "false"}});
    work.reset();
  }

  void accept_tcp() {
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

  void accept_unix() {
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

  void listen() {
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
    if (!tcp_acceptor && !unix_acceptor) throw std::runtime_error("no listener configured");
  }
};

Server::Server(ServerConfig config, std::unique_ptr<RenderBackend> backend)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(backend))) {}

Server::~Server() {
  if (impl_->started) {
    request_shutdown();
    wait();
  }
}

void Server::start() {
  Impl& m = *impl_;
  if (m.started) throw std::logic_error("Server::start called twice");
  check_listen_policy(m.cfg);
  std::promise<void> ready;
  std::future<void> ready_f = ready.get_future();
  m.render_thread = std::thread([&m, &ready] { m.render_loop(ready); });
  try {
    ready_f.get();  // backend start failure is rethrown here
  } catch (...) {
    m.render_thread.join();
    throw;
  }
  try {
    m.listen();
  } catch (...) {
    m.queue.stop();
    m.render_thread.join();
    throw;
  }
  m.work.emplace(asio::make_work_guard(m.io));
  if (m.cfg.handle_signals) {
    m.signals.add(SIGINT);
    m.signals.add(SIGTERM);
    m.signals.async_wait([&m](const asio::error_code& ec, int sig) {
      if (!ec) m.begin_shutdown(sig == SIGTERM ? "SIGTERM" : "SIGINT");
    });
  }
  m.sweep();
  m.started = true;
  log_event(LogLevel::Info, "listening",
            {{"tcp", m.bound_port >= 0 ? m.cfg.listen_host + ":" + std::to_string(m.bound_port) : std::string("-")},
             {"unix", m.cfg.unix_path.empty() ? std::string("-") : m.cfg.unix_path},
             {"backend", m.backend->describe()},
             {"token", m.cfg.token.empty() ? "off" : "on"}});
  m.loop_thread = std::thread([&m] { m.io.run(); });
}

int Server::port() const { return impl_->bound_port; }

std::string Server::tcp_endpoint() const {
  return impl_->bound_port < 0 ? std::string() : impl_->cfg.listen_host + ":" + std::to_string(impl_->bound_port);
}

void Server::request_shutdown() {
  if (!impl_->started) return;
  asio::post(impl_->io, [m = impl_.get()] { m->begin_shutdown("requested"); });
}

void Server::wait() {
  std::lock_guard lock(impl_->wait_mutex);
  if (!impl_->started || impl_->joined) return;
  impl_->loop_thread.join();
  impl_->queue.stop();
  impl_->render_thread.join();
  impl_->joined = true;
}

}  // namespace server
