// ssdf/gl_context.hpp — headless OpenGL 4.5 core context through EGL.
//
// Platform choice at start-up (docs/architecture.md §8): the EGL device platform
// (EGL_EXT_platform_device) when a non-software device is present (NVIDIA),
// else Mesa's surfaceless platform (llvmpipe here). SSDF_EGL_PLATFORM=
// surfaceless|device forces one. No window, no display server.
//
// Thread affinity: the context is current on the thread that created it; all
// GL objects must be created and destroyed on that thread (the render thread).
#pragma once

#include <string>

namespace ssdf {

struct GlLimits {
  int max_samples = 0;                  // GL_MAX_SAMPLES
  long long max_ssbo_block_bytes = 0;   // GL_MAX_SHADER_STORAGE_BLOCK_SIZE
  int max_ssbo_bindings = 0;            // GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS
  int max_compute_shared_bytes = 0;     // GL_MAX_COMPUTE_SHARED_MEMORY_SIZE
  int max_work_groups[3] = {0, 0, 0};   // GL_MAX_COMPUTE_WORK_GROUP_COUNT
  int max_texture_size = 0;
};

class GlContext {
 public:
  // Creates and makes current a 4.5 core context. Throws std::runtime_error
  // naming the EGL call that failed.
  GlContext();
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;
  GlContext(GlContext&& other) noexcept;
  GlContext& operator=(GlContext&& other) noexcept;
  explicit operator bool() const { return context_ != nullptr; }

  const std::string& renderer() const { return renderer_; }  // GL_RENDERER
  const std::string& version() const { return version_; }    // GL_VERSION
  const std::string& platform() const { return platform_; }  // "surfaceless" or "device"
  const GlLimits& limits() const { return limits_; }
  bool is_software() const;  // llvmpipe / softpipe

 private:
  void release() noexcept;
  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  std::string renderer_, version_, platform_;
  GlLimits limits_;
};

}  // namespace ssdf
