// abuffer_internal.hpp — private pieces of ssdf::ABuffer (abuffer*.cpp):
// the node pool split over several SSBOs and the block limits. The binding
// points, struct Node and the status words are the shaders' too:
// ssdf/shader_interface.hpp (GLSL: shaders/abuffer_common.glsl).
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/shader_interface.hpp>

#include "prefix_sum.hpp"

#include <cstdint>
#include <vector>

namespace ssdf::detail {

inline constexpr int kMaxPoolBindings = kSplitBlocks;  // node pool blocks from kBindingPool0
// Per stage at most 10 blocks: the list copy, the largest, declares the
// offsets and fragments (5) and the pool (4), 9 blocks; the count stays 10
// as before (the status words are not declared there).
inline constexpr int kSsboBlocksNeeded = 10;

// How `records` records of `record_bytes` are split over SSBOs: a power of
// two per binding (so the shader splits an index with a shift), no binding
// over `max_binding_bytes`, at most `max_bindings` of them. Throws
// std::runtime_error naming `what` when the records cannot fit.
struct SplitPlan {
  uint32_t per_binding = 1;  // records per binding (power of two)
  uint32_t shift = 0;        // log2(per_binding)
  int bindings = 1;
};
// The most records such a split can hold.
uint64_t max_records(size_t record_bytes, long long max_binding_bytes, int max_bindings);
SplitPlan plan_split(uint64_t records, size_t record_bytes, long long max_binding_bytes, int max_bindings,
                     const char* what);

// The linked-list node pool (Yang et al. 2010), over up to kMaxPoolBindings
// SSBOs bound at kBindingPool0.. . Node indices are global; growing keeps
// them valid (a power-of-two binding size only grows, so an old binding maps
// into one new binding and is copied there in one piece).
class NodePool {
 public:
  NodePool() = default;
  // record_bytes: sizeof(Node), or sizeof(NodeWithTriangle) with the
  // triangle reference (ABufferOptions::triangle_refs).
  explicit NodePool(size_t record_bytes) : record_bytes_(record_bytes) {}
  size_t record_bytes() const { return record_bytes_; }
  uint64_t capacity() const { return capacity_; }
  uint32_t shift() const { return plan_.shift; }
  int bindings() const { return plan_.bindings; }
  // Ensures room for `nodes`; preserve = copy the existing nodes across.
  void reserve(uint64_t nodes, bool preserve, long long max_binding_bytes);
  void bind() const;

 private:
  gl::Buffer buffers_[kMaxPoolBindings];
  uint64_t sizes_[kMaxPoolBindings] = {};  // bytes
  SplitPlan plan_;
  uint64_t capacity_ = 0;
  size_t record_bytes_ = sizeof(Node);
};

// Reads `count` uint32 from a buffer at element `first` (waits for the GPU).
void read_u32(GLuint buffer, uint64_t first, uint64_t count, uint32_t* out);

}  // namespace ssdf::detail
