// abuffer_internal.hpp — private pieces of ssdf::ABuffer (abuffer*.cpp):
// binding points, the node pool split over several SSBOs, status words.
// GLSL twins: shaders/abuffer_common.glsl (bindings, Node, status words).
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/gl_context.hpp>

#include "prefix_sum.hpp"

#include <cstdint>
#include <vector>

namespace ssdf::detail {

// SSBO bindings used only while capturing (FragmentBuffer owns 0..4).
inline constexpr GLuint kBindingCounts = 5;   // counts / exact (count, hash) pairs
inline constexpr GLuint kBindingCursor = 6;   // fill cursor; verify: exact counts
inline constexpr GLuint kBindingStatus = 7;   // status words (ABUF_STATUS, StatusWord below)
inline constexpr GLuint kBindingPool0 = 8;    // .. +kMaxPoolBindings-1
inline constexpr GLuint kBindingScanData = 12;  // prefix_sum.comp
inline constexpr GLuint kBindingScanSums = 13;
inline constexpr GLuint kBindingMeshPositions = 14;  // visible.vert vertex pulling
inline constexpr GLuint kBindingMeshIndices = 15;
inline constexpr int kMaxPoolBindings = 4;
// Per stage at most 10 blocks: the list copy, the largest, declares 0..4
// (offsets, fragments) and 8..11 (pool), 9 blocks; the count stays 10 as
// before (binding 7, the status words, is not declared there).
inline constexpr int kSsboBlocksNeeded = 10;

// std430 twin: struct Node in abuffer_common.glsl (array stride 12).
struct Node {
  float depth;
  uint32_t id_flags;
  uint32_t next;
};
static_assert(sizeof(Node) == 12);
inline constexpr size_t kNodeBytesWithTriangle = 16;  // + uint tri (ABUF_TRIANGLES)
// ABufferOptions::triangle_refs: write-side bindings of FragmentBuffer::triangle_refs
// (abuffer_common.glsl ABUF_REFS0) and of the triangle table (abuffer_triangles.comp).
inline constexpr GLuint kBindingFillRefs0 = 8;   // two-pass fill: the pool bindings are free
inline constexpr GLuint kBindingCopyRefs0 = 12;  // list copy: 8..11 are the pool
inline constexpr GLuint kBindingTableOut0 = 8;
inline constexpr uint32_t kEndOfList = 0xffffffffu;

// Status words (abuffer_common.glsl ST_*).
enum StatusWord : int {
  kNodeCounter = 0,
  kOverflow = 1,
  kMisrouted = 2,
  kDropped = 3,
  kMaxCount = 4,
  kMisroutedFrags = 5,
  kStatusWords = 8
};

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
  // record_bytes: sizeof(Node) = 12, or 16 with the triangle reference
  // (ABufferOptions::triangle_refs, Node.tri in abuffer_common.glsl).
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
