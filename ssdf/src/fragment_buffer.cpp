// fragment_buffer.cpp — CPU <-> GPU helpers for the fragment buffer layout of
// ssdf/fragment_buffer.hpp (the contract every A-buffer mode produces and
// every kernel reads). Render thread only (GL).
#include <ssdf/fragment_buffer.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ssdf {

void FragmentBuffer::bind() const {
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingOffsets, offsets.id());
  for (int b = 0; b < kMaxFragmentBindings; ++b) {
    // Every declared block in common.glsl must be backed, even if the shader
    // never reaches it: unused bindings alias the first buffer.
    GLuint id = (b < fragment_bindings && fragments[b]) ? fragments[b].id() : fragments[0].id();
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingFragments0 + GLuint(b), id);
  }
}

namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("upload_fragment_buffer: " + what); }

gl::Texture make_texture_2d(GLenum internal_format, int w, int h, GLenum format, GLenum type, const void* pixels) {
  gl::Texture t = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(t.id(), 1, internal_format, w, h);
  glTextureParameteri(t.id(), GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(t.id(), GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  if (pixels) {
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glTextureSubImage2D(t.id(), 0, 0, 0, w, h, format, type, pixels);
  }
  return t;
}

}  // namespace

FragmentBuffer upload_fragment_buffer(const FragmentBufferData& data, long long max_binding_bytes) {
  if (data.width <= 0 || data.height <= 0)
    bad("size " + std::to_string(data.width) + "x" + std::to_string(data.height) + " is empty");
  const size_t pixels = size_t(data.width) * size_t(data.height);
  if (data.offsets.size() != pixels + 1)
    bad("offsets has " + std::to_string(data.offsets.size()) + " entries, expected W*H+1 = " +
        std::to_string(pixels + 1));
  if (data.offsets.front() != 0) bad("offsets[0] must be 0");
  if (data.offsets.back() != data.fragments.size())
    bad("offsets[W*H] = " + std::to_string(data.offsets.back()) + " but there are " +
        std::to_string(data.fragments.size()) + " fragments");
  if (data.visible_depth.size() != pixels || data.visible_id.size() != pixels || data.visible_normal.size() != pixels)
    bad("visible_depth/visible_id/visible_normal must have W*H entries");

  FragmentBuffer fb;
  fb.width = data.width;
  fb.height = data.height;
  fb.fragment_count = data.fragments.size();
  for (size_t p = 0; p < pixels; ++p) {
    if (data.offsets[p + 1] < data.offsets[p]) bad("offsets decrease at pixel " + std::to_string(p));
    fb.max_depth_complexity = std::max(fb.max_depth_complexity, data.offsets[p + 1] - data.offsets[p]);
  }

  long long limit = max_binding_bytes;
  if (limit <= 0) {
    GLint64 v = 0;
    glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &v);
    limit = v > 0 ? v : (1ll << 27);
  }
  // Records per binding: the largest power of two that fits (load_fragment()
  // splits an index by shift and mask), capped at 2^31.
  uint32_t per = 1;
  while (uint64_t(per) * 2 * sizeof(Fragment) <= uint64_t(limit) && per < (1u << 31)) per *= 2;
  fb.fragments_per_binding = per;
  const uint64_t count = data.fragments.size();
  const uint64_t bindings = std::max<uint64_t>(1, (count + per - 1) / per);
  if (bindings > uint64_t(kMaxFragmentBindings))
    bad(std::to_string(count) + " fragments need " + std::to_string(bindings) + " bindings of " +
        std::to_string(per) + " records, more than " + std::to_string(kMaxFragmentBindings));
  fb.fragment_bindings = int(bindings);
  for (uint64_t b = 0; b < bindings; ++b) {
    uint64_t first = b * per;
    uint64_t n = std::min<uint64_t>(per, count - std::min(count, first));
    fb.fragments[b] = gl::make_buffer(GLsizeiptr(std::max<uint64_t>(n, 1) * sizeof(Fragment)),
                                      n ? data.fragments.data() + first : nullptr);
  }
  if (!data.triangle_refs.empty() || !data.triangles.empty()) {
    if (data.triangle_refs.size() != count)
      bad(std::to_string(data.triangle_refs.size()) + " triangle refs for " + std::to_string(count) + " fragments");
    if (data.triangles.size() % kTriangleFloats != 0 || data.triangles.empty())
      bad("the triangle table must hold whole records of " + std::to_string(kTriangleFloats) + " floats");
    const uint64_t table = data.triangles.size() / kTriangleFloats;
    for (uint64_t i = 0; i < count; ++i)
      if (data.triangle_refs[i] >= table)
        bad("triangle ref " + std::to_string(data.triangle_refs[i]) + " of fragment " + std::to_string(i) +
            " is outside the table of " + std::to_string(table));
    // The refs split exactly like the fragments (same records per binding).
    for (uint64_t b = 0; b < bindings; ++b) {
      uint64_t first = b * per;
      uint64_t n = std::min<uint64_t>(per, count - std::min(count, first));
      fb.triangle_refs[b] = gl::make_buffer(GLsizeiptr(std::max<uint64_t>(n, 1) * sizeof(uint32_t)),
                                            n ? data.triangle_refs.data() + first : nullptr);
    }
    fb.triangle_ref_bindings = int(bindings);
    const uint64_t record = kTriangleFloats * sizeof(float);
    uint32_t tper = 1;
    while (uint64_t(tper) * 2 * record <= uint64_t(limit) && tper < (1u << 31)) tper *= 2;
    const uint64_t tbindings = (table + tper - 1) / tper;
    if (tbindings > uint64_t(kMaxFragmentBindings))
      bad(std::to_string(table) + " triangles need " + std::to_string(tbindings) + " bindings of " +
          std::to_string(tper) + " records, more than " + std::to_string(kMaxFragmentBindings));
    for (uint64_t b = 0; b < tbindings; ++b) {
      uint64_t first = b * tper;
      uint64_t n = std::min<uint64_t>(tper, table - first);
      fb.triangles[b] = gl::make_buffer(GLsizeiptr(n * record), data.triangles.data() + first * kTriangleFloats);
    }
    fb.triangle_bindings = int(tbindings);
    fb.triangles_per_binding = tper;
    fb.triangle_count = table;
  }
  fb.offsets = gl::make_buffer(GLsizeiptr(data.offsets.size() * sizeof(uint32_t)), data.offsets.data());
  fb.visible_depth = make_texture_2d(GL_R32F, data.width, data.height, GL_RED, GL_FLOAT, data.visible_depth.data());
  fb.visible_id =
      make_texture_2d(GL_R32UI, data.width, data.height, GL_RED_INTEGER, GL_UNSIGNED_INT, data.visible_id.data());
  fb.visible_normal =
      make_texture_2d(GL_RGBA32F, data.width, data.height, GL_RGBA, GL_FLOAT, data.visible_normal.data());
  gl::check_error("upload_fragment_buffer");
  return fb;
}

