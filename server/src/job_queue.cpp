// The render queue and each session's pending requests; see job_queue.hpp.
#include <server/job_queue.hpp>

#include <algorithm>
#include <utility>

namespace server {

bool JobQueue::push(Job job) {
  std::lock_guard lock(m_);
  if (q_.size() >= capacity_ || stopped_) return false;
  q_.push_back(std::move(job));
  cv_.notify_one();
  return true;
}

std::optional<Job> JobQueue::remove(uint64_t session, uint64_t request) {
  std::lock_guard lock(m_);
  for (auto it = q_.begin(); it != q_.end(); ++it)
    if (it->session == session && it->request == request) {
      Job j = std::move(*it);
      q_.erase(it);
      return j;
    }
  return std::nullopt;
}

size_t JobQueue::remove_session(uint64_t session) {
  std::lock_guard lock(m_);
  const size_t before = q_.size();
  q_.erase(std::remove_if(q_.begin(), q_.end(), [&](const Job& j) { return j.session == session; }), q_.end());
  dropped_.push_back(session);
  cv_.notify_one();
  return before - q_.size();
}

std::vector<Job> JobQueue::take_expired(Clock::time_point now) {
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

bool JobQueue::pop(std::optional<Job>& job, std::vector<uint64_t>& dropped) {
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

void JobQueue::finish_one() {
  std::lock_guard lock(m_);
  --running_;
}

void JobQueue::stop() {
  std::lock_guard lock(m_);
  stopped_ = true;
  cv_.notify_all();
}

size_t JobQueue::depth() {
  std::lock_guard lock(m_);
  return q_.size();
}

bool JobQueue::idle() {
  std::lock_guard lock(m_);
  return q_.empty() && running_ == 0;
}

PendingJobs::Admit PendingJobs::admit(JobQueue& queue, Job job, int max_pending) {
  if (int(pending_.size()) >= max_pending) return Admit::SessionLimit;
  const uint64_t request = job.request;
  const Job::Kind kind = job.kind;
  if (!queue.push(std::move(job))) return Admit::QueueFull;
  pending_[request] = Entry{kind, false};
  return Admit::Ok;
}

std::vector<uint64_t> PendingJobs::supersede_renders(JobQueue& queue, uint64_t session) {
  // Only queued renders go: remove() fails for the one running.
  std::vector<uint64_t> out;
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->second.kind == Job::Kind::Render && queue.remove(session, it->first)) {
      out.push_back(it->first);
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
  return out;
}

PendingJobs::Cancel PendingJobs::cancel(JobQueue& queue, uint64_t session, uint64_t request) {
  auto it = pending_.find(request);
  if (it == pending_.end() || it->second.cancelled) return Cancel::NotPending;
  if (queue.remove(session, request)) {
    pending_.erase(it);
    return Cancel::Removed;
  }
  it->second.cancelled = true;
  return Cancel::WhenDone;
}

PendingJobs::Done PendingJobs::finish(uint64_t request) {
  auto it = pending_.find(request);
  if (it == pending_.end()) return Done::NotPending;
  const bool cancelled = it->second.cancelled;
  pending_.erase(it);
  return cancelled ? Done::Cancelled : Done::Answer;
}

}  // namespace server
