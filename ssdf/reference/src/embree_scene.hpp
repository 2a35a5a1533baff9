// embree_scene.hpp — internal to ssdf::reference (groundtruth*.cpp): the
// Embree handles, the scene state GroundTruthScene::Impl wraps, the ray and
// point-query callbacks' contexts, and the primary-ray reconstruction shared
// by the scene build (groundtruth.cpp) and the per-pixel truth
// (groundtruth_render.cpp).
#pragma once

#include <ssdf/reference/embree_handle.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <embree3/rtcore.h>

#include <glm/glm.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace ssdf {
namespace embree_detail {

using embree::Device;
using embree::Scene;
using embree::embree_error_name;
using embree::make_ray;


constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Runs fn(i) for i in [0, n) on up to `threads` TBB workers (0 = all cores),
// in blocks of `grain` items stolen dynamically (rows differ a lot in cost).
// Every fn(i) writes only its own outputs, so the result does not depend on
// the schedule.
template <class Fn>
void parallel_for(size_t n, int threads, size_t grain, Fn&& fn) {
  auto run = [&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, std::max<size_t>(grain, 1)),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t i = r.begin(); i != r.end(); ++i) fn(i);
                      });
  };
  if (threads == 1) {
    for (size_t i = 0; i < n; ++i) fn(i);
  } else if (threads > 1) {
    tbb::task_arena(threads).execute(run);
  } else {
    run();
  }
}

// Halton radical inverse (base 2, 3): the directed kernel's cone directions.
inline float radical_inverse(uint32_t i, uint32_t base) {
  float inv = 1.0f / float(base), f = inv, r = 0.0f;
  while (i > 0) {
    r += f * float(i % base);
    i /= base;
    f *= inv;
  }
  return r;
}

// The scene's state, at namespace scope so the Embree callbacks below can
// name it (GroundTruthScene::Impl is private and simply derives from it).
struct SceneState {
  struct Geom {
    const float* vertices = nullptr;    // world space, owned by Embree (geometry buffer)
    const uint32_t* indices = nullptr;  // 3 per triangle, owned by Embree
    uint32_t triangles = 0;
    uint32_t object_id = 0;
    uint32_t vertex_count = 0;
    bool refittable = false;            // RTC_BUILD_QUALITY_REFIT (dynamic scenes)
  };

  Device device;
  Scene scene;
  std::vector<Geom> geoms;  // index = Embree geomID
  uint64_t triangles = 0;
  bool committed = false;  // the BVH matches the geometry (queries allowed)
  bool built = false;      // committed at least once: no more add_mesh
  bool dynamic = false;    // two-level BVH: update_mesh refits/rebuilds one geometry
  std::mutex error_mutex;
  std::string last_error;

  static void on_error(void* user, RTCError code, const char* str) {
    auto* self = static_cast<SceneState*>(user);
    std::lock_guard<std::mutex> lock(self->error_mutex);
    self->last_error = std::string(embree_error_name(code)) + (str ? std::string(": ") + str : std::string());
  }

  void check(const char* what) {
    RTCError e = rtcGetDeviceError(device.get());
    if (e != RTC_ERROR_NONE) {
      std::lock_guard<std::mutex> lock(error_mutex);
      throw GroundTruthError(std::string("Embree ") + what + " failed: " +
                             (last_error.empty() ? embree_error_name(e) : last_error));
    }
  }

  void triangle(uint32_t geom, uint32_t prim, glm::vec3& a, glm::vec3& b, glm::vec3& c) const {
    const Geom& g = geoms[geom];
    const uint32_t* t = g.indices + 3 * size_t(prim);
    const float* v = g.vertices;
    a = glm::vec3(v[3 * size_t(t[0])], v[3 * size_t(t[0]) + 1], v[3 * size_t(t[0]) + 2]);
    b = glm::vec3(v[3 * size_t(t[1])], v[3 * size_t(t[1]) + 1], v[3 * size_t(t[1]) + 2]);
    c = glm::vec3(v[3 * size_t(t[2])], v[3 * size_t(t[2]) + 1], v[3 * size_t(t[2]) + 2]);
  }

  // Unnormalised face normal in GL's counter-clockwise front-face convention
  // (glFrontFace(GL_CCW)): front-facing for the camera iff dot(n, ray) < 0.
  glm::vec3 face_normal(uint32_t geom, uint32_t prim) const {
    glm::vec3 a, b, c;
    triangle(geom, prim, a, b, c);
    return glm::cross(b - a, c - a);
  }

  // Per-geometry flag: may this geometry be a partner (environment set)?
  // Empty environment => every geometry.
  std::vector<uint8_t> allowed_geoms(std::span<const uint32_t> environment) const {
    std::vector<uint8_t> allowed(geoms.size(), 1);
    if (environment.empty()) return allowed;
    std::vector<uint32_t> env(environment.begin(), environment.end());
    std::sort(env.begin(), env.end());
    for (size_t i = 0; i < geoms.size(); ++i)
      allowed[i] = std::binary_search(env.begin(), env.end(), geoms[i].object_id) ? 1 : 0;
    return allowed;
  }
};



enum class RayAccept { OtherObject, OwnBackFace };

// Embree passes our context pointer through to the context filter function;
// RTCIntersectContext must be the first member so the cast back is valid
// (the pattern of Embree's own tutorials, e.g. tutorials/common "IntersectContext").
struct FilterContext {
  RTCIntersectContext context;
  const SceneState* scene = nullptr;
  RayAccept accept = RayAccept::OtherObject;
  uint32_t object = 0;               // A(x)
  const uint8_t* allowed = nullptr;  // environment flags per geometry
  glm::vec3 dir{0.0f};
};

struct PointQueryState {
  const SceneState* scene = nullptr;
  glm::vec3 p{0.0f};
  uint32_t skip_object = 0;          // 0 = none
  const uint8_t* allowed = nullptr;  // nullptr = all
  PointQueryResult result;
};

// Context filter of every truth ray (groundtruth.cpp).
void ray_filter(const RTCFilterFunctionNArguments* args);
// rtcPointQuery callback (groundtruth.cpp).
bool point_query_callback(RTCPointQueryFunctionArguments* args);
// The nearest point to P on the committed scene's triangles within RADIUS,
// skipping object SKIP_OBJECT (0 = none) and geometries whose ALLOWED flag is
// 0 (nullptr = all); distance +inf and object 0 if there is none.
PointQueryResult closest_point_query(const SceneState& s, const glm::vec3& p, uint32_t skip_object,
                                     const uint8_t* allowed, float radius);


struct PrimaryRays {
  glm::vec3 origin{0.0f};
  glm::mat3 to_world{1.0f};
  const ViewParams* view = nullptr;
  // World direction of camera pixel (x, y) scaled so that the ray parameter
  // t equals linear view depth (view-space z component of the direction is
  // -1): the same reconstruction as ViewParams::view_position().
  glm::vec3 dir(int x, int y) const {
    glm::vec3 d = view->view_position(float(x + view->guard_px), float(y + view->guard_px), 1.0f);
    return to_world * d;
  }
};

inline PrimaryRays primary_rays(const ViewParams& view) {
  PrimaryRays r;
  glm::mat4 inv = glm::inverse(view.view);
  r.origin = glm::vec3(inv[3]);
  r.to_world = glm::mat3(inv);
  r.view = &view;
  return r;
}



}  // namespace embree_detail

// The private implementation is the shared state itself.
struct GroundTruthScene::Impl : embree_detail::SceneState {};

}  // namespace ssdf
