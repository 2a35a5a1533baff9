// glTF accessors and primitives: bounds-checked accessor reads (strides,
// sparse, normalised ints; spec §3.6.2, §3.11) and primitive modes to
// triangle lists (§3.7.2.1). Draco primitives: import_gltf_draco.cpp.
#include "import_gltf_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <initializer_list>

namespace data_tools::import_detail::gltf {

namespace {

const char* component_name(int t) {
  switch (t) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return "BYTE";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return "UNSIGNED_BYTE";
    case TINYGLTF_COMPONENT_TYPE_SHORT: return "SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return "UNSIGNED_SHORT";
    case TINYGLTF_COMPONENT_TYPE_INT: return "INT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return "UNSIGNED_INT";
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return "FLOAT";
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: return "DOUBLE";
    default: return "unknown";
  }
}

size_t component_size(int t) {
  switch (t) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

// One component as double; normalised integers per spec §3.11
// (KHR_mesh_quantization uses them for positions).
double read_component(const uint8_t* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v; std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v; std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v; std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      int32_t v; std::memcpy(&v, p, 4);
      return v;
    }
    default: {  // FLOAT
      float v; std::memcpy(&v, p, 4);
      return v;
    }
  }
}

}  // namespace

// Bytes [offset, offset + stride*(count-1) + elem) of bufferView `view`,
// checked against the view and the view against its buffer. Returns the
// first element; `stride` is the view's byteStride for vertex attributes,
// else tightly packed.
const uint8_t* checked_elements(const Ctx& c, const std::string& where, int view, size_t offset, size_t count,
                                size_t elem, bool vertex_attribute, size_t& stride) {
  const auto& views = c.model.bufferViews;
  if (view < 0 || size_t(view) >= views.size())
    fail(c.file, where + ": bufferView " + std::to_string(view) + " does not exist (" + std::to_string(views.size()) +
                     " bufferViews)");
  const tinygltf::BufferView& bv = views[size_t(view)];
  if (bv.buffer < 0 || size_t(bv.buffer) >= c.model.buffers.size())
    fail(c.file, where + ": bufferView " + std::to_string(view) + " names buffer " + std::to_string(bv.buffer) +
                     ", which does not exist");
  const size_t buffer_size = c.model.buffers[size_t(bv.buffer)].data.size();
  if (bv.byteOffset > buffer_size || bv.byteLength > buffer_size - bv.byteOffset)
    fail(c.file, where + ": bufferView " + std::to_string(view) + " (offset " + std::to_string(bv.byteOffset) +
                     ", length " + std::to_string(bv.byteLength) + ") runs past the end of buffer " +
                     std::to_string(bv.buffer) + " (" + std::to_string(buffer_size) + " bytes)");
  stride = (vertex_attribute && bv.byteStride != 0) ? bv.byteStride : elem;
  if (stride < elem)
    fail(c.file, where + ": byteStride " + std::to_string(stride) + " is smaller than one element (" +
                     std::to_string(elem) + " bytes)");
  const size_t len = bv.byteLength;
  if (count > 0 && (offset > len || len - offset < elem || (count - 1) > (len - offset - elem) / stride))
    fail(c.file, where + ": " + std::to_string(count) + " elements of " + std::to_string(elem) + " bytes (stride " +
                     std::to_string(stride) + ") from offset " + std::to_string(offset) + " run past the end of bufferView " +
                     std::to_string(view) + " (" + std::to_string(len) + " bytes)");
  return c.model.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + offset;
}

