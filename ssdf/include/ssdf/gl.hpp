// ssdf/gl.hpp — move-only RAII handles for GL objects and shader programs.
//
// Every handle: copy deleted, move clears the source, explicit operator bool
// (CONTRIBUTING.md). Thread affinity: create, use and destroy on the thread whose
// GL context is current (the render thread); destroying after the context is
// gone is undefined.
#pragma once

#include <epoxy/gl.h>

#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace ssdf::gl {

template <void (*Delete)(GLuint)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(GLuint id) : id_(id) {}
  ~Handle() { reset(); }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, 0);
    }
    return *this;
  }
  GLuint id() const { return id_; }
  explicit operator bool() const { return id_ != 0; }
  void reset() noexcept {
    if (id_) Delete(id_);
    id_ = 0;
  }

 private:
  GLuint id_ = 0;
};

namespace detail {
inline void delete_buffer(GLuint id) { glDeleteBuffers(1, &id); }
inline void delete_texture(GLuint id) { glDeleteTextures(1, &id); }
inline void delete_framebuffer(GLuint id) { glDeleteFramebuffers(1, &id); }
inline void delete_renderbuffer(GLuint id) { glDeleteRenderbuffers(1, &id); }
inline void delete_vertex_array(GLuint id) { glDeleteVertexArrays(1, &id); }
inline void delete_query(GLuint id) { glDeleteQueries(1, &id); }
inline void delete_program(GLuint id) { glDeleteProgram(id); }
}  // namespace detail

using Buffer = Handle<detail::delete_buffer>;
using Texture = Handle<detail::delete_texture>;
using Framebuffer = Handle<detail::delete_framebuffer>;
using Renderbuffer = Handle<detail::delete_renderbuffer>;
using VertexArray = Handle<detail::delete_vertex_array>;
using Query = Handle<detail::delete_query>;
using ProgramHandle = Handle<detail::delete_program>;

Buffer make_buffer();
// Immutable-size buffer (glNamedBufferStorage); data may be null.
Buffer make_buffer(GLsizeiptr bytes, const void* data, GLbitfield flags = GL_DYNAMIC_STORAGE_BIT);
Texture make_texture(GLenum target);
Framebuffer make_framebuffer();
Renderbuffer make_renderbuffer();
VertexArray make_vertex_array();
Query make_query(GLenum target);

// A linked program. Shader files (ssdf/shaders/) carry no #version line: the
// builder emits "#version 450 core", then `defines`, then the stage's sources
// in order (shared snippets such as common.glsl first), so snippets are
// included by listing them. Throws std::runtime_error("<name>: <stage>
// compile failed:\n<info log>") or "<name>: link failed:\n<log>".
class Program {
 public:
  struct Stage {
    GLenum type;                                  // GL_VERTEX_SHADER, GL_COMPUTE_SHADER, ...
    std::vector<std::string_view> sources;        // embedded at build time (cmake/Embed.cmake)
  };
  Program() = default;
  Program(std::string name, std::span<const Stage> stages, std::string_view defines = {});
  static Program compute(std::string name, std::vector<std::string_view> sources, std::string_view defines = {});
  static Program graphics(std::string name, std::vector<std::string_view> vertex,
                          std::vector<std::string_view> fragment, std::string_view defines = {});

  GLuint id() const { return handle_.id(); }
  explicit operator bool() const { return bool(handle_); }
  const std::string& name() const { return name_; }
  void use() const { glUseProgram(handle_.id()); }
  // -1 when the uniform is absent or optimised out (GL ignores -1 on set).
  GLint uniform(const char* name) const { return glGetUniformLocation(handle_.id(), name); }

 private:
  ProgramHandle handle_;
  std::string name_;
};

// Throws std::runtime_error("<what>: GL error 0x....") if glGetError() reports one.
void check_error(const char* what);

}  // namespace ssdf::gl
