// The renderer's per-unit Embree BVHs and per-frame two-level scene
// (ray_scene.hpp).
#include "ray_scene.hpp"

#include "stopwatch.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace vgr {

namespace {

// Embree reads vertex buffers with 16-byte loads: one float of padding.
constexpr size_t kVertexPadFloats = 1;

}  // namespace

bool RayScene::on_memory(void* user, ssize_t bytes, bool /*post*/) {
  static_cast<RayScene*>(user)->embree_bytes_.fetch_add(int64_t(bytes), std::memory_order_relaxed);
  return true;  // never refuse: the cache bounds what is built
}

RayScene::RayScene(uint64_t budget_bytes) : lru_(budget_bytes) {
  device_ = ssdf::embree::Device(rtcNewDevice(nullptr));
  if (!device_) throw std::runtime_error("Embree: rtcNewDevice failed (" +
                                         std::string(ssdf::embree::embree_error_name(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(
      device_.get(),
      [](void* user, RTCError code, const char* str) {
        auto* self = static_cast<RayScene*>(user);
        std::lock_guard<std::mutex> lock(self->error_mutex_);
        self->last_error_ = std::string(ssdf::embree::embree_error_name(code)) + (str ? std::string(": ") + str : "");
      },
      this);
  rtcSetDeviceMemoryMonitorFunction(device_.get(), &RayScene::on_memory, this);
}

RayScene::~RayScene() {
  // Scenes before the device (members are destroyed in reverse order, but
  // the entries and the top level hold references to the device).
  top_ = {};
  entries_.clear();
}

void RayScene::check(const char* what) {
  RTCError e = rtcGetDeviceError(device_.get());
  if (e != RTC_ERROR_NONE) {
    std::lock_guard<std::mutex> lock(error_mutex_);
    throw std::runtime_error(std::string("Embree ") + what + " failed: " +
                             (last_error_.empty() ? ssdf::embree::embree_error_name(e) : last_error_));
  }
}

void RayScene::erase(uint32_t unit) {
  if (entries_.erase(unit) == 0) return;
  lru_.erase(unit);
  top_ = {};
  top_key_.clear();
  instances_.clear();
}

void RayScene::begin_frame() {
  for (uint32_t u : over_budget_) erase(u);
  over_budget_.clear();
  ++frame_;
}

bool RayScene::has(uint32_t unit, double version) const {
  auto it = entries_.find(unit);
  return it != entries_.end() && it->second.bvh->version == version;
}

const UnitBvh* RayScene::use(uint32_t unit) {
  auto it = entries_.find(unit);
  if (it == entries_.end()) return nullptr;
  if (lru_.contains(unit)) lru_.touch(unit, frame_);
  return it->second.bvh.get();
}

void RayScene::build(std::span<const UnitGeometry> units, RaySceneStats& stats) {
  if (units.empty()) return;
  const auto t0 = Clock::now();
  const int64_t bytes_before = embree_bytes_.load();
  // Refits first (deformables whose topology is fixed): sequential, rare.
  std::vector<const UnitGeometry*> fresh;
  for (const UnitGeometry& g : units) {
    auto it = entries_.find(g.unit);
    if (g.refittable && it != entries_.end() && it->second.bvh->vertex_count * 3 == g.positions.size() &&
        it->second.bvh->triangle_count * 3 == g.indices.size()) {
      UnitBvh& b = *it->second.bvh;
      std::memcpy(const_cast<float*>(b.vertices), g.positions.data(), g.positions.size() * sizeof(float));
      rtcUpdateGeometryBuffer(b.geometry, RTC_BUFFER_TYPE_VERTEX, 0);
      rtcCommitGeometry(b.geometry);
      rtcCommitScene(b.scene.get());
      b.version = g.version;
      ++stats.bvhs_refitted;
      lru_.touch(g.unit, frame_);
    } else {
      fresh.push_back(&g);
    }
  }
  check("BVH refit");
  stats.refit_ms += ms_since(t0);
  std::vector<std::unique_ptr<UnitBvh>> built(fresh.size());
  tbb::parallel_for(size_t(0), fresh.size(), [&](size_t i) {
    const UnitGeometry& g = *fresh[i];
    auto b = std::make_unique<UnitBvh>();
    b->scene = ssdf::embree::Scene(rtcNewScene(device_.get()));
    rtcSetSceneFlags(b->scene.get(), RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
    rtcSetSceneBuildQuality(b->scene.get(), RTC_BUILD_QUALITY_MEDIUM);
    ssdf::embree::Geometry geom(rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_TRIANGLE));
    if (!geom) return;
    b->vertex_count = uint32_t(g.positions.size() / 3);
    b->triangle_count = uint32_t(g.indices.size() / 3);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), b->vertex_count + kVertexPadFloats));
    auto* t = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(uint32_t), b->triangle_count));
    if (!v || !t) return;
    std::memcpy(v, g.positions.data(), g.positions.size() * sizeof(float));
    std::memcpy(t, g.indices.data(), g.indices.size() * sizeof(uint32_t));
    // Deformables move their vertices with a fixed topology: refittable.
    if (g.refittable) rtcSetGeometryBuildQuality(geom.get(), RTC_BUILD_QUALITY_REFIT);
    rtcCommitGeometry(geom.get());
    b->geometry = geom.get();
    rtcAttachGeometry(b->scene.get(), geom.get());
    rtcCommitScene(b->scene.get());
    b->vertices = v;
    b->indices = t;
    b->version = g.version;
    built[i] = std::move(b);
  });
  check("BVH build");
  uint64_t tris = 0;
  for (const auto& b : built) {
    if (!b) throw std::runtime_error("Embree BVH build failed: out of memory");
    tris += b->triangle_count;
  }
  // Bytes per triangle from Embree's own count of what these builds took.
  const int64_t grown = embree_bytes_.load() - bytes_before;
  if (tris >= 10000 && grown > 0) bytes_per_triangle_ = double(grown) / double(tris);
  for (size_t i = 0; i < fresh.size(); ++i) {
    const uint32_t unit = fresh[i]->unit;
    std::unique_ptr<UnitBvh>& b = built[i];
    b->bytes = uint64_t(bytes_per_triangle_ * double(b->triangle_count)) + 256;
    bool inserted = false;
    const uint64_t bytes = b->bytes;
    if (entries_.count(unit)) erase(unit);  // a stale version
    entries_[unit] = Entry{std::move(b)};
    for (uint32_t evicted : lru_.insert(unit, bytes, frame_, &inserted)) erase(evicted);
    if (!inserted) over_budget_.push_back(unit);
  }
  stats.bvhs_built += uint32_t(fresh.size());
  stats.triangles_built += tris;
  stats.build_ms += ms_since(t0);
}

