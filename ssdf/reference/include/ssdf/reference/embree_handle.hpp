// ssdf/reference/embree_handle.hpp — RAII for Embree 3 handles and the ray set-up (CONTRIBUTING.md:
// every Embree handle has an owner), shared by the ground truth here and the
// renderer's ray-cast capture (vgr). Including it needs Embree's headers: link
// `embree` where it is used.
#pragma once

#include <embree3/rtcore.h>

#include <glm/glm.hpp>

#include <utility>

namespace ssdf::embree {

// Move-only owner of an Embree handle (CONTRIBUTING.md): copy deleted, move clears
// the source, released with the Embree call for its type.
template <class Handle, void (*Release)(Handle)>
class EmbreeHandle {
 public:
  EmbreeHandle() = default;
  explicit EmbreeHandle(Handle h) : h_(h) {}
  ~EmbreeHandle() {
    if (h_) Release(h_);
  }
  EmbreeHandle(EmbreeHandle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  EmbreeHandle& operator=(EmbreeHandle&& o) noexcept {
    std::swap(h_, o.h_);
    return *this;
  }
  EmbreeHandle(const EmbreeHandle&) = delete;
  EmbreeHandle& operator=(const EmbreeHandle&) = delete;
  Handle get() const { return h_; }
  explicit operator bool() const { return h_ != nullptr; }

 private:
  Handle h_ = nullptr;
};
using Device = EmbreeHandle<RTCDevice, rtcReleaseDevice>;
using Scene = EmbreeHandle<RTCScene, rtcReleaseScene>;
using Geometry = EmbreeHandle<RTCGeometry, rtcReleaseGeometry>;

inline const char* embree_error_name(RTCError e) {
  switch (e) {
    case RTC_ERROR_NONE: return "none";
    case RTC_ERROR_UNKNOWN: return "unknown";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "?";
}

// A ray from o along d over [tnear, tfar], no hit yet (single-ray queries:
// the truth, the ray-cast capture and its visibility pass).
inline RTCRayHit make_ray(const glm::vec3& o, const glm::vec3& d, float tnear, float tfar) {
  RTCRayHit rh{};
  rh.ray.org_x = o.x;
  rh.ray.org_y = o.y;
  rh.ray.org_z = o.z;
  rh.ray.dir_x = d.x;
  rh.ray.dir_y = d.y;
  rh.ray.dir_z = d.z;
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xffffffffu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

}  // namespace ssdf::embree
