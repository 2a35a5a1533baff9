// prefix_sum.hpp — the one GPU prefix sum of ssdf (shaders/prefix_sum.comp):
// the A-buffer scans its per-pixel counts into offsets with it, the grid
// kernel its per-bucket counts. Render thread only.
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/gl_context.hpp>

#include <cstdint>
#include <vector>

namespace ssdf::detail {

// Exclusive prefix sum in place over `count` uint32 of a buffer: the
// work-efficient scan (Blelloch 1990) over 1024-element blocks, recursive
// over the block totals, 2-D dispatches past GL_MAX_COMPUTE_WORK_GROUP_COUNT.
// track_max: the largest input element goes to word 4 of `status`
// (atomicMax; the A-buffer's status words, abuffer_common.glsl); `status`
// is bound either way (any buffer will do without track_max).
// Kept over the Hillis-Steele block scan the grid kernel had: the same
// sums (uint addition is exact), and it is the general one (any count up
// to 2^32-1, 2-D dispatches, the max tracking).
// Binds its buffers at the SSBO bindings kBindingScanData / kBindingScanSums
// / the status binding (prefix_sum.cpp); callers re-bind theirs after.
class PrefixSum {
 public:
  PrefixSum() = default;
  explicit PrefixSum(const GlLimits& limits);
  void run(GLuint data, uint64_t count, bool track_max, GLuint status);
  void collect_programs(std::vector<const gl::Program*>& out) const {  // ProgramCatalog
    out.push_back(&block_);
    out.push_back(&add_);
  }

 private:
  void dispatch(const gl::Program& program, uint64_t groups) const;
  gl::Program block_, add_;
  std::vector<gl::Buffer> levels_;
  std::vector<uint64_t> level_sizes_;
  int max_groups_x_ = 65535;
};

}  // namespace ssdf::detail
