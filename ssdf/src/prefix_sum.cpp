// prefix_sum.cpp — the GPU prefix sum (prefix_sum.hpp, shaders/prefix_sum.comp).
#include "prefix_sum.hpp"

#include "abuffer_internal.hpp"
#include "ssdf_embedded.hpp"

#include <algorithm>
#include <stdexcept>

namespace ssdf::detail {

namespace {
constexpr uint64_t kScanBlock = 1024;  // elements per work group (prefix_sum.comp)
}  // namespace

PrefixSum::PrefixSum(const GlLimits& limits)
    : block_(gl::Program::compute("prefix_sum (block)", {shaders::abuffer_common_glsl, shaders::prefix_sum_comp},
                                  "#define ABUF_STATUS\n#define SCAN_BLOCK\n")),
      add_(gl::Program::compute("prefix_sum (add)", {shaders::abuffer_common_glsl, shaders::prefix_sum_comp},
                                "#define ABUF_STATUS\n#define SCAN_ADD\n")),
      max_groups_x_(std::max(1, limits.max_work_groups[0])) {}

void PrefixSum::dispatch(const gl::Program& program, uint64_t groups) const {
  glProgramUniform1ui(program.id(), program.uniform("u_groups"), GLuint(groups));
  program.use();
  uint64_t gx = std::min<uint64_t>(groups, uint64_t(max_groups_x_));
  uint64_t gy = (groups + gx - 1) / gx;
  glDispatchCompute(GLuint(gx), GLuint(gy), 1);
}

void PrefixSum::run(GLuint data, uint64_t count, bool track_max, GLuint status) {
  if (count == 0) return;
  if (count > 0xffffffffull) throw std::runtime_error("prefix sum: more than 2^32-1 elements");
  // Level l scans `sizes[l]` elements of buffer `bufs[l]`; its block totals
  // go to level l+1 until one block remains.
  std::vector<uint64_t> sizes = {count};
  while (sizes.back() > kScanBlock) sizes.push_back((sizes.back() + kScanBlock - 1) / kScanBlock);
  for (size_t l = 1; l < sizes.size(); ++l) {
    if (levels_.size() < l) {
      levels_.emplace_back();
      level_sizes_.push_back(0);
    }
    if (level_sizes_[l - 1] < sizes[l]) {
      levels_[l - 1] = gl::make_buffer(GLsizeiptr(sizes[l] * 4), nullptr, 0);
      level_sizes_[l - 1] = sizes[l];
    }
  }
  auto buffer_of = [&](size_t l) { return l == 0 ? data : levels_[l - 1].id(); };
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, status);
  for (size_t l = 0; l < sizes.size(); ++l) {
    bool last = l + 1 == sizes.size();
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingScanData, buffer_of(l));
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingScanSums, last ? buffer_of(l) : buffer_of(l + 1));
    glProgramUniform1ui(block_.id(), block_.uniform("u_count"), GLuint(sizes[l]));
    glProgramUniform1ui(block_.id(), block_.uniform("u_write_sums"), last ? 0u : 1u);
    glProgramUniform1ui(block_.id(), block_.uniform("u_track_max"), (track_max && l == 0) ? 1u : 0u);
    dispatch(block_, (sizes[l] + kScanBlock - 1) / kScanBlock);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  for (size_t l = sizes.size() - 1; l-- > 0;) {
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingScanData, buffer_of(l));
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingScanSums, buffer_of(l + 1));
    glProgramUniform1ui(add_.id(), add_.uniform("u_count"), GLuint(sizes[l]));
    dispatch(add_, (sizes[l] + kScanBlock - 1) / kScanBlock);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  gl::check_error("prefix sum");
}

}  // namespace ssdf::detail
