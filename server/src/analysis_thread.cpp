// ssdfd's analysis thread: pops clearance jobs, runs them on the backend
// beside the render thread, posts progress frames and the answer back to the
// loop. See server.hpp for the semantics.
#include "server_impl.hpp"

#include <server/log.hpp>

namespace server {

using protocol::ErrorCode;

void Server::Impl::analysis_loop() {
  std::optional<Job> job;
  std::vector<uint64_t> dropped;
  while (analysis_queue.pop(job, dropped)) {
    dropped.clear();
    if (!job) continue;
    std::vector<uint8_t> frame;
    ErrorCode code = ErrorCode::None;
    std::string message;
    const auto t0 = Clock::now();
    try {
      const std::shared_ptr<std::atomic<bool>> stop = job->stop;
      const uint64_t sid = job->session, rid = job->request;
      auto progress = [&](const protocol::ClearanceProgress& p) {
        if (stop && stop->load()) return false;
        asio::post(io, [this, sid, rid, f = protocol::encode(rid, p)]() mutable {
          on_clearance_progress(sid, rid, std::move(f));
        });
        return true;
      };
      protocol::ClearanceResult r = backend->clearance(job->clearance, job->scene, progress);
      log_event(LogLevel::Info, "clearance",
                {{"session", sid}, {"request", rid}, {"threshold_m", std::to_string(job->clearance.threshold_m)},
                 {"pairs", r.pairs.size()}, {"complete", r.complete ? "true" : "false"},
                 {"cancelled", r.cancelled ? "true" : "false"}, {"ms", std::to_string(ms_between(t0, Clock::now()))}});
      frame = protocol::encode(rid, r);
    } catch (const BackendError& e) {
      code = e.code;
      message = e.message;
    } catch (const std::exception& e) {
      code = ErrorCode::Internal;
      message = std::string("clearance: ") + e.what();
    }
    analysis_queue.finish_one();
    post_job_done(*job, std::move(frame), code, std::move(message));
  }
}

// A progress frame reaches the loop: sent only while the request is still
// pending (not cancelled, the session still open). Progress frames count
// against the session's write queue like any answer.
void Server::Impl::on_clearance_progress(uint64_t session, uint64_t request, std::vector<uint8_t> frame) {
  auto sit = sessions.find(session);
  if (sit == sessions.end() || !sit->second->pending.contains(request)) return;
  auto stop = analysis_stops.find({session, request});
  if (stop != analysis_stops.end() && stop->second->load()) return;
  send(sit->second, std::move(frame));
}

}  // namespace server
