// vgr/src/ray_scene.hpp — the renderer's scene for CPU ray casting (internal;
// docs/architecture.md §11): one object-space Embree BVH per render unit
// (chunk or deformable object, render_units.hpp), kept in a cache under a
// byte budget (LruBudget, least recently used first out), and a two-level
// scene per frame with one instance per unit of that frame, carrying the
// object's transform. Moving an object only changes its instance's transform
// (the top level is rebuilt, the BVHs stay); a deformable's BVH is refitted
// when its evaluated time changes (same topology,
// RTC_BUILD_QUALITY_REFIT). Both the ray-cast capture (ray_capture.hpp) and
// the out-of-core point queries (point_queries.hpp) read it.
//
// Thread affinity: build/frame calls on one thread (the render thread); the
// committed top-level scene and the BVHs may then be traced from any number
// of threads until the next frame call.
#pragma once

#include <vgr/residency.hpp>

#include <ssdf/reference/embree_handle.hpp>

#include <glm/glm.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

namespace vgr {

// What a unit's BVH is built from: object-space positions (xyz) and
// triangle-list indices. Spans only need to live for the build call.
struct UnitGeometry {
  uint32_t unit = 0;
  std::span<const float> positions;
  std::span<const uint32_t> indices;
  double version = 0.0;  // deformables: evaluated time (a different one refits); chunks: 0
  bool refittable = false;  // deformables: vertices move with a fixed topology
};

// One unit's BVH: its own Embree scene with one triangle geometry, whose
// vertex and index buffers (owned by Embree) the tracer reads back for the
// face normals and the triangle table.
struct UnitBvh {
  ssdf::embree::Scene scene;
  RTCGeometry geometry = nullptr;  // owned by `scene`
  const float* vertices = nullptr; // object space, xyz per vertex (16-byte padded by Embree)
  const uint32_t* indices = nullptr;
  uint32_t vertex_count = 0;
  uint32_t triangle_count = 0;
  double version = 0.0;
  uint64_t bytes = 0;              // what the cache counts (buffers + BVH estimate)

  void triangle(uint32_t prim, glm::vec3& a, glm::vec3& b, glm::vec3& c) const {
    const uint32_t* t = indices + 3 * size_t(prim);
    a = glm::vec3(vertices[3 * size_t(t[0])], vertices[3 * size_t(t[0]) + 1], vertices[3 * size_t(t[0]) + 2]);
    b = glm::vec3(vertices[3 * size_t(t[1])], vertices[3 * size_t(t[1]) + 1], vertices[3 * size_t(t[1]) + 2]);
    c = glm::vec3(vertices[3 * size_t(t[2])], vertices[3 * size_t(t[2]) + 1], vertices[3 * size_t(t[2]) + 2]);
  }
};

// One instance of a frame's top-level scene (instance id = its index).
struct RayInstance {
  uint32_t unit = 0;
  uint32_t object_id = 0;
  glm::mat4 model{1.0f};        // object -> world
  glm::mat3 world_to_object{1.0f};
  float det_sign = 1.0f;        // sign of det(model): a mirror flips which side is front
  const UnitBvh* bvh = nullptr;

  // GL's facing rule for triangle `prim` seen along world direction d: < 0
  // front-facing (counter-clockwise on screen, i.e. the world-space winding
  // seen against the ray), > 0 back-facing; a mirroring transform reverses
  // the winding (det < 0). The ray capture's facing bit and the truth's
  // xray-back exit both read it.
  float facing(uint32_t prim, const glm::vec3& d) const {
    glm::vec3 a, b, c;
    bvh->triangle(prim, a, b, c);
    return det_sign * glm::dot(glm::cross(b - a, c - a), world_to_object * d);
  }
};

struct RaySceneStats {
  uint32_t bvhs_built = 0;      // this frame (cache misses)
  uint32_t bvhs_refitted = 0;   // deformables whose time changed
  uint64_t triangles_built = 0;
  double build_ms = 0.0;        // BVH builds + refits (all cores)
  double refit_ms = 0.0;        //   of which refits
  double top_level_ms = 0.0;    // instances + top-level commit (0 when reused)
  uint64_t cache_bytes = 0;     // what the cache holds after the frame (its own count)
  uint64_t cache_budget_bytes = 0;
  uint64_t embree_bytes = 0;    // Embree's own allocations right now (device memory monitor)
  uint32_t cached_units = 0;
};

class RayScene {
 public:
  explicit RayScene(uint64_t budget_bytes);
  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  RTCDevice device() const { return device_.get(); }

  // Starts a frame: what is used from now on is protected from eviction
  // until the next begin_frame().
  void begin_frame();
  // Whether unit u has a BVH of this version (a stale version counts as
  // missing for chunks; a deformable is refitted by build()).
  bool has(uint32_t unit, double version) const;
  // Builds (in parallel over the units, Embree's builders inside) or refits
  // the BVHs of `units`, inserting them under the budget. A unit that finds
  // no room (everything resident is in use this frame) still gets its BVH
  // for this frame and is dropped at the next begin_frame(): the budget is
  // exceeded only by what one frame needs at once, and the stats say so.
  // Throws std::runtime_error with Embree's message on failure.
  void build(std::span<const UnitGeometry> units, RaySceneStats& stats);
  // The BVH of unit u (built before), marked used this frame; nullptr if none.
  const UnitBvh* use(uint32_t unit);
  // The same without marking (const: safe from the query threads).
  const UnitBvh* find(uint32_t unit) const {
    auto it = entries_.find(unit);
    return it == entries_.end() ? nullptr : it->second.bvh.get();
  }

  // The frame's two-level scene over `instances` (their bvh set by the
  // caller through use()); reused when the instance list is unchanged.
  RTCScene top_level(std::vector<RayInstance> instances, RaySceneStats& stats);
  // A two-level scene over `instances` that the caller owns (not cached);
  // fills their world_to_object and det_sign.
  ssdf::embree::Scene make_top_level(std::vector<RayInstance>& instances);
  const std::vector<RayInstance>& instances() const { return instances_; }

  void clear();  // drops every BVH and the top level
  void fill_stats(RaySceneStats& stats) const;

 private:
  struct Entry {
    std::unique_ptr<UnitBvh> bvh;
  };
  void check(const char* what);
  void erase(uint32_t unit);  // drops a BVH (and the top level, which may instance it)
  static bool on_memory(void* user, ssize_t bytes, bool post);

  ssdf::embree::Device device_;
  LruBudget lru_;
  uint64_t frame_ = 1;
  std::unordered_map<uint32_t, Entry> entries_;
  std::vector<uint32_t> over_budget_;  // built without room: dropped at the next frame
  ssdf::embree::Scene top_;
  std::vector<RayInstance> instances_;
  std::vector<double> top_key_;
  std::mutex error_mutex_;
  std::string last_error_;
  std::atomic<int64_t> embree_bytes_{0};
  double bytes_per_triangle_ = 64.0;  // BVH + buffers, refined from the memory monitor after builds
};

}  // namespace vgr
