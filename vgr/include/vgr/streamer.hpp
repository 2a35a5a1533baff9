// vgr/streamer.hpp — out-of-core chunk loading (docs/architecture.md §5 streaming): a
// priority queue of chunk requests served by a pool of worker threads that
// read and Draco-decode chunks; results are collected by the render thread.
//
// Threading: request(), retain_only(), take_completed() and the destructor
// are called from one thread (the render thread); workers only run the
// loader. The destructor cancels what is queued and joins the workers.
#pragma once

#include <vgr/format/package.hpp>

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <queue>
#include <thread>
#include <unordered_map>
#include <vector>

namespace vgr {

enum class ChunkPriority : uint8_t { Prefetch = 0, Relevant = 1, Visible = 2 };

struct LoadedChunk {
  uint32_t index = 0;
  ChunkMesh mesh;
  std::string error;         // non-empty if loading failed (the mesh is empty)
  double decode_ms = 0.0;
  ChunkPriority priority = ChunkPriority::Relevant;  // of the request the worker served
};

class ChunkStreamer {
 public:
  // loader: reads + decodes one chunk (default: Package::load_chunk). Tests
  // inject a slow loader to exercise incomplete frames.
  using Loader = std::function<ChunkMesh(uint32_t)>;
  ChunkStreamer(const Package& package, unsigned workers, Loader loader = {});
  ~ChunkStreamer();
  ChunkStreamer(const ChunkStreamer&) = delete;
  ChunkStreamer& operator=(const ChunkStreamer&) = delete;

  // Queues chunk (or raises the priority of a queued request). A chunk being
  // decoded or already completed-but-not-taken is not queued again.
  void request(uint32_t chunk, ChunkPriority priority, float distance = 0.0f);
  // Cancels queued requests for chunks not in `keep` (they became irrelevant).
  // include_prefetch = false leaves prefetch requests alone (the renderer
  // replaces those with cancel_prefetch_except() once per frame).
  size_t retain_only(const std::vector<uint32_t>& keep, bool include_prefetch = true);
  // Cancels queued prefetch requests for chunks not in `keep` (stale: the
  // predicted camera moved on). Returns how many.
  size_t cancel_prefetch_except(const std::vector<uint32_t>& keep);
  // Decoded chunks since the last call.
  std::vector<LoadedChunk> take_completed();
  // Blocks until something completes or the timeout passes; returns whether
  // anything is waiting in take_completed().
  bool wait_for_completed(double timeout_ms);

  size_t pending() const;      // queued + in flight
  uint64_t decoded_triangles() const;
  double decode_ms_total() const;

 private:
  void worker_main();
  struct Request {
    ChunkPriority priority;
    float distance;
    uint64_t sequence;
    uint32_t chunk;
    bool operator<(const Request& o) const {  // max-heap: high priority, near, old first
      if (priority != o.priority) return priority < o.priority;
      if (distance != o.distance) return distance > o.distance;
      return sequence > o.sequence;
    }
  };

  const Package& package_;
  Loader loader_;
  mutable std::mutex mutex_;
  std::condition_variable work_cv_, done_cv_;
  std::priority_queue<Request> queue_;
  std::unordered_map<uint32_t, Request> wanted_;  // chunk -> live request (queue entries may be stale)
  std::unordered_map<uint32_t, bool> in_flight_;
  std::vector<LoadedChunk> completed_;
  std::unordered_map<uint32_t, bool> completed_index_;  // chunks in completed_ (request() looks them up in O(1))
  uint64_t sequence_ = 0;
  uint64_t decoded_triangles_ = 0;
  double decode_ms_ = 0.0;
  bool stopping_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace vgr
