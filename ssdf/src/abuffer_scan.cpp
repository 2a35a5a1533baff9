// Prefix sum, split plans and the node pool of ssdf::ABuffer (abuffer_internal.hpp).
#include "abuffer_internal.hpp"

#include "ssdf_embedded.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace ssdf::detail {

namespace {
constexpr uint64_t kScanBlock = 1024;  // elements per work group (abuffer_scan.comp)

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

PrefixSum::PrefixSum(const GlLimits& limits)
    : block_(gl::Program::compute("abuffer_scan (block)", {shaders::abuffer_common_glsl, shaders::abuffer_scan_comp},
                                  "#define ABUF_STATUS\n#define SCAN_BLOCK\n")),
      add_(gl::Program::compute("abuffer_scan (add)", {shaders::abuffer_common_glsl, shaders::abuffer_scan_comp},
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
  gl::check_error("A-buffer prefix sum");
}

void read_u32(GLuint buffer, uint64_t first, uint64_t count, uint32_t* out) {
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  glGetNamedBufferSubData(buffer, GLintptr(first * 4), GLsizeiptr(count * 4), out);
}

}  // namespace ssdf::detail
