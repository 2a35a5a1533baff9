// Read-backs of the optional per-fragment triangle references
// (ssdf/fragment_buffer.hpp, ABufferOptions::triangle_refs): for tests and
// tools; the kernels read them on the GPU (kernel_subpixel.comp).
#include <ssdf/fragment_buffer.hpp>

#include <algorithm>

namespace ssdf {

std::vector<uint32_t> download_triangle_refs(const FragmentBuffer& buffer) {
  std::vector<uint32_t> out;
  if (!buffer.has_triangle_refs()) return out;
  out.resize(buffer.fragment_count);
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  const uint64_t per = buffer.fragments_per_binding;
  for (int b = 0; b < buffer.triangle_ref_bindings; ++b) {
    const uint64_t first = uint64_t(b) * per;
    if (first >= buffer.fragment_count) break;
    const uint64_t count = std::min<uint64_t>(per, buffer.fragment_count - first);
    glGetNamedBufferSubData(buffer.triangle_refs[b].id(), 0, GLsizeiptr(count * sizeof(uint32_t)), out.data() + first);
  }
  return out;
}

std::vector<float> download_triangles(const FragmentBuffer& buffer) {
  std::vector<float> out;
  if (!buffer.has_triangle_refs()) return out;
  out.resize(buffer.triangle_count * kTriangleFloats);
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  const uint64_t per = buffer.triangles_per_binding;
  for (int b = 0; b < buffer.triangle_bindings; ++b) {
    const uint64_t first = uint64_t(b) * per;
    if (first >= buffer.triangle_count) break;
    const uint64_t count = std::min<uint64_t>(per, buffer.triangle_count - first);
    glGetNamedBufferSubData(buffer.triangles[b].id(), 0, GLsizeiptr(count * kTriangleFloats * sizeof(float)),
                            out.data() + first * kTriangleFloats);
  }
  return out;
}

}  // namespace ssdf
