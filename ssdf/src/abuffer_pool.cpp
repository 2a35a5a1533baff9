// Split plans and the node pool of ssdf::ABuffer (abuffer_internal.hpp).
#include "abuffer_internal.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace ssdf::detail {

namespace {
uint32_t floor_log2(uint64_t v) {
  uint32_t r = 0;
  while (v >>= 1) ++r;
  return r;
}
uint64_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return p;
}
}  // namespace

uint64_t max_records(size_t record_bytes, long long max_binding_bytes, int max_bindings) {
  if (max_binding_bytes < (long long)record_bytes) return 0;
  uint64_t per = uint64_t(1) << floor_log2(uint64_t(max_binding_bytes) / record_bytes);
  return std::min<uint64_t>(per, uint64_t(1) << 31) * uint64_t(max_bindings);
}

SplitPlan plan_split(uint64_t records, size_t record_bytes, long long max_binding_bytes, int max_bindings,
                     const char* what) {
  if (max_binding_bytes < (long long)record_bytes)
    throw std::runtime_error(std::string(what) + ": SSBO size limit of " + std::to_string(max_binding_bytes) +
                             " bytes holds no record");
  uint64_t max_per = uint64_t(1) << floor_log2(uint64_t(max_binding_bytes) / record_bytes);
  max_per = std::min<uint64_t>(max_per, uint64_t(1) << 31);
  SplitPlan plan;
  uint64_t per = std::min(max_per, next_pow2(std::max<uint64_t>(records, 1)));
  uint64_t bindings = (std::max<uint64_t>(records, 1) + per - 1) / per;
  if (bindings > uint64_t(max_bindings))
    throw std::runtime_error(std::string(what) + ": " + std::to_string(records) + " records of " +
                             std::to_string(record_bytes) + " B need " + std::to_string(bindings) +
                             " SSBOs of at most " + std::to_string(max_binding_bytes) + " B; at most " +
                             std::to_string(max_bindings) + " are supported (lower the resolution)");
  plan.per_binding = uint32_t(per);
  plan.shift = floor_log2(per);
  plan.bindings = int(bindings);
  return plan;
}

void NodePool::reserve(uint64_t nodes, bool preserve, long long max_binding_bytes) {
  if (nodes <= capacity_) return;
  SplitPlan plan = plan_split(nodes, record_bytes_, max_binding_bytes, kMaxPoolBindings, "A-buffer node pool");
  // Node indices are uint32 with 0xffffffff as end-of-list.
  if (nodes >= kEndOfList) throw std::runtime_error("A-buffer node pool: more than 2^32-1 nodes");
  gl::Buffer fresh[kMaxPoolBindings];
  uint64_t sizes[kMaxPoolBindings] = {};
  for (int b = 0; b < plan.bindings; ++b) {
    uint64_t first = uint64_t(b) * plan.per_binding;
    uint64_t count = std::min<uint64_t>(plan.per_binding, nodes - first);
    sizes[b] = count * record_bytes_;
    fresh[b] = gl::make_buffer(GLsizeiptr(sizes[b]), nullptr, 0);
  }
  if (preserve && capacity_ > 0) {
    // Old per_binding <= new per_binding, both powers of two: old binding b
    // lies inside new binding (b * old_per) / new_per.
    glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
    for (int b = 0; b < plan_.bindings; ++b) {
      uint64_t first = uint64_t(b) * plan_.per_binding;
      int nb = int(first / plan.per_binding);
      uint64_t offset = (first % plan.per_binding) * record_bytes_;
      glCopyNamedBufferSubData(buffers_[b].id(), fresh[nb].id(), 0, GLintptr(offset), GLsizeiptr(sizes_[b]));
    }
  }
  for (int b = 0; b < kMaxPoolBindings; ++b) {
    buffers_[b] = std::move(fresh[b]);
    sizes_[b] = sizes[b];
  }
  plan_ = plan;
  capacity_ = nodes;
  gl::check_error("A-buffer node pool allocation");
}

void NodePool::bind() const {
  for (int b = 0; b < kMaxPoolBindings; ++b) {
    // Unused bindings get the first buffer so every declared block is backed.
    const gl::Buffer& buf = b < plan_.bindings ? buffers_[b] : buffers_[0];
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingPool0 + GLuint(b), buf.id());
  }
}

void read_u32(GLuint buffer, uint64_t first, uint64_t count, uint32_t* out) {
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  glGetNamedBufferSubData(buffer, GLintptr(first * 4), GLsizeiptr(count * 4), out);
}

}  // namespace ssdf::detail