RTCScene RayScene::top_level(std::vector<RayInstance> instances, RaySceneStats& stats) {
  std::vector<double> key;
  key.reserve(instances.size() * 19);
  for (const RayInstance& i : instances) {
    key.push_back(double(i.unit));
    key.push_back(i.bvh ? i.bvh->version : -1.0);
    key.push_back(double(reinterpret_cast<uintptr_t>(i.bvh)));
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) key.push_back(i.model[c][r]);
  }
  if (top_ && key == top_key_) return top_.get();
  const auto t0 = Clock::now();
  ssdf::embree::Scene top = make_top_level(instances);
  top_ = std::move(top);
  top_key_ = std::move(key);
  instances_ = std::move(instances);
  stats.top_level_ms += ms_since(t0);
  return top_.get();
}

ssdf::embree::Scene RayScene::make_top_level(std::vector<RayInstance>& instances) {
  ssdf::embree::Scene top(rtcNewScene(device_.get()));
  rtcSetSceneFlags(top.get(), RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
  for (size_t k = 0; k < instances.size(); ++k) {
    RayInstance& inst = instances[k];
    if (!inst.bvh) throw std::logic_error("RayScene: instance without a BVH");
    const glm::mat3 m(inst.model);
    inst.world_to_object = glm::inverse(m);
    inst.det_sign = glm::determinant(m) < 0.0f ? -1.0f : 1.0f;
    ssdf::embree::Geometry g(rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_INSTANCE));
    rtcSetGeometryInstancedScene(g.get(), inst.bvh->scene.get());
    rtcSetGeometryTransform(g.get(), 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &inst.model[0][0]);
    rtcCommitGeometry(g.get());
    rtcAttachGeometryByID(top.get(), g.get(), unsigned(k));
  }
  rtcCommitScene(top.get());
  check("top-level build");
  return top;
}

void RayScene::clear() {
  top_ = {};
  top_key_.clear();
  instances_.clear();
  entries_.clear();
  over_budget_.clear();
  lru_ = LruBudget(lru_.budget());
}

void RayScene::fill_stats(RaySceneStats& stats) const {
  stats.cache_bytes = lru_.used();
  stats.cache_budget_bytes = lru_.budget();
  stats.embree_bytes = uint64_t(std::max<int64_t>(0, embree_bytes_.load()));
  stats.cached_units = uint32_t(entries_.size());
}

}  // namespace vgr
