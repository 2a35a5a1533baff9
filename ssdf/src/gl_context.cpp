#include <ssdf/gl_context.hpp>

#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <utility>
#include <vector>

namespace ssdf {

namespace {

[[noreturn]] void egl_fail(const char* call) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%s failed (EGL error 0x%04x)", call, static_cast<unsigned>(eglGetError()));
  throw std::runtime_error(buf);
}

bool has_extension(const char* list, const char* name) {
  if (!list) return false;
  size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)); p += n)
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

// Returns an initialised display on the preferred platform.
EGLDisplay open_display(std::string& platform) {
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  const char* forced = std::getenv("SSDF_EGL_PLATFORM");
  std::string want = forced ? forced : "";

  if (want != "surfaceless" && has_extension(client_ext, "EGL_EXT_platform_device")) {
    EGLint count = 0;
    EGLDeviceEXT devices[16];
    if (eglQueryDevicesEXT(16, devices, &count)) {
      for (EGLint i = 0; i < count; ++i) {
        const char* dev_ext = eglQueryDeviceStringEXT(devices[i], EGL_EXTENSIONS);
        // Mesa's software device advertises EGL_MESA_device_software; a real
        // GPU (NVIDIA) does not. Skip software devices unless forced.
        if (want != "device" && has_extension(dev_ext, "EGL_MESA_device_software")) continue;
        EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (d != EGL_NO_DISPLAY && eglInitialize(d, nullptr, nullptr)) {
          platform = "device";
          return d;
        }
      }
    }
    if (want == "device") throw std::runtime_error("SSDF_EGL_PLATFORM=device but no EGL device could be initialised");
  }
  if (!has_extension(client_ext, "EGL_MESA_platform_surfaceless"))
    throw std::runtime_error("EGL has neither a usable device nor EGL_MESA_platform_surfaceless");
  EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (d == EGL_NO_DISPLAY) egl_fail("eglGetPlatformDisplayEXT(surfaceless)");
  if (!eglInitialize(d, nullptr, nullptr)) egl_fail("eglInitialize(surfaceless)");
  platform = "surfaceless";
  return d;
}

}  // namespace

GlContext::GlContext() {
  EGLDisplay display = open_display(platform_);
  display_ = display;
  if (!eglBindAPI(EGL_OPENGL_API)) {
    release();
    egl_fail("eglBindAPI(EGL_OPENGL_API)");
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint num_configs = 0;
  bool have_config = eglChooseConfig(display, config_attribs, &config, 1, &num_configs) && num_configs > 0;
  const char* dpy_ext = eglQueryString(display, EGL_EXTENSIONS);
  if (!have_config && !has_extension(dpy_ext, "EGL_KHR_no_config_context")) {
    release();
    egl_fail("eglChooseConfig");
  }
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                                EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext ctx = eglCreateContext(display, have_config ? config : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, ctx_attribs);
  if (ctx == EGL_NO_CONTEXT) {
    release();
    egl_fail("eglCreateContext(OpenGL 4.5 core)");
  }
  context_ = ctx;
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    release();
    egl_fail("eglMakeCurrent(surfaceless)");
  }
  renderer_ = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  version_ = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  if (epoxy_gl_version() < 45) {
    std::string v = version_;
    release();
    throw std::runtime_error("OpenGL 4.5 core required, driver gives " + v);
  }
  GLint64 ssbo = 0;
  glGetIntegerv(GL_MAX_SAMPLES, &limits_.max_samples);
  glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &ssbo);
  limits_.max_ssbo_block_bytes = ssbo;
  glGetIntegerv(GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS, &limits_.max_ssbo_bindings);
  glGetIntegerv(GL_MAX_COMPUTE_SHARED_MEMORY_SIZE, &limits_.max_compute_shared_bytes);
  for (GLuint i = 0; i < 3; ++i) glGetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_COUNT, i, &limits_.max_work_groups[i]);
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &limits_.max_texture_size);
}

GlContext::~GlContext() { release(); }

GlContext::GlContext(GlContext&& o) noexcept
    : display_(std::exchange(o.display_, nullptr)),
      context_(std::exchange(o.context_, nullptr)),
      renderer_(std::move(o.renderer_)),
      version_(std::move(o.version_)),
      platform_(std::move(o.platform_)),
      limits_(o.limits_) {}

GlContext& GlContext::operator=(GlContext&& o) noexcept {
  if (this != &o) {
    release();
    display_ = std::exchange(o.display_, nullptr);
    context_ = std::exchange(o.context_, nullptr);
    renderer_ = std::move(o.renderer_);
    version_ = std::move(o.version_);
    platform_ = std::move(o.platform_);
    limits_ = o.limits_;
  }
  return *this;
}

void GlContext::release() noexcept {
  if (display_) {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_) eglDestroyContext(display_, context_);
    eglTerminate(display_);
  }
  display_ = nullptr;
  context_ = nullptr;
}

bool GlContext::is_software() const {
  return renderer_.find("llvmpipe") != std::string::npos || renderer_.find("softpipe") != std::string::npos;
}

}  // namespace ssdf
