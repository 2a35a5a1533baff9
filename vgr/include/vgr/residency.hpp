// vgr/residency.hpp — LRU residency under a byte budget (docs/architecture.md §5
// streaming): used for the CPU cache of decoded chunks and for the GPU set.
// Pure bookkeeping, no GL; not thread-safe (the render thread owns it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <list>
#include <unordered_map>
#include <vector>

namespace vgr {

class LruBudget {
 public:
  explicit LruBudget(uint64_t budget_bytes) : budget_(budget_bytes) {}

  uint64_t budget() const { return budget_; }
  uint64_t used() const { return used_; }
  size_t size() const { return entries_.size(); }
  bool contains(uint32_t key) const { return index_.count(key) != 0; }

  // Marks key used in `frame` (moves it to the most-recent end).
  void touch(uint32_t key, uint64_t frame);

  // Whether `bytes` more fit after evicting entries not used in `frame`.
  bool can_fit(uint64_t bytes, uint64_t frame) const;

  // Inserts (or re-sizes) key, then evicts least-recently-used entries that
  // were not used in `frame` until used() <= budget. Returns the evicted keys
  // (the caller frees their memory). If even that is not enough (everything
  // left is in use this frame), the entry is not inserted and `inserted` is
  // false: the budget is never exceeded.
  std::vector<uint32_t> insert(uint32_t key, uint64_t bytes, uint64_t frame, bool* inserted = nullptr);
  // The same for a low-priority entry (a prefetch): it may only evict
  // entries last used before `protect_from` (so nothing used in the frames
  // since — visible or relevant chunks — ever makes room for it). The entry
  // is marked used in `frame`.
  std::vector<uint32_t> insert_unprotected(uint32_t key, uint64_t bytes, uint64_t frame, uint64_t protect_from,
                                           bool* inserted = nullptr);
  // Bytes an insert_unprotected(..., protect_from) could use: free budget
  // plus entries last used before protect_from.
  uint64_t available(uint64_t protect_from) const;

  // Removes key if present; returns its size (0 if absent).
  uint64_t erase(uint32_t key);

 private:
  struct Entry {
    uint32_t key;
    uint64_t bytes;
    uint64_t frame;
  };
  // The two inserts differ only in which entries they may evict:
  // evictable(entry frame) says so.
  template <class Evictable>
  std::vector<uint32_t> insert_evicting(uint32_t key, uint64_t bytes, uint64_t frame, bool* inserted,
                                        Evictable evictable);
  template <class Evictable>
  uint64_t evictable_bytes(Evictable evictable) const;
  uint64_t budget_;
  uint64_t used_ = 0;
  std::list<Entry> entries_;  // front = least recently used
  std::unordered_map<uint32_t, std::list<Entry>::iterator> index_;
};

}  // namespace vgr