namespace {

// Reads accessor `index` as `components` doubles per element into out
// (count * components), applying sparse substitution. `allowed` lists the
// permitted component types. The element count is bounded by the bytes
// present before anything is allocated.
template <class T, class Convert>
std::vector<T> read_accessor(const Ctx& c, const std::string& where_in, int index, int expected_type, int components,
                             std::initializer_list<int> allowed, Convert convert) {
  const auto& accessors = c.model.accessors;
  if (index < 0 || size_t(index) >= accessors.size())
    fail(c.file, where_in + ": accessor " + std::to_string(index) + " does not exist (" +
                     std::to_string(accessors.size()) + " accessors)");
  const tinygltf::Accessor& a = accessors[size_t(index)];
  const std::string where = where_in + ": accessor " + std::to_string(index);
  if (a.type != expected_type)
    fail(c.file, where + ": type " + std::to_string(a.type) + ", expected " +
                     (expected_type == TINYGLTF_TYPE_VEC3 ? "VEC3" : "SCALAR"));
  if (std::find(allowed.begin(), allowed.end(), a.componentType) == allowed.end())
    fail(c.file, where + ": component type " + std::to_string(a.componentType) + " (" +
                     component_name(a.componentType) + ") is not allowed here");
  const size_t csize = component_size(a.componentType);
  const size_t elem = csize * size_t(components);
  std::vector<T> out;
  if (a.bufferView >= 0) {
    size_t stride = 0;
    const uint8_t* p = checked_elements(c, where, a.bufferView, a.byteOffset, a.count, elem,
                                        expected_type != TINYGLTF_TYPE_SCALAR, stride);
    out.resize(a.count * size_t(components));
    for (size_t i = 0; i < a.count; ++i, p += stride)
      for (int k = 0; k < components; ++k)
        out[i * components + k] = convert(read_component(p + k * csize, a.componentType, a.normalized), i);
  } else {
    // No bufferView: all zeros (spec §3.6.2.3), unless sparse fills some in.
    // Bound the count by the file, since no bytes back it.
    if (!a.sparse.isSparse) fail(c.file, where + ": has neither a bufferView nor sparse data");
    if (a.count / 16 > c.file_bytes + (size_t(1) << 16))
      fail(c.file, where + ": " + std::to_string(a.count) + " elements backed only by " +
                       std::to_string(a.sparse.count) + " sparse values in a file of " +
                       std::to_string(c.file_bytes) + " bytes");
    out.assign(a.count * size_t(components), convert(0.0, 0));
  }
  if (a.sparse.isSparse) {
    const auto& sp = a.sparse;
    if (sp.count <= 0 || size_t(sp.count) > a.count)
      fail(c.file, where + ": sparse count " + std::to_string(sp.count) + " not in 1.." + std::to_string(a.count));
    const int itype = sp.indices.componentType;
    if (itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(c.file, where + ": sparse indices component type " + std::to_string(itype) + " is not allowed");
    if (sp.indices.byteOffset < 0 || sp.values.byteOffset < 0) fail(c.file, where + ": negative sparse byteOffset");
    size_t istride = 0, vstride = 0;
    const uint8_t* ip = checked_elements(c, where + " sparse indices", sp.indices.bufferView,
                                         size_t(sp.indices.byteOffset), size_t(sp.count), component_size(itype),
                                         false, istride);
    const uint8_t* vp = checked_elements(c, where + " sparse values", sp.values.bufferView,
                                         size_t(sp.values.byteOffset), size_t(sp.count), elem, false, vstride);
    for (int s = 0; s < sp.count; ++s, ip += istride, vp += vstride) {
      const double target = read_component(ip, itype, false);
      if (target >= double(a.count))
        fail(c.file, where + ": sparse index " + std::to_string(uint64_t(target)) + " out of range (" +
                         std::to_string(a.count) + " elements)");
      const size_t t = static_cast<size_t>(target);
      for (int k = 0; k < components; ++k)
        out[t * components + k] = convert(read_component(vp + k * csize, a.componentType, a.normalized), t);
    }
  }
  return out;
}

// Triangle list of one primitive from its vertex sequence (indices, or
// 0..n-1 when non-indexed), per spec §3.7.2.1.
void assemble(const Ctx& c, const std::string& where, int mode, const std::vector<uint32_t>& seq,
              std::vector<uint32_t>& tri) {
  const size_t n = seq.size();
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (n % 3) fail(c.file, where + ": " + std::to_string(n) + " TRIANGLES indices, not a multiple of 3");
    tri = seq;
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    tri.clear();
    tri.reserve(n >= 3 ? (n - 2) * 3 : 0);
    // p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}: keeps the winding.
    for (size_t i = 0; i + 2 < n; ++i)
      tri.insert(tri.end(), {seq[i], seq[i + 1 + i % 2], seq[i + 2 - i % 2]});
  } else {  // TRIANGLE_FAN: p_i = {v_{i+1}, v_{i+2}, v_0}
    tri.clear();
    tri.reserve(n >= 3 ? (n - 2) * 3 : 0);
    for (size_t i = 0; i + 2 < n; ++i) tri.insert(tri.end(), {seq[i + 1], seq[i + 2], seq[0]});
  }
}

}  // namespace

