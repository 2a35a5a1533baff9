// server/job_queue.hpp — ssdfd's render queue: the bounded FIFO shared by the
// event-loop thread and the render thread (JobQueue), and each session's
// pending requests with the per-session limit, supersede and cancel rules
// (PendingJobs). The semantics are the ones server.hpp promises; they live
// here, apart from sockets and the backend, so that they can be tested alone
// (tests/server/test_job_queue.cpp).
#pragma once

#include <server/backend.hpp>

#include <protocol/messages.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <vector>

namespace server {

using Clock = std::chrono::steady_clock;

// One request for the render thread (renders, point queries) or the
// analysis thread (clearance analyses; they run beside renders).
struct Job {
  enum class Kind { Render, Point, Clearance } kind = Kind::Render;
  uint64_t session = 0, request = 0;
  protocol::RenderRequest render;
  protocol::PointQuery point;
  protocol::ClearanceRequest clearance;
  std::shared_ptr<std::atomic<bool>> stop;  // Clearance: set by Cancel or a closed session
  SessionScene scene;              // the session's scene state when the request arrived
  Clock::time_point received{};
  Clock::time_point deadline = Clock::time_point::max();
};

// Bounded FIFO of jobs over all sessions; thread-safe (one mutex, one
// condition variable). A session has at most one queued render (PendingJobs
// supersedes through remove()), so FIFO order is also fair between sessions.
class JobQueue {
 public:
  explicit JobQueue(size_t capacity) : capacity_(capacity) {}

  // False (job dropped) when the queue holds `capacity` jobs or is stopped.
  bool push(Job job);
  // Takes a queued job out (supersede, cancel); nullopt if it is not queued
  // (running, done, or never pushed).
  std::optional<Job> remove(uint64_t session, uint64_t request);
  // Drops every queued job of a closed session and tells the render thread to
  // forget the session (pop()'s `dropped`). Returns how many jobs went.
  size_t remove_session(uint64_t session);
  // Takes out the queued jobs whose deadline is at or before `now`.
  std::vector<Job> take_expired(Clock::time_point now);
  // Render thread. Blocks until a job, dropped sessions to forget, or stop.
  // A popped job counts as running until finish_one(). Returns false once
  // stopped and empty (queued jobs are still handed out after stop()).
  bool pop(std::optional<Job>& job, std::vector<uint64_t>& dropped);
  void finish_one();
  // Refuses further pushes and wakes every pop().
  void stop();
  size_t depth();
  bool idle();   // nothing queued and nothing running

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> q_;
  std::vector<uint64_t> dropped_;
  size_t capacity_;
  int running_ = 0;
  bool stopped_ = false;
};

// One session's requests handed to the render thread and not answered yet:
// queued, running, or done with the answer on its way back to the loop.
// Event-loop thread only (no lock); the queue it works on is shared.
class PendingJobs {
 public:
  enum class Admit { Ok, SessionLimit, QueueFull };
  // Queues `job` unless the session already has `max_pending` pending
  // requests or the shared queue refuses it; on refusal nothing changes.
  Admit admit(JobQueue& queue, Job job, int max_pending);

  // Takes this session's queued renders out of `queue` and returns their
  // request ids (the caller answers them Superseded). A render already
  // running is never interrupted and stays pending.
  std::vector<uint64_t> supersede_renders(JobQueue& queue, uint64_t session);

  enum class Cancel {
    NotPending,  // unknown, already answered, or already cancelled: nothing to do
    Removed,     // was queued: taken out, no longer pending (answer Cancelled now)
    WhenDone,    // running: its result is to be replaced by Error Cancelled
  };
  Cancel cancel(JobQueue& queue, uint64_t session, uint64_t request);

  enum class Done {
    NotPending,  // superseded, cancelled while queued, or the session closed
    Answer,      // send the render thread's answer
    Cancelled,   // cancelled while running: answer Error Cancelled instead
  };
  // The render thread's answer to `request` reached the loop.
  Done finish(uint64_t request);
  // `request` left the queue another way (its deadline passed while queued).
  void forget(uint64_t request) { pending_.erase(request); }

  bool contains(uint64_t request) const { return pending_.count(request) != 0; }
  std::optional<Job::Kind> kind_of(uint64_t request) const {
    auto it = pending_.find(request);
    return it == pending_.end() ? std::nullopt : std::optional<Job::Kind>(it->second.kind);
  }
  size_t size() const { return pending_.size(); }
  bool empty() const { return pending_.empty(); }
  void clear() { pending_.clear(); }

 private:
  struct Entry {
    Job::Kind kind;
    bool cancelled = false;
  };
  std::unordered_map<uint64_t, Entry> pending_;
};

}  // namespace server
