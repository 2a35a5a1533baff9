// Draco encode/decode of one chunk: the only translation unit that talks to
// Draco's mesh API.
#include <vgr/format/package.hpp>

#include <draco/compression/decode.h>
#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>

#include <cmath>

namespace vgr {

std::vector<uint8_t> encode_chunk(const ChunkMesh& in, int position_bits, int encode_speed, int decode_speed) {
  const size_t nv = in.vertex_count();
  const size_t nt = in.triangle_count();
  draco::Mesh mesh;
  mesh.set_num_points(static_cast<uint32_t>(nv));
  draco::GeometryAttribute ga;
  ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, sizeof(float) * 3, 0);
  const int att_id = mesh.AddAttribute(ga, /*identity_mapping=*/true, static_cast<uint32_t>(nv));
  draco::PointAttribute* att = mesh.attribute(att_id);
  for (size_t v = 0; v < nv; ++v)
    att->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(v)), &in.positions[3 * v]);
  mesh.SetNumFaces(nt);
  for (size_t t = 0; t < nt; ++t) {
    draco::Mesh::Face f{draco::PointIndex(in.indices[3 * t]), draco::PointIndex(in.indices[3 * t + 1]),
                        draco::PointIndex(in.indices[3 * t + 2])};
    mesh.SetFace(draco::FaceIndex(static_cast<uint32_t>(t)), f);
  }

  draco::Encoder encoder;
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, position_bits);
  encoder.SetSpeedOptions(encode_speed, decode_speed);
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeMeshToBuffer(mesh, &buffer);
  if (!status.ok()) throw std::runtime_error(std::string("Draco encode failed: ") + status.error_msg());
  return std::vector<uint8_t>(buffer.data(), buffer.data() + buffer.size());
}

ChunkMesh decode_chunk(std::span<const uint8_t> bytes, const std::string& what) {
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  draco::Decoder decoder;
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok() || type.value() != draco::TRIANGULAR_MESH)
    throw PackageError(what + ": not a Draco triangle mesh (corrupt header)");
  auto result = decoder.DecodeMeshFromBuffer(&buffer);
  if (!result.ok()) throw PackageError(what + ": corrupt Draco data: " + result.status().error_msg_string());
  std::unique_ptr<draco::Mesh> mesh = std::move(result).value();
  const draco::PointAttribute* pos = mesh->GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() != 3) throw PackageError(what + ": no 3-component position attribute");

  ChunkMesh out;
  const uint32_t nv = mesh->num_points();
  out.positions.resize(size_t(nv) * 3);
  for (uint32_t v = 0; v < nv; ++v) {
    float* p = &out.positions[size_t(v) * 3];
    if (!pos->ConvertValue<float, 3>(pos->mapped_index(draco::PointIndex(v)), p))
      throw PackageError(what + ": cannot read position of vertex " + std::to_string(v));
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw PackageError(what + ": vertex " + std::to_string(v) + " is not finite");
  }
  const uint32_t nf = mesh->num_faces();
  out.indices.resize(size_t(nf) * 3);
  for (uint32_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = mesh->face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      uint32_t idx = face[k].value();
      if (idx >= nv)
        throw PackageError(what + ": triangle " + std::to_string(f) + " index " + std::to_string(idx) +
                           " out of range (" + std::to_string(nv) + " vertices)");
      out.indices[size_t(f) * 3 + k] = idx;
    }
  }
  return out;
}

}  // namespace vgr
