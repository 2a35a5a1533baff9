// The GLFW viewer (see viewer.hpp). OpenGL through libepoxy; GLFW is included
// after epoxy with GLFW_INCLUDE_NONE (docs/architecture.md §8 pitfall). The image is shown
// with a blit from a texture-backed framebuffer (no shaders needed): 1:1
// pixels, rows flipped (images are row 0 = top, GL row 0 = bottom).
#include <client/viewer.hpp>

#include <client/shade.hpp>

#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>
#include <vgr/format/png.hpp>

#include <glm/glm.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>

namespace client {

namespace {

using Clock = std::chrono::steady_clock;

const char* const kKernels[] = {"grid", "exact-image", "random", "halton", "directed", "xray", "xray-back",
                                "groundtruth"};

struct GlfwSession {  // glfwInit/glfwTerminate, RAII
  GlfwSession() {
    if (!glfwInit()) throw Error(Error::Kind::Usage, "viewer: cannot initialise GLFW (no display? try xvfb-run -a)");
  }
  ~GlfwSession() { glfwTerminate(); }
};

struct WindowDeleter {
  void operator()(GLFWwindow* w) const { glfwDestroyWindow(w); }
};

// Texture + framebuffer holding the last image; GL objects of the window's
// context (destroyed on the viewer thread before the window).
struct ImageTarget {
  GLuint tex = 0, fbo = 0;
  int width = 0, height = 0;
  ~ImageTarget() {
    if (fbo) glDeleteFramebuffers(1, &fbo);
    if (tex) glDeleteTextures(1, &tex);
  }
  void upload(const std::vector<uint8_t>& rgba, int w, int h) {
    if (w != width || h != height) {
      if (fbo) glDeleteFramebuffers(1, &fbo);
      if (tex) glDeleteTextures(1, &tex);
      glCreateTextures(GL_TEXTURE_2D, 1, &tex);
      glTextureStorage2D(tex, 1, GL_RGBA8, w, h);
      glCreateFramebuffers(1, &fbo);
      glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, tex, 0);
      width = w;
      height = h;
    }
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage2D(tex, 0, 0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  }
};

struct Fly {  // camera state for fly navigation
  glm::vec3 pos, fwd, up;
  float dist;
};

Fly fly_from(const protocol::CameraMsg& c) {
  glm::vec3 p(c.position[0], c.position[1], c.position[2]), t(c.target[0], c.target[1], c.target[2]);
  glm::vec3 up(c.up[0], c.up[1], c.up[2]);
  return {p, glm::normalize(t - p), glm::normalize(up), glm::length(t - p)};
}

void apply(const Fly& f, protocol::CameraMsg& c) {
  const glm::vec3 t = f.pos + f.fwd * f.dist;
  c.position = {f.pos.x, f.pos.y, f.pos.z};
  c.target = {t.x, t.y, t.z};
  c.up = {f.up.x, f.up.y, f.up.z};
}

void screenshot(const std::string& path, int w, int h) {
  std::vector<uint8_t> px(size_t(w) * size_t(h) * 4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  glReadBuffer(GL_BACK);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  try {
    vgr::write_png(path, px, w, h, vgr::RowOrder::BottomUp);  // GL row 0 = bottom
  } catch (const std::exception& e) {
    throw Error(Error::Kind::Io, path + ": screenshot write failed: " + e.what());
  }
  std::fprintf(stderr, "viewer: screenshot %s (%dx%d)\n", path.c_str(), w, h);
}

// The answer's colour PNG (legend included) as RGBA, shaded with the
// visible normals when the depth came with it.
std::vector<uint8_t> shaded_rgba(const RenderOutput& o, const protocol::CameraMsg& camera, bool shade, int& w,
                                 int& h) {
  int n = 0;
  std::unique_ptr<uint8_t, void (*)(void*)> px(
      stbi_load_from_memory(o.color.bytes.data(), int(o.color.bytes.size()), &w, &h, &n, 4), stbi_image_free);
  if (!px) throw Error(Error::Kind::Io, "viewer: colour image from the server is not a PNG");
  std::vector<uint8_t> rgba(px.get(), px.get() + size_t(w) * h * 4);
  if (shade && !o.depth.empty() && o.depth.width == camera.width && o.depth.height == camera.height && w == camera.width &&
      h >= camera.height)
    shade_lambert(rgba, h, o.depth.pixels, camera);
  return rgba;
}

}  // namespace

void run_viewer(Client& client, const ViewerOptions& opt) {
  protocol::RenderRequest req = opt.request;
  // The first image before the window: its PNG height (legend rows below
  // the image) sizes the window.
  // The shaded view (client/shade.hpp) needs the visible depth: protocol
  // version 2; a version-1 server gives the flat colour map.
  if (opt.shade && client.welcome().version >= 2) req.outputs |= protocol::kOutDepth;
  RenderOutput first = client.render(req);
  int first_w = 0, first_h = 0;
  std::vector<uint8_t> first_px = shaded_rgba(first, req.camera, opt.shade, first_w, first_h);
  GlfwSession glfw;
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 5);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  glfwWindowHint(GLFW_DOUBLEBUFFER, GLFW_TRUE);
  std::unique_ptr<GLFWwindow, WindowDeleter> win(glfwCreateWindow(first_w, first_h, "ssdf viewer", nullptr, nullptr));
  if (!win) throw Error(Error::Kind::Usage, "viewer: cannot open a window with an OpenGL 4.5 core context");
  glfwMakeContextCurrent(win.get());
  glfwSwapInterval(1);
  {
    ImageTarget image;
    Fly fly = fly_from(req.camera);
    uint64_t generation = 1, shown_generation = 0;  // camera/parameter state counter
    std::map<uint64_t, uint64_t> in_flight;           // request id -> generation
    int refinements = 0, kernel_index = 0;
    for (int k = 0; k < 8; ++k)
      if (req.kernel == kKernels[k]) kernel_index = k;
    Image<float> dist = std::move(first.distance);
    Image<uint32_t> nearest = std::move(first.nearest_id);
    image.upload(std::move(first_px), first_w, first_h);
    shown_generation = generation;
    int shown = 1;
    auto last_change = Clock::now();
    auto last_frame = Clock::now();
    double mx = 0, my = 0;
    bool dragging = false;
    bool key_down[GLFW_KEY_LAST + 1] = {};
    auto pressed = [&](int key) {  // edge-triggered
      const bool now = glfwGetKey(win.get(), key) == GLFW_PRESS;
      const bool edge = now && !key_down[key];
      key_down[key] = now;
      return edge;
    };
    auto name_of = [&](uint32_t id) -> std::string {
      for (const auto& o : opt.objects)
        if (o.id == id) return o.name;
      return "#" + std::to_string(id);
    };
    int screenshots = 0;
    while (!glfwWindowShouldClose(win.get())) {
      glfwPollEvents();
      const auto now = Clock::now();
      const float dt = std::chrono::duration<float>(now - last_frame).count();
      last_frame = now;
      bool changed = false;
      // Fly navigation.
      const glm::vec3 right = glm::normalize(glm::cross(fly.fwd, fly.up));
      glm::vec3 move(0.0f);
      if (glfwGetKey(win.get(), GLFW_KEY_W) == GLFW_PRESS) move += fly.fwd;
      if (glfwGetKey(win.get(), GLFW_KEY_S) == GLFW_PRESS) move -= fly.fwd;
      if (glfwGetKey(win.get(), GLFW_KEY_D) == GLFW_PRESS) move += right;
      if (glfwGetKey(win.get(), GLFW_KEY_A) == GLFW_PRESS) move -= right;
      if (glfwGetKey(win.get(), GLFW_KEY_E) == GLFW_PRESS) move += fly.up;
      if (glfwGetKey(win.get(), GLFW_KEY_Q) == GLFW_PRESS) move -= fly.up;
      if (glm::length(move) > 0.0f) {
        fly.pos += glm::normalize(move) * float(opt.move_speed) * std::min(dt, 0.1f);
        changed = true;
      }
      double cx, cy;
      glfwGetCursorPos(win.get(), &cx, &cy);
      const bool lmb = glfwGetMouseButton(win.get(), GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
      if (lmb && dragging && (cx != mx || cy != my)) {
        const float yaw = float(cx - mx) * -0.004f, pitch = float(cy - my) * -0.004f;
        glm::vec3 f = fly.fwd;
        // Yaw about the up axis, pitch about the right axis (Rodrigues).
        auto rot = [](glm::vec3 v, glm::vec3 axis, float a) {
          axis = glm::normalize(axis);
          return v * std::cos(a) + glm::cross(axis, v) * std::sin(a) + axis * glm::dot(axis, v) * (1 - std::cos(a));
        };
        f = rot(f, fly.up, yaw);
        glm::vec3 f2 = rot(f, glm::cross(f, fly.up), pitch);
        if (std::abs(glm::dot(glm::normalize(f2), fly.up)) < 0.99f) f = f2;
        fly.fwd = glm::normalize(f);
        changed = true;
      }
      dragging = lmb;
      mx = cx;
      my = cy;
      // Parameter keys.
      if (pressed(GLFW_KEY_K)) {
        kernel_index = (kernel_index + 1) % 8;
        req.kernel = kKernels[kernel_index];
        changed = true;
      }
      if (pressed(GLFW_KEY_RIGHT_BRACKET)) req.samples = std::min(req.samples * 2, 4096), changed = true;
      if (pressed(GLFW_KEY_LEFT_BRACKET)) req.samples = std::max(req.samples / 2, 1), changed = true;
      if (pressed(GLFW_KEY_R)) req.radius_m *= 1.25f, changed = true;
      if (pressed(GLFW_KEY_F)) req.radius_m = std::max(req.radius_m / 1.25f, 1e-3f), changed = true;
      if (pressed(GLFW_KEY_T)) req.threshold_m += 0.01f, changed = true;
      if (pressed(GLFW_KEY_G)) req.threshold_m = std::max(req.threshold_m - 0.01f, 0.0f), changed = true;
      if (pressed(GLFW_KEY_ESCAPE)) glfwSetWindowShouldClose(win.get(), GLFW_TRUE);
      if (changed) {
        ++generation;
        refinements = 0;
        last_change = now;
      }
      apply(fly, req.camera);

      // Requests: a new camera at once (at most two in flight: the server
      // supersedes the queued one); refinement once the camera rests.
      const bool current_in_flight = [&] {
        for (const auto& [id, g] : in_flight)
          if (g == generation) return true;
        return false;
      }();
      if (!current_in_flight && in_flight.size() < 2) {
        if (shown_generation != generation) {
          protocol::RenderRequest r = req;
          r.refine = false;
          in_flight[client.submit_render(r)] = generation;
        } else if (refinements < opt.refine_rounds && now - last_change > std::chrono::milliseconds(250) &&
                   opt.frames == 0) {
          protocol::RenderRequest r = req;
          r.refine = true;
          in_flight[client.submit_render(r)] = generation;
          ++refinements;
        }
      }
      // Answers.
      while (auto a = client.poll(in_flight.empty() ? 0 : 5)) {
        const uint64_t g = in_flight.count(a->request_id) ? in_flight[a->request_id] : 0;
        in_flight.erase(a->request_id);
        if (!a->ok()) {
          const Error& e = std::get<Error>(a->result);
          if (e.code() != protocol::ErrorCode::Superseded) std::fprintf(stderr, "viewer: %s\n", e.what());
          if (e.code() != protocol::ErrorCode::Superseded && opt.frames > 0) throw e;
          continue;
        }
        RenderOutput& o = std::get<RenderOutput>(a->result);
        int w = 0, h = 0;
        std::vector<uint8_t> px = shaded_rgba(o, req.camera, opt.shade, w, h);
        if (h != image.height || w != image.width) glfwSetWindowSize(win.get(), w, h);
        image.upload(std::move(px), w, h);
        dist = std::move(o.distance);
        nearest = std::move(o.nearest_id);
        shown_generation = std::max(shown_generation, g);
        ++shown;
      }
      // Draw.
      int fbw, fbh;
      glfwGetFramebufferSize(win.get(), &fbw, &fbh);
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
      glViewport(0, 0, fbw, fbh);
      glClearColor(0.1f, 0.1f, 0.1f, 1.0f);
      glClear(GL_COLOR_BUFFER_BIT);
      if (image.fbo) {
        // Image row 0 (top) goes to the top of the window: flip in the blit.
        glBlitNamedFramebuffer(image.fbo, 0, 0, 0, image.width, image.height, 0, fbh, image.width,
                               fbh - image.height, GL_COLOR_BUFFER_BIT, GL_NEAREST);
      }
      // Hover read-out in the title.
      char title[512];
      const int px = int(cx), py = int(cy);
      std::string hover = "";
      if (!dist.empty() && px >= 0 && py >= 0 && px < dist.width && py < dist.height) {
        const float d = dist.at(px, py);
        char b[256];
        if (std::isnan(d)) std::snprintf(b, sizeof b, " | (%d,%d) no surface", px, py);
        else if (std::isinf(d)) std::snprintf(b, sizeof b, " | (%d,%d) clear (>= D)", px, py);
        else
          std::snprintf(b, sizeof b, " | (%d,%d) %.1f mm to %s", px, py, d * 1000.0f,
                        name_of(nearest.empty() ? 0 : nearest.at(px, py)).c_str());
        hover = b;
      }
      std::snprintf(title, sizeof title, "ssdf viewer - %s, %d spp, D %.3f m, threshold %.0f mm%s%s",
                    req.kernel.c_str(), req.samples, req.radius_m, req.threshold_m * 1000.0f,
                    refinements ? (" (refined x" + std::to_string(refinements) + ")").c_str() : "", hover.c_str());
      glfwSetWindowTitle(win.get(), title);
      if (pressed(GLFW_KEY_P) && image.fbo) {
        char name[64];
        std::snprintf(name, sizeof name, "/ssdf-screenshot-%03d.png", screenshots++);
        screenshot(opt.screenshot_dir + name, fbw, fbh);
      }
      if (opt.frames > 0 && shown >= opt.frames && in_flight.empty() && image.height == fbh) {
        if (!opt.screenshot.empty()) screenshot(opt.screenshot, fbw, fbh);
        glfwSetWindowShouldClose(win.get(), GLFW_TRUE);
      }
      glfwSwapBuffers(win.get());
      // Scripted mode: keep requesting until enough frames were shown.
      if (opt.frames > 0 && shown < opt.frames && in_flight.empty() && shown_generation == generation) ++generation;
    }
    // Drop answers still in flight: the server finishes them, we close.
  }
}

}  // namespace client
