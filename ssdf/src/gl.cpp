#include <ssdf/gl.hpp>

#include "ssdf_embedded.hpp"

#include <cstdio>
#include <vector>

namespace ssdf::gl {

Buffer make_buffer() {
  GLuint id = 0;
  glCreateBuffers(1, &id);
  return Buffer(id);
}

Buffer make_buffer(GLsizeiptr bytes, const void* data, GLbitfield flags) {
  Buffer b = make_buffer();
  glNamedBufferStorage(b.id(), bytes > 0 ? bytes : 4, data, flags);
  return b;
}

Texture make_texture(GLenum target) {
  GLuint id = 0;
  glCreateTextures(target, 1, &id);
  return Texture(id);
}

Framebuffer make_framebuffer() {
  GLuint id = 0;
  glCreateFramebuffers(1, &id);
  return Framebuffer(id);
}

Renderbuffer make_renderbuffer() {
  GLuint id = 0;
  glCreateRenderbuffers(1, &id);
  return Renderbuffer(id);
}

VertexArray make_vertex_array() {
  GLuint id = 0;
  glCreateVertexArrays(1, &id);
  return VertexArray(id);
}

Query make_query(GLenum target) {
  GLuint id = 0;
  glCreateQueries(target, 1, &id);
  return Query(id);
}

namespace {

const char* stage_name(GLenum type) {
  switch (type) {
    case GL_VERTEX_SHADER: return "vertex";
    case GL_FRAGMENT_SHADER: return "fragment";
    case GL_GEOMETRY_SHADER: return "geometry";
    case GL_COMPUTE_SHADER: return "compute";
    default: return "shader";
  }
}

// The version line, the shader interface (ssdf/shader_interface.hpp as
// generated #defines: every binding, unit and shared constant), the
// program's own defines, then its sources. cmake/GlslAssembleScript.cmake
// assembles the build-time validation's copy the same way.
std::string assemble(const std::vector<std::string_view>& sources, std::string_view defines) {
  std::string s = "#version 450 core\n";
  s += shaders::shader_interface_glsl;
  s += defines;
  s += "\n";
  for (std::string_view src : sources) {
    s += src;
    s += "\n";
  }
  return s;
}

}  // namespace

Program::Program(std::string name, std::span<const Stage> stages, std::string_view defines) : name_(std::move(name)) {
  ProgramHandle program(glCreateProgram());
  std::vector<GLuint> shaders;
  auto cleanup = [&] {
    for (GLuint s : shaders) glDeleteShader(s);
  };
  for (const Stage& st : stages) {
    GLuint sh = glCreateShader(st.type);
    shaders.push_back(sh);
    std::string text = assemble(st.sources, defines);
    const char* src = text.c_str();
    glShaderSource(sh, 1, &src, nullptr);
    glCompileShader(sh);
    GLint ok = 0;
    glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      GLint len = 0;
      glGetShaderiv(sh, GL_INFO_LOG_LENGTH, &len);
      std::string log(size_t(std::max(len, 1)), '\0');
      glGetShaderInfoLog(sh, len, nullptr, log.data());
      cleanup();
      throw std::runtime_error(name_ + ": " + stage_name(st.type) + " compile failed:\n" + log);
    }
    glAttachShader(program.id(), sh);
  }
  glLinkProgram(program.id());
  cleanup();
  GLint ok = 0;
  glGetProgramiv(program.id(), GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetProgramiv(program.id(), GL_INFO_LOG_LENGTH, &len);
    std::string log(size_t(std::max(len, 1)), '\0');
    glGetProgramInfoLog(program.id(), len, nullptr, log.data());
    throw std::runtime_error(name_ + ": link failed:\n" + log);
  }
  handle_ = std::move(program);
}

Program Program::compute(std::string name, std::vector<std::string_view> sources, std::string_view defines) {
  Stage st[] = {{GL_COMPUTE_SHADER, std::move(sources)}};
  return Program(std::move(name), st, defines);
}

Program Program::graphics(std::string name, std::vector<std::string_view> vertex,
                          std::vector<std::string_view> fragment, std::string_view defines) {
  Stage st[] = {{GL_VERTEX_SHADER, std::move(vertex)}, {GL_FRAGMENT_SHADER, std::move(fragment)}};
  return Program(std::move(name), st, defines);
}

void check_error(const char* what) {
  GLenum e = glGetError();
  if (e != GL_NO_ERROR) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s: GL error 0x%04x", what, static_cast<unsigned>(e));
    throw std::runtime_error(buf);
  }
}

}  // namespace ssdf::gl
