// ssdf/reference/embree_handle.hpp — RAII for Embree 3 handles (CONTRIBUTING.md:
// every Embree handle has an owner), shared by the ground truth here and the
// renderer's ray-cast capture (vgr). Including it needs Embree's headers: link
// `embree` where it is used.
#pragma once

#include <embree3/rtcore.h>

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

}  // namespace ssdf::embree
