// Small read-backs of the visible-surface buffer for summaries (stats.json).
#include <ssdf/fragment_buffer.hpp>

namespace ssdf {

std::vector<uint32_t> read_visible_ids(const FragmentBuffer& buffer, int width, int height, int guard_px) {
  std::vector<uint32_t> ids(size_t(width) * height);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glGetTextureSubImage(buffer.visible_id.id(), 0, guard_px, guard_px, 0, width, height, 1, GL_RED_INTEGER,
                       GL_UNSIGNED_INT, GLsizei(ids.size() * 4), ids.data());
  gl::check_error("read_visible_ids");
  return ids;
}

std::vector<float> read_visible_depths(const FragmentBuffer& buffer, int width, int height, int guard_px) {
  std::vector<float> depth(size_t(width) * height);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glGetTextureSubImage(buffer.visible_depth.id(), 0, guard_px, guard_px, 0, width, height, 1, GL_RED, GL_FLOAT,
                       GLsizei(depth.size() * 4), depth.data());
  gl::check_error("read_visible_depths");
  return depth;
}

}  // namespace ssdf
