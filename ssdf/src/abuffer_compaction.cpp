// abuffer_compaction.cpp — the node-list modes of ssdf::ABuffer (linked
// lists, stencil routing; abuffer_capture.hpp) gather per-pixel lists in a
// node pool; the compaction counts each list, prefix-sums the counts into
// the FragmentBuffer's offsets and copies the lists out contiguously.
#include "abuffer_capture.hpp"

#include "ssdf_embedded.hpp"

namespace ssdf::detail {

NodeListCapture::NodeListCapture(CaptureCore& core)
    : pool(core.options.triangle_refs ? sizeof(NodeWithTriangle) : sizeof(Node)),
      list_count(make_compute("abuffer list count", shaders::abuffer_list_count_comp,
                              "#define ABUF_POOL\n#define ABUF_STATUS\n" + core.triangle_defines())),
      list_copy(make_compute("abuffer list copy", shaders::abuffer_list_copy_comp,
                             "#define ABUF_POOL\n#define ABUF_WRITE_FRAGMENTS\n" +
                                 core.triangle_defines())) {}

void NodeListCapture::resize(CaptureCore& core) { heads = make_texture_2d(GL_R32UI, core.width, core.height); }

void NodeListCapture::compact(CaptureCore& core, const gl::Program& counter, bool verify, uint32_t cap,
                              GLuint exact) {
  const int width = core.width, height = core.height;
  FragmentBuffer& result = core.result;
  ABufferStats& stats = core.stats;
  uint64_t n = uint64_t(width) * uint64_t(height);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  set_size(counter, width, height);
  set_pool(counter, pool);
  if (verify) glProgramUniform1ui(counter.id(), counter.uniform("u_cap"), cap);
  glBindImageTexture(kImageHeads, heads.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32UI);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingCounts, result.offsets.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingStatus, core.status.id());
  if (verify) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingExactCounts, exact);
  pool.bind();
  counter.use();
  glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  core.scan.run(result.offsets.id(), n + 1, true, core.status.id());
  uint32_t total = 0;
  read_u32(result.offsets.id(), n, 1, &total);
  auto st = core.read_status();
  result.max_depth_complexity = st[kStatusMaxCount];
  if (verify) {
    stats.misrouted_pixels = st[kStatusMisrouted];
    stats.misrouted_fragments = st[kStatusMisroutedFrags];
    stats.dropped_fragments += st[kStatusDropped];
  }
  stats.dropped_fragments += st[kStatusOverflow];
  core.allocate_fragments(total);
  set_size(list_copy, width, height);
  set_pool(list_copy, pool);
  core.bind_fragments_for_write(list_copy, kBindingCopyRefs0);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingOffsets, result.offsets.id());
  pool.bind();
  list_copy.use();
  glDispatchCompute(GLuint(div_up(width, 8)), GLuint(div_up(height, 8)), 1);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl::check_error("A-buffer compaction");
}

}  // namespace ssdf::detail
