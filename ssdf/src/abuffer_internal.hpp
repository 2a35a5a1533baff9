// abuffer_internal.hpp — private pieces of ssdf::ABuffer (abuffer*.cpp):
// binding points, the node pool split over several SSBOs, the prefix sum.
// GLSL twins: shaders/abuffer_common.glsl (bindings, Node, status words).
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/gl_context.hpp>

#include <cstdint>
#include <vector>

namespace ssdf::detail {

// SSBO bindings used only while capturing (FragmentBuffer owns 0..4).
inline constexpr GLuint kBindingCounts = 5;   // counts / exact (count, hash) pairs
inline constexpr GLuint kBindingCursor = 6;   // fill cursor; verify: exact counts
inline constexpr GLuint kBindingStatus = 7;
inline constexpr GLuint kBindingPool0 = 8;    // .. +kMaxPoolBindings-1
inline constexpr GLuint kBindingScanData = 12;
inline constexpr GLuint kBindingScanSums = 13;
inline constexpr GLuint kBindingMeshPositions = 14;  // visible.vert vertex pulling
inline constexpr GLuint kBindingMeshIndices = 15;
inline constexpr int kMaxPoolBindings = 4;
inline constexpr int kSsboBlocksNeeded = 10;  // per stage: list copy uses 0..4, 7?, 8..11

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

// Exclusive prefix sum in place over `count` uint32 of a buffer (binding
// kBindingScanData), recursive over 1024-element blocks (abuffer_scan.comp).
// track_max: the largest input element goes to status[kMaxCount] (atomicMax).
class PrefixSum {
 public:
  PrefixSum() = default;
  explicit PrefixSum(const GlLimits& limits);
  void run(GLuint data, uint64_t count, bool track_max, GLuint status);

 private:
  void dispatch(const gl::Program& program, uint64_t groups) const;
  gl::Program block_, add_;
  std::vector<gl::Buffer> levels_;
  std::vector<uint64_t> level_sizes_;
  int max_groups_x_ = 65535;
};

// Reads `count` uint32 from a buffer at element `first` (waits for the GPU).
void read_u32(GLuint buffer, uint64_t first, uint64_t count, uint32_t* out);

}  // namespace ssdf::detail
