#include <vgr/residency.hpp>

#include <algorithm>

namespace vgr {

void LruBudget::touch(uint32_t key, uint64_t frame) {
  auto it = index_.find(key);
  if (it == index_.end()) return;
  it->second->frame = frame;
  entries_.splice(entries_.end(), entries_, it->second);
}

template <class Evictable>
uint64_t LruBudget::evictable_bytes(Evictable evictable) const {
  uint64_t bytes = 0;
  for (const Entry& e : entries_)
    if (evictable(e.frame)) bytes += e.bytes;
  return bytes;
}

template <class Evictable>
std::vector<uint32_t> LruBudget::insert_evicting(uint32_t key, uint64_t bytes, uint64_t frame, bool* inserted,
                                                 Evictable evictable) {
  std::vector<uint32_t> evicted;
  erase(key);
  if (used_ - evictable_bytes(evictable) + bytes > budget_) {
    if (inserted) *inserted = false;
    return evicted;
  }
  for (auto it = entries_.begin(); it != entries_.end() && used_ + bytes > budget_;) {
    if (!evictable(it->frame)) {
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

bool LruBudget::can_fit(uint64_t bytes, uint64_t frame) const {
  return used_ - evictable_bytes([frame](uint64_t f) { return f != frame; }) + bytes <= budget_;
}

std::vector<uint32_t> LruBudget::insert(uint32_t key, uint64_t bytes, uint64_t frame, bool* inserted) {
  return insert_evicting(key, bytes, frame, inserted, [frame](uint64_t f) { return f != frame; });
}

uint64_t LruBudget::available(uint64_t protect_from) const {
  const uint64_t evictable = evictable_bytes([protect_from](uint64_t f) { return f < protect_from; });
  return budget_ - std::min(budget_, used_ - evictable);
}

std::vector<uint32_t> LruBudget::insert_unprotected(uint32_t key, uint64_t bytes, uint64_t frame, uint64_t protect_from,
                                                    bool* inserted) {
  return insert_evicting(key, bytes, frame, inserted, [protect_from](uint64_t f) { return f < protect_from; });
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