LocalMesh build_mesh(const Ctx& c, int mesh_index) {
  const tinygltf::Mesh& mesh = c.model.meshes[size_t(mesh_index)];
  LocalMesh out;
  std::vector<uint32_t> compact;  // accessor vertex -> out vertex, per primitive
  for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
    const tinygltf::Primitive& prim = mesh.primitives[pi];
    const std::string where = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(pi);
    if (prim.mode >= TINYGLTF_MODE_POINTS && prim.mode <= TINYGLTF_MODE_LINE_STRIP) {
      ++out.skipped;
      continue;
    }
    if (prim.mode < TINYGLTF_MODE_TRIANGLES || prim.mode > TINYGLTF_MODE_TRIANGLE_FAN)
      fail(c.file, where + ": unknown primitive mode " + std::to_string(prim.mode));

    std::vector<float> pos;
    std::vector<uint32_t> tri;
    auto draco_ext = prim.extensions.find("KHR_draco_mesh_compression");
    if (draco_ext != prim.extensions.end()) {
      if (prim.mode == TINYGLTF_MODE_TRIANGLE_FAN)
        fail(c.file, where + ": KHR_draco_mesh_compression with TRIANGLE_FAN (the extension allows triangles/strips)");
      // Draco decodes to a triangle list whatever the mode said.
      decode_draco(c, where, draco_ext->second, pos, tri);
    } else {
      auto it = prim.attributes.find("POSITION");
      if (it == prim.attributes.end()) fail(c.file, where + ": no POSITION attribute");
      pos = read_accessor<float>(
          c, where + " POSITION", it->second, TINYGLTF_TYPE_VEC3, 3,
          {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
           TINYGLTF_COMPONENT_TYPE_SHORT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
          [](double v, size_t) { return static_cast<float>(v); });
      const size_t nv = pos.size() / 3;
      if (nv > 0xFFFFFFFEull) fail(c.file, where + ": more than 2^32-2 vertices");
      std::vector<uint32_t> seq;
      if (prim.indices >= 0) {
        seq = read_accessor<uint32_t>(
            c, where + " indices", prim.indices, TINYGLTF_TYPE_SCALAR, 1,
            {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
             TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
            [](double v, size_t) { return static_cast<uint32_t>(v); });
        for (size_t i = 0; i < seq.size(); ++i)
          if (seq[i] >= nv)
            fail(c.file, where + ": index " + std::to_string(seq[i]) + " out of range (" + std::to_string(nv) +
                             " vertices) at indices element " + std::to_string(i));
      } else {
        seq.resize(nv);
        for (size_t i = 0; i < nv; ++i) seq[i] = static_cast<uint32_t>(i);
      }
      assemble(c, where, prim.mode, seq, tri);
    }
    const size_t nv = pos.size() / 3;
    for (size_t v = 0; v < nv; ++v)
      if (!std::isfinite(pos[3 * v]) || !std::isfinite(pos[3 * v + 1]) || !std::isfinite(pos[3 * v + 2]))
        fail(c.file, where + ": POSITION of vertex " + std::to_string(v) + " is not finite");

    // Keep only the vertices this primitive's triangles use (primitives often
    // share one large POSITION accessor).
    compact.assign(nv, UINT32_MAX);
    for (uint32_t& i : tri) {
      if (compact[i] == UINT32_MAX) {
        if (out.positions.size() / 3 >= 0xFFFFFFFEull) fail(c.file, where + ": mesh has more than 2^32-2 vertices");
        compact[i] = static_cast<uint32_t>(out.positions.size() / 3);
        out.positions.insert(out.positions.end(), {pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]});
      }
      out.indices.push_back(compact[i]);
    }
  }
  return out;
}

}  // namespace data_tools::import_detail::gltf
