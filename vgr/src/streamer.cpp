#include <vgr/streamer.hpp>
#include "stopwatch.hpp"

#include <chrono>
#include <unordered_set>

namespace vgr {

ChunkStreamer::ChunkStreamer(const Package& package, unsigned workers, Loader loader)
    : package_(package), loader_(std::move(loader)) {
  if (!loader_) loader_ = [this](uint32_t c) { return package_.load_chunk(c); };
  if (workers == 0) workers = 1;
  for (unsigned i = 0; i < workers; ++i) workers_.emplace_back([this] { worker_main(); });
}

ChunkStreamer::~ChunkStreamer() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    wanted_.clear();
  }
  work_cv_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ChunkStreamer::request(uint32_t chunk, ChunkPriority priority, float distance) {
  std::lock_guard lock(mutex_);
  if (in_flight_.count(chunk) || completed_index_.count(chunk)) return;
  auto it = wanted_.find(chunk);
  if (it != wanted_.end() && !(it->second < Request{priority, distance, 0, chunk})) return;  // already as urgent
  Request r{priority, distance, sequence_++, chunk};
  wanted_[chunk] = r;
  queue_.push(r);  // an older entry for the chunk becomes stale and is skipped
  work_cv_.notify_one();
}

size_t ChunkStreamer::retain_only(const std::vector<uint32_t>& keep, bool include_prefetch) {
  std::unordered_set<uint32_t> k(keep.begin(), keep.end());
  std::lock_guard lock(mutex_);
  size_t cancelled = 0;
  for (auto it = wanted_.begin(); it != wanted_.end();) {
    if (!k.count(it->first) && (include_prefetch || it->second.priority != ChunkPriority::Prefetch)) {
      it = wanted_.erase(it);
      ++cancelled;
    } else {
      ++it;
    }
  }
  return cancelled;
}

size_t ChunkStreamer::cancel_prefetch_except(const std::vector<uint32_t>& keep) {
  std::unordered_set<uint32_t> k(keep.begin(), keep.end());
  std::lock_guard lock(mutex_);
  size_t cancelled = 0;
  for (auto it = wanted_.begin(); it != wanted_.end();) {
    if (it->second.priority == ChunkPriority::Prefetch && !k.count(it->first)) {
      it = wanted_.erase(it);
      ++cancelled;
    } else {
      ++it;
    }
  }
  return cancelled;
}

void ChunkStreamer::worker_main() {
  for (;;) {
    uint32_t chunk = 0;
    ChunkPriority priority = ChunkPriority::Relevant;
    {
      std::unique_lock lock(mutex_);
      for (;;) {
        work_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
        if (stopping_) return;
        Request r = queue_.top();
        queue_.pop();
        auto it = wanted_.find(r.chunk);
        // Stale (superseded by a higher-priority entry) or cancelled.
        if (it == wanted_.end() || it->second.sequence != r.sequence) continue;
        wanted_.erase(it);
        in_flight_[r.chunk] = true;
        chunk = r.chunk;
        priority = r.priority;
        break;
      }
    }
    LoadedChunk out;
    out.index = chunk;
    out.priority = priority;
    auto t0 = Clock::now();
    try {
      out.mesh = loader_(chunk);
    } catch (const std::exception& e) {
      out.error = e.what();
    }
    out.decode_ms = ms_since(t0);
    {
      std::lock_guard lock(mutex_);
      in_flight_.erase(chunk);
      decoded_triangles_ += out.mesh.triangle_count();
      decode_ms_ += out.decode_ms;
      completed_index_[chunk] = true;
      completed_.push_back(std::move(out));
    }
    done_cv_.notify_all();
  }
}

std::vector<LoadedChunk> ChunkStreamer::take_completed() {
  std::lock_guard lock(mutex_);
  std::vector<LoadedChunk> out;
  out.swap(completed_);
  completed_index_.clear();
  return out;
}

bool ChunkStreamer::wait_for_completed(double timeout_ms) {
  std::unique_lock lock(mutex_);
  return done_cv_.wait_for(lock, std::chrono::duration<double, std::milli>(timeout_ms),
                           [&] { return !completed_.empty(); });
}

size_t ChunkStreamer::pending() const {
  std::lock_guard lock(mutex_);
  return wanted_.size() + in_flight_.size();
}

uint64_t ChunkStreamer::decoded_triangles() const {
  std::lock_guard lock(mutex_);
  return decoded_triangles_;
}

double ChunkStreamer::decode_ms_total() const {
  std::lock_guard lock(mutex_);
  return decode_ms_;
}

}  // namespace vgr
