// ssdf/gpu_mesh.hpp — triangle meshes on the GPU and the draw list the
// A-buffer passes replay (identical order every pass: stencil routing needs it).
#pragma once

#include <ssdf/gl.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace ssdf {

// Positions (vec3, attribute location 0) + uint32 triangle indices.
// Render thread only.
class GpuMesh {
 public:
  GpuMesh() = default;
  GpuMesh(std::span<const float> positions, std::span<const uint32_t> indices);
  // Replaces the positions in place (deformable objects; same vertex count).
  void update_positions(std::span<const float> positions);
  void draw() const;  // glDrawElements of every triangle; VAO bound inside
  uint32_t triangle_count() const { return index_count_ / 3; }
  // For vertex pulling (the A-buffer reads both as SSBOs, see shaders/visible.vert):
  // tightly packed xyz floats, and uint32 indices (index_count() of them).
  GLuint position_buffer() const { return vbo_.id(); }
  GLuint index_buffer() const { return ibo_.id(); }
  uint32_t index_count() const { return index_count_; }
  size_t gpu_bytes() const { return bytes_; }
  explicit operator bool() const { return bool(vao_); }

 private:
  gl::VertexArray vao_;
  gl::Buffer vbo_, ibo_;
  uint32_t index_count_ = 0, vertex_count_ = 0;
  size_t bytes_ = 0;
};

struct DrawItem {
  const GpuMesh* mesh = nullptr;
  uint32_t object_id = 0;        // 1..2^31-1
  glm::mat4 model{1.0f};         // object -> world
};

using DrawList = std::span<const DrawItem>;

}  // namespace ssdf