FragmentBufferData download_fragment_buffer(const FragmentBuffer& buffer) {
  if (buffer.width <= 0 || buffer.height <= 0 || !buffer.offsets)
    throw std::invalid_argument("download_fragment_buffer: buffer is empty");
  FragmentBufferData d;
  d.width = buffer.width;
  d.height = buffer.height;
  const size_t pixels = size_t(buffer.width) * size_t(buffer.height);
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
  d.offsets.resize(pixels + 1);
  glGetNamedBufferSubData(buffer.offsets.id(), 0, GLsizeiptr(d.offsets.size() * sizeof(uint32_t)), d.offsets.data());
  // The offsets are the truth about how many records are live (a pool may be
  // larger than what was used).
  const uint64_t count = d.offsets.back();
  d.fragments.resize(count);
  const uint64_t per = buffer.fragments_per_binding ? buffer.fragments_per_binding : std::max<uint64_t>(count, 1);
  for (uint64_t first = 0, b = 0; first < count; first += per, ++b) {
    if (b >= uint64_t(buffer.fragment_bindings) || !buffer.fragments[b])
      throw std::runtime_error("download_fragment_buffer: offsets reference " + std::to_string(count) +
                               " fragments but only " + std::to_string(buffer.fragment_bindings) +
                               " bindings of " + std::to_string(per) + " exist");
    uint64_t n = std::min(per, count - first);
    glGetNamedBufferSubData(buffer.fragments[b].id(), 0, GLsizeiptr(n * sizeof(Fragment)), d.fragments.data() + first);
  }
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  d.visible_depth.resize(pixels);
  d.visible_id.resize(pixels);
  d.visible_normal.resize(pixels);
  if (buffer.visible_depth)
    glGetTextureImage(buffer.visible_depth.id(), 0, GL_RED, GL_FLOAT, GLsizei(pixels * sizeof(float)),
                      d.visible_depth.data());
  if (buffer.visible_id)
    glGetTextureImage(buffer.visible_id.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, GLsizei(pixels * sizeof(uint32_t)),
                      d.visible_id.data());
  if (buffer.visible_normal)
    glGetTextureImage(buffer.visible_normal.id(), 0, GL_RGBA, GL_FLOAT, GLsizei(pixels * sizeof(glm::vec4)),
                      d.visible_normal.data());
  gl::check_error("download_fragment_buffer");
  return d;
}

void derive_visible_surface(FragmentBufferData& data) {
  const size_t pixels = size_t(data.width) * size_t(data.height);
  if (data.offsets.size() != pixels + 1)
    throw std::invalid_argument("derive_visible_surface: offsets must have W*H+1 entries");
  data.visible_depth.assign(pixels, std::numeric_limits<float>::infinity());
  data.visible_id.assign(pixels, 0u);
  data.visible_normal.assign(pixels, glm::vec4(0.0f, 0.0f, 1.0f, 0.0f));
  for (size_t p = 0; p < pixels; ++p) {
    uint32_t end = std::min<uint32_t>(data.offsets[p + 1], uint32_t(data.fragments.size()));
    for (uint32_t k = data.offsets[p]; k < end; ++k) {
      const Fragment& f = data.fragments[k];
      // Nearest wins; on an exact tie the smaller id, so the choice does not
      // depend on the (unsorted) storage order.
      uint32_t id = f.id_flags & kObjectIdMask;
      if (f.depth < data.visible_depth[p] || (f.depth == data.visible_depth[p] && id < data.visible_id[p])) {
        data.visible_depth[p] = f.depth;
        data.visible_id[p] = id;
      }
    }
  }
}

}  // namespace ssdf
