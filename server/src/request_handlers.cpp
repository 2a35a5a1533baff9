// ssdfd's request handlers on the event-loop thread: one per request type
// after the handshake, stats, and the answers of jobs coming back from the
// render thread. See server.hpp for the semantics.
#include "server_impl.hpp"

#include <server/log.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>

#include <unistd.h>

namespace server {

using protocol::ErrorCode;
using protocol::MessageType;

namespace {
uint64_t resident_bytes() {
  std::ifstream f("/proc/self/statm");
  uint64_t pages_total = 0, pages_resident = 0;
  if (!(f >> pages_total >> pages_resident)) return 0;
  return pages_resident * uint64_t(sysconf(_SC_PAGESIZE));
}

// A JSON string literal (sources name paths).
std::string json_string(const std::string& v) {
  std::string out = "\"";
  for (const char c : v) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", unsigned(static_cast<unsigned char>(c)));
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}
}  // namespace

void Server::Impl::handle_frame(const SessionPtr& s, protocol::Frame& f) {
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
  if (s->pending.contains(rid)) {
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
    case MessageType::ClearanceRequest: return handle_clearance(s, f);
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

bool Server::Impl::check_known(const SessionPtr& s, uint64_t rid, const char* field, const std::vector<uint32_t>& ids) {
  for (uint32_t id : ids)
    if (!object_ids.count(id)) {
      send_error(s, rid, ErrorCode::UnknownObject,
                 std::string(field) + ": object " + std::to_string(id) + " is not in the scene");
      return false;
    }
  return true;
}

bool Server::Impl::admit(const SessionPtr& s, uint64_t rid, Job job) {
  JobQueue& q = job.kind == Job::Kind::Clearance ? analysis_queue : queue;
  switch (s->pending.admit(q, std::move(job), cfg.max_queued_per_session)) {
    case PendingJobs::Admit::Ok: return true;
    case PendingJobs::Admit::SessionLimit:
      send_error(s, rid, ErrorCode::QueueFull,
                 "session has " + std::to_string(s->pending.size()) + " pending requests (--max-queued " +
                     std::to_string(cfg.max_queued_per_session) + ")");
      return false;
    case PendingJobs::Admit::QueueFull:
      send_error(s, rid, ErrorCode::QueueFull, "server render queue is full");
      return false;
  }
  return false;
}

void Server::Impl::handle_render(const SessionPtr& s, const protocol::Frame& f) {
  const uint64_t rid = f.request_id();
  auto d = protocol::decode_render_request(f, cfg.limits);
  if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
  protocol::RenderRequest& r = d.value();
  if (s->version < 2 && (r.outputs & ~uint32_t(protocol::kOutAll)))
    return send_error(s, rid, ErrorCode::InvalidValue,
                      "render.outputs: the per-pixel truth outputs (bits 8..64) need protocol version 2; this "
                      "session speaks version " + std::to_string(s->version));
  if (r.kernel == "groundtruth" && (r.outputs & protocol::kOutWitness))
    return send_error(s, rid, ErrorCode::InvalidValue,
                      "render.outputs: the witness output is not available for the groundtruth kernel");
  if (!check_known(s, rid, "render.query_set", r.query_set)) return;
  if (!check_known(s, rid, "render.environment_set", r.environment_set)) return;
  // Supersede: a session keeps at most one queued render.
  for (uint64_t old : s->pending.supersede_renders(queue, s->id))
    send_error(s, old, ErrorCode::Superseded, "superseded by render request " + std::to_string(rid));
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

void Server::Impl::handle_point_query(const SessionPtr& s, const protocol::Frame& f) {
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

void Server::Impl::handle_clearance(const SessionPtr& s, const protocol::Frame& f) {
  const uint64_t rid = f.request_id();
  auto d = protocol::decode_clearance_request(f, cfg.limits);
  if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
  if (!check_known(s, rid, "clearance.set_a", d.value().set_a)) return;
  if (!check_known(s, rid, "clearance.set_b", d.value().set_b)) return;
  if (!backend->supports_clearance())
    return send_error(s, rid, ErrorCode::Unsupported, "clearance: not supported by this server's backend");
  Job job;
  job.kind = Job::Kind::Clearance;
  job.session = s->id;
  job.request = rid;
  job.received = Clock::now();
  job.clearance = std::move(d.value());
  job.scene = s->scene;
  job.stop = std::make_shared<std::atomic<bool>>(false);
  auto stop = job.stop;
  if (admit(s, rid, std::move(job))) analysis_stops[{s->id, rid}] = std::move(stop);
}

void Server::Impl::handle_cancel(const SessionPtr& s, const protocol::Frame& f) {
  const uint64_t rid = f.request_id();
  auto d = protocol::decode_cancel(f, cfg.limits);
  if (!d.ok()) return send_error(s, rid, d.error().code, d.error().message);
  const uint64_t target = d.value().target_request_id;
  protocol::CancelResult cr{target, false};
  const bool analysis = s->pending.kind_of(target) == Job::Kind::Clearance;
  switch (s->pending.cancel(analysis ? analysis_queue : queue, s->id, target)) {
    case PendingJobs::Cancel::NotPending: break;
    case PendingJobs::Cancel::Removed:
      cr.cancelled = true;
      analysis_stops.erase({s->id, target});
      send_error(s, target, ErrorCode::Cancelled, "cancelled by request " + std::to_string(rid));
      break;
    case PendingJobs::Cancel::WhenDone:
      // A render's result is replaced by Error Cancelled (on_job_done); a
      // running clearance analysis stops at its next batch and answers with
      // what it found, cancelled = true.
      cr.cancelled = true;
      if (auto it = analysis_stops.find({s->id, target}); it != analysis_stops.end()) it->second->store(true);
      break;
  }
  send(s, protocol::encode(rid, cr));
}

protocol::Stats Server::Impl::make_stats() {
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
  const MemoryReport mem = backend->memory();
  st.budgets = mem.budgets;
  st.memory_limit_bytes = mem.limit_bytes;
  st.memory_limit_source = mem.limit_source;
  size_t write_bytes = 0, paused = 0, pending = 0, handshaking = 0;
  for (auto& [id, s] : sessions) {
    handshaking += s->authed ? 0 : 1;
    write_bytes += s->wq_bytes;
    paused += s->paused ? 1 : 0;
    pending += s->pending.size();
  }
  std::ostringstream j;
  j << "{\"sessions\":" << st.sessions << ",\"handshaking\":" << handshaking
    << ",\"sessions_total\":" << st.sessions_total
    << ",\"queue_depth\":" << st.queue_depth << ",\"pending_requests\":" << pending
    << ",\"renders\":" << st.renders << ",\"requests\":" << requests_total
    << ",\"frame_ms\":{\"last\":" << st.frame_ms_last << ",\"mean\":" << st.frame_ms_mean
    << ",\"max\":" << st.frame_ms_max << "},\"resident_bytes\":" << st.resident_bytes
    << ",\"renderer_cpu_resident_bytes\":" << renderer_cpu_bytes.load()
    << ",\"renderer_gpu_resident_bytes\":" << renderer_gpu_bytes.load()
    << ",\"write_queue_bytes\":" << write_bytes << ",\"paused_sessions\":" << paused
    << ",\"uptime_s\":" << st.uptime_s << ",\"shutting_down\":" << (shutting_down ? "true" : "false")
    << ",\"ready\":" << (is_ready() ? "true" : "false") << ",\"health_checks\":" << health_checks
    << ",\"errors\":{";
  bool first = true;
  for (auto& [code, n] : errors_by_code) {
    j << (first ? "" : ",") << "\"" << code << "\":" << n;
    first = false;
  }
  j << "},\"limits\":{\"max_sessions\":" << cfg.max_sessions << ",\"max_sessions_per_peer\":" << cfg.max_sessions_per_peer
    << ",\"max_handshakes\":" << cfg.max_handshakes << ",\"max_handshakes_per_peer\":" << cfg.max_handshakes_per_peer
    << ",\"handshake_timeout_ms\":" << cfg.handshake_timeout.count() << ",\"max_queued\":" << cfg.max_queued_per_session
    << ",\"max_width\":" << cfg.limits.max_width << ",\"max_height\":" << cfg.limits.max_height
    << ",\"max_samples\":" << cfg.limits.max_samples << ",\"max_frame_bytes\":" << cfg.max_frame_bytes
    << ",\"idle_timeout_ms\":" << cfg.idle_timeout.count() << "}";
  // The budgets and what they hold (docs/architecture.md §13).
  j << ",\"memory\":{\"rss_bytes\":" << st.resident_bytes << ",\"limit_bytes\":" << mem.limit_bytes
    << ",\"limit_source\":" << json_string(mem.limit_source) << ",\"budgets\":{";
  first = true;
  for (const protocol::MemoryBudget& b : mem.budgets) {
    j << (first ? "" : ",") << json_string(b.name) << ":{\"budget_bytes\":" << b.budget_bytes
      << ",\"used_bytes\":" << b.used_bytes << ",\"source\":" << json_string(b.source) << "}";
    first = false;
  }
  j << "}}}";
  st.json = j.str();
  return st;
}

void Server::Impl::post_job_done(const Job& job, std::vector<uint8_t> frame, ErrorCode code, std::string message) {
  asio::post(io, [this, sid = job.session, rid = job.request, frame = std::move(frame), code,
                  message = std::move(message)]() mutable { on_job_done(sid, rid, std::move(frame), code, message); });
}

// Back on the loop thread with a finished job's answer.
void Server::Impl::on_job_done(uint64_t session, uint64_t request, std::vector<uint8_t> frame, ErrorCode code,
                               const std::string& message) {
  analysis_stops.erase({session, request});
  auto sit = sessions.find(session);
  if (sit == sessions.end()) return;  // the client left; nothing to answer
  SessionPtr s = sit->second;
  const bool analysis = s->pending.kind_of(request) == Job::Kind::Clearance;
  switch (s->pending.finish(request)) {
    case PendingJobs::Done::NotPending: return;
    case PendingJobs::Done::Cancelled:
      if (analysis && code == ErrorCode::None) break;  // the partial report, cancelled = true
      return send_error(s, request, ErrorCode::Cancelled, "cancelled while rendering");
    case PendingJobs::Done::Answer: break;
  }
  if (code != ErrorCode::None) return send_error(s, request, code, message);
  send(s, std::move(frame));
}

}  // namespace server
