#include <vgr/residency.hpp>

#include <algorithm>

namespace vgr {

void LruBudget::touch(uint32_t key, uint64_t frame) {
  auto it = index_.find(key);
  if (it == index_.end()) return;
  it->second->frame = frame;
  entries_.splice(entries_.end(), entries_, it->second);
}

bool LruBudget::can_fit(uint64_t bytes, uint64_t frame) const {
  uint64_t evictable = 0;
  for (const Entry& e : entries_)
    if (e.frame != frame) evictable += e.bytes;
  return used_ - evictable + bytes <= budget_;
}

std::vector<uint32_t> LruBudget::insert(uint32_t key, uint64_t bytes, uint64_t frame, bool* inserted) {
  std::vector<uint32_t> evicted;
  erase(key);
  if (!can_fit(bytes, frame)) {
    if (inserted) *inserted = false;
    return evicted;
  }
  for (auto it = entries_.begin(); it != entries_.end() && used_ + bytes > budget_;) {
    if (it->frame == frame) {
      ++it;
      continue;
    }
    used_ -= it->bytes;
    evicted.push_back(it->key);
    index_.erase(it->key);
    it = entries_.erase(it);
  }
  entries_.push_back({key, bytes, frame});
  index_[key] = std::prev(entries_.end());
  used_ += bytes;
  if (inserted) *inserted = true;
  return evicted;
}

uint64_t LruBudget::available(uint64_t protect_from) const {
  uint64_t evictable = 0;
  for (const Entry& e : entries_)
    if (e.frame < protect_from) evictable += e.bytes;
  return budget_ - std::min(budget_, used_ - evictable);
}

std::vector<uint32_t> LruBudget::insert_unprotected(uint32_t key, uint64_t bytes, uint64_t frame, uint64_t protect_from,
                                                    bool* inserted) {
  std::vector<uint32_t> evicted;
  erase(key);
  if (bytes > available(protect_from)) {
    if (inserted) *inserted = false;
    return evicted;
  }
  for (auto it = entries_.begin(); it != entries_.end() && used_ + bytes > budget_;) {
    if (it->frame >= protect_from) {
      ++it;
      continue;
    }
    used_ -= it->bytes;
    evicted.push_back(it->key);
    index_.erase(it->key);
    it = entries_.erase(it);
  }
  entries_.push_back({key, bytes, frame});
  index_[key] = std::prev(entries_.end());
  used_ += bytes;
  if (inserted) *inserted = true;
  return evicted;
}

uint64_t LruBudget::erase(uint32_t key) {
  auto it = index_.find(key);
  if (it == index_.end()) return 0;
  uint64_t b = it->second->bytes;
  used_ -= b;
  entries_.erase(it->second);
  index_.erase(it);
  return b;
}

}  // namespace vgr
