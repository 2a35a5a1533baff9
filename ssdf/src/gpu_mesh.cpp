// GpuMesh (ssdf/gpu_mesh.hpp): positions at attribute 0, uint32 indices, one
// VAO with DSA state (GL 4.5), so draw() binds nothing but the VAO.
#include <ssdf/gpu_mesh.hpp>

#include <stdexcept>
#include <string>

namespace ssdf {

GpuMesh::GpuMesh(std::span<const float> positions, std::span<const uint32_t> indices) {
  if (positions.size() % 3 != 0)
    throw std::invalid_argument("GpuMesh: positions hold " + std::to_string(positions.size()) +
                                " floats, not a multiple of 3");
  if (indices.size() % 3 != 0)
    throw std::invalid_argument("GpuMesh: " + std::to_string(indices.size()) + " indices, not a multiple of 3");
  vertex_count_ = uint32_t(positions.size() / 3);
  index_count_ = uint32_t(indices.size());
  for (size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= vertex_count_)
      throw std::invalid_argument("GpuMesh: index " + std::to_string(i) + " = " + std::to_string(indices[i]) +
                                  " out of range (" + std::to_string(vertex_count_) + " vertices)");
  // DYNAMIC_STORAGE: update_positions() rewrites the vertices in place.
  vbo_ = gl::make_buffer(GLsizeiptr(positions.size_bytes()), positions.data(), GL_DYNAMIC_STORAGE_BIT);
  ibo_ = gl::make_buffer(GLsizeiptr(indices.size_bytes()), indices.data(), 0);
  vao_ = gl::make_vertex_array();
  glVertexArrayVertexBuffer(vao_.id(), 0, vbo_.id(), 0, 3 * sizeof(float));
  glVertexArrayAttribFormat(vao_.id(), 0, 3, GL_FLOAT, GL_FALSE, 0);
  glVertexArrayAttribBinding(vao_.id(), 0, 0);
  glEnableVertexArrayAttrib(vao_.id(), 0);
  glVertexArrayElementBuffer(vao_.id(), ibo_.id());
  bytes_ = positions.size_bytes() + indices.size_bytes();
  gl::check_error("GpuMesh upload");
}

void GpuMesh::update_positions(std::span<const float> positions) {
  if (!vao_) throw std::logic_error("GpuMesh::update_positions on an empty mesh");
  if (positions.size() != size_t(vertex_count_) * 3)
    throw std::invalid_argument("GpuMesh::update_positions: " + std::to_string(positions.size()) +
                                " floats, the mesh has " + std::to_string(vertex_count_) + " vertices");
  glNamedBufferSubData(vbo_.id(), 0, GLsizeiptr(positions.size_bytes()), positions.data());
}

void GpuMesh::draw() const {
  if (!vao_ || index_count_ == 0) return;
  glBindVertexArray(vao_.id());
  glDrawElements(GL_TRIANGLES, GLsizei(index_count_), GL_UNSIGNED_INT, nullptr);
}

}  // namespace ssdf
