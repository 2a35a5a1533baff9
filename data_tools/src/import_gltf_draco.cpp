// KHR_draco_mesh_compression (extension README: the primitive's accessors
// carry no bufferView; the Draco bufferView holds the mesh, attributes are
// found by Draco unique id), decoded with libdraco after checking every
// reference (tinygltf's own Draco path is not built: import_tinygltf.cpp).
#include "import_gltf_internal.hpp"

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>

#include <memory>

namespace data_tools::import_detail::gltf {

namespace {

int value_int(const tinygltf::Value& v, bool& ok) {
  ok = false;
  if (v.IsInt()) { ok = true; return v.Get<int>(); }
  if (v.IsNumber()) {
    double d = v.GetNumberAsDouble();
    if (d == std::floor(d) && d >= 0 && d < 2147483647.0) { ok = true; return int(d); }
  }
  return -1;
}

}  // namespace

void decode_draco(const Ctx& c, const std::string& where, const tinygltf::Value& ext, std::vector<float>& positions,
                  std::vector<uint32_t>& triangles) {
  bool ok = false;
  if (!ext.IsObject()) fail(c.file, where + ": KHR_draco_mesh_compression is not an object");
  const int view = value_int(ext.Get("bufferView"), ok);
  if (!ok) fail(c.file, where + ": KHR_draco_mesh_compression has no integer bufferView");
  const tinygltf::Value& attrs = ext.Get("attributes");
  if (!attrs.IsObject() || !attrs.Has("POSITION"))
    fail(c.file, where + ": KHR_draco_mesh_compression names no POSITION attribute");
  const int unique_id = value_int(attrs.Get("POSITION"), ok);
  if (!ok) fail(c.file, where + ": KHR_draco_mesh_compression POSITION id is not a non-negative integer");
  size_t stride = 0;
  const size_t len = (view >= 0 && size_t(view) < c.model.bufferViews.size()) ? c.model.bufferViews[size_t(view)].byteLength : 0;
  if (len == 0) {
    // checked_elements names a missing view; an empty one is named here.
    (void)checked_elements(c, where + " (Draco)", view, 0, 0, 1, false, stride);
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + " is empty");
  }
  const uint8_t* p = checked_elements(c, where + " (Draco)", view, 0, len, 1, false, stride);

  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(p), len);
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok() || type.value() != draco::TRIANGULAR_MESH)
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + " is not a Draco triangle mesh");
  draco::Decoder decoder;
  auto result = decoder.DecodeMeshFromBuffer(&buffer);
  if (!result.ok())
    fail(c.file, where + ": Draco bufferView " + std::to_string(view) + ": " + result.status().error_msg_string());
  std::unique_ptr<draco::Mesh> mesh = std::move(result).value();
  const draco::PointAttribute* pos = mesh->GetAttributeByUniqueId(static_cast<uint32_t>(unique_id));
  if (!pos) fail(c.file, where + ": Draco data has no attribute with unique id " + std::to_string(unique_id));
  if (pos->num_components() != 3)
    fail(c.file, where + ": Draco POSITION has " + std::to_string(int(pos->num_components())) + " components");
  const uint32_t nv = mesh->num_points();
  positions.resize(size_t(nv) * 3);
  for (uint32_t v = 0; v < nv; ++v) {
    float* q = &positions[size_t(v) * 3];
    if (!pos->ConvertValue<float, 3>(pos->mapped_index(draco::PointIndex(v)), q))
      fail(c.file, where + ": Draco POSITION of vertex " + std::to_string(v) + " cannot be read as float");
  }
  const uint32_t nf = mesh->num_faces();
  triangles.resize(size_t(nf) * 3);
  for (uint32_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = mesh->face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      const uint32_t idx = face[k].value();
      if (idx >= nv)
        fail(c.file, where + ": Draco face " + std::to_string(f) + " index " + std::to_string(idx) +
                         " out of range (" + std::to_string(nv) + " vertices)");
      triangles[size_t(f) * 3 + k] = idx;
    }
  }
}

}  // namespace data_tools::import_detail::gltf
