// The production backend: vgr::SceneRenderer + ssdf::GroundTruthScene on the
// render thread (see scene_backend.hpp).
#include <server/scene_backend.hpp>

#include <server/log.hpp>

#include <vgr/clearance.hpp>
#include <vgr/format/package.hpp>
#include <vgr/memory_budget.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <stdexcept>

#if defined(__GLIBC__)
#include <malloc.h>  // mallinfo2, malloc_trim
#endif

namespace server {

namespace {

glm::vec3 vec(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }
protocol::Vec3 vec(const glm::vec3& v) { return {v.x, v.y, v.z}; }

std::map<uint32_t, glm::mat4> overrides_of(const SessionScene& scene) {
  std::map<uint32_t, glm::mat4> out;
  for (const auto& [id, m] : scene.transforms) out.emplace(id, glm::make_mat4(m.data()));  // both column-major
  return out;
}

class SceneBackend final : public RenderBackend {
 public:
  SceneBackend(const std::filesystem::path& dir, const SceneBackendOptions& options)
      : package_(vgr::Package::open(dir)), options_(options) {
    const vgr::Manifest& m = package_.manifest();
    for (const vgr::ObjectInfo& o : m.objects) {
      protocol::ObjectEntry e{o.id, o.name, vgr::to_string(o.kind), o.triangles, vec(o.bounds.min), vec(o.bounds.max)};
      const float* x = glm::value_ptr(o.transform);
      std::copy(x, x + 16, e.transform.begin());
      e.source_id = o.source.id;
      e.source_class = o.source.cls;
      e.source_path = o.source.path;
      info_.objects.push_back(std::move(e));
    }
    info_.chunks = uint32_t(m.chunks.size());
    info_.triangles = m.triangles;
    info_.bounds_min = vec(m.bounds.min);
    info_.bounds_max = vec(m.bounds.max);
    info_.scene_dir = package_.dir().string();
    info_.source_format = m.source_format;
    info_.up_axis_conversion = vgr::to_string(m.up_axis_conversion);
    info_.tessellation_error_m = m.tessellation_error_m;
    // The client's starting view: the package's own, else one framing the
    // bounds (imported models come without a camera).
    const std::filesystem::path cam = package_.dir() / "cameras" / "default.json";
    if (std::filesystem::is_regular_file(cam)) {
      ssdf::Camera c;
      try {
        c = ssdf::camera_from_json(vgr::read_text_file(cam));
      } catch (const std::exception& e) {
        throw std::runtime_error(cam.string() + ": " + e.what());
      }
      info_.default_camera = {vec(c.position), vec(c.target), vec(c.up), c.fov_y_deg, c.near, c.far, c.width, c.height};
      info_.default_camera_source = "package";
    } else {
      info_.default_camera = camera_framing(info_.bounds_min, info_.bounds_max);
      info_.default_camera_source = "bounds";
    }
    memory_.limit_bytes = options_.memory_limit_bytes;
    memory_.limit_source = options_.memory_limit_source;
    memory_.budgets = {{"gpu", options_.gpu_budget_bytes, 0, options_.gpu_budget_source},
                       {"chunk_cache", options_.cache_budget_bytes, 0, options_.cache_budget_source},
                       {"ray_bvh", options_.ray_bvh_budget_bytes, 0, options_.ray_bvh_budget_source},
                       {"clearance_cache", options_.clearance_cache_bytes, 0, options_.clearance_cache_source}};
  }

  void start() override {
    const auto t0 = std::chrono::steady_clock::now();
    context_.emplace();
    if (options_.derive_gpu_budget) {
      // The driver's figure needs the context; without one (llvmpipe) the
      // share of system memory set before stays.
      if (const std::optional<vgr::GpuMemoryInfo> gpu = vgr::query_gpu_memory()) {
        const vgr::Budget b = vgr::default_gpu_budget({options_.memory_limit_bytes, options_.memory_limit_source}, gpu);
        options_.gpu_budget_bytes = b.bytes;
        options_.gpu_budget_source = b.source;
      } else {
        options_.gpu_budget_source += "; the GL driver reports no GPU memory (its buffers are in system memory)";
      }
      std::lock_guard lock(memory_mutex_);
      memory_.budgets[0].budget_bytes = options_.gpu_budget_bytes;
      memory_.budgets[0].source = options_.gpu_budget_source;
    }
    vgr::SceneRendererOptions o;
    o.gpu_budget_bytes = options_.gpu_budget_bytes;
    o.cache_budget_bytes = options_.cache_budget_bytes;
    o.ray_bvh_budget_bytes = options_.ray_bvh_budget_bytes;
    o.decode_workers = options_.decode_workers;
    renderer_.emplace(package_, *context_, o);
    describe_ = context_->renderer() + " (" + context_->platform() + ")";
    log_event(LogLevel::Info, "scene_loaded",
              {{"dir", info_.scene_dir}, {"objects", info_.objects.size()}, {"chunks", info_.chunks},
               {"triangles", info_.triangles}, {"renderer", describe_},
               {"gpu_budget_bytes", options_.gpu_budget_bytes}, {"cache_budget_bytes", options_.cache_budget_bytes},
               {"ray_bvh_budget_bytes", options_.ray_bvh_budget_bytes},
               {"clearance_cache_bytes", options_.clearance_cache_bytes}, {"memory_limit", options_.memory_limit_source},
               {"ms", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()}});
  }

  BackendImage render(const protocol::RenderRequest& r, const SessionScene& scene, uint32_t frame_seed,
                      double wait_ms) override {
    vgr::RenderRequest req;
    req.camera.position = vec(r.camera.position);
    req.camera.target = vec(r.camera.target);
    req.camera.up = vec(r.camera.up);
    req.camera.fov_y_deg = r.camera.fov_y_deg;
    req.camera.near = r.camera.near;
    req.camera.far = r.camera.far;
    req.camera.width = r.camera.width;
    req.camera.height = r.camera.height;
    try {
      // "groundtruth" = Embree geometric exact of the distance (docs/architecture.md §9).
      req.groundtruth = r.kernel == "groundtruth";
      req.params.kernel = req.groundtruth ? ssdf::KernelType::Grid : ssdf::kernel_from_string(r.kernel);
      if (!r.abuffer.empty()) req.abuffer = ssdf::abuffer_mode_from_string(r.abuffer);
      req.capture = vgr::capture_backend_from_string(r.capture.empty() ? options_.capture : r.capture);
    } catch (const std::exception& e) {
      throw BackendError{protocol::ErrorCode::InvalidValue, e.what()};
    }
    req.params.samples = r.samples;
    req.params.radius_m = r.radius_m;
    req.params.frame = frame_seed;
    req.params.query_set = r.query_set;
    req.params.environment_set = r.environment_set;
    req.params.directed_cone = r.directed_cone;
    req.params.cone_half_angle_deg = r.cone_half_angle_deg;
    req.params.threshold_m = r.threshold_m;
    req.params.subpixel = r.subpixel;
    req.frames = r.frames;
    req.guard_px = r.guard_px;
    req.time = scene.time_s;
    req.object_transforms = overrides_of(scene);
    req.progressive = r.progressive;
    req.deadline_ms = wait_ms;
    req.witness = (r.outputs & protocol::kOutWitness) != 0;
    vgr::RenderResult res;
    const NoteResidentAfter note(*this);
    try {
      res = renderer_->render(req);
    } catch (const std::invalid_argument& e) {
      throw BackendError{protocol::ErrorCode::InvalidValue, e.what()};
    } catch (const vgr::PackageError& e) {
      // A chunk file deleted or corrupted under the running server: not a
      // bug (Internal) but damaged data, named; other requests go on.
      throw BackendError{protocol::ErrorCode::DataError, std::string("scene package: ") + e.what()};
    }
    BackendImage img;
    img.width = res.width;
    img.height = res.height;
    img.distance = std::move(res.distance);
    img.nearest_id = std::move(res.nearest_id);
    img.visible_id = std::move(res.visible_id);
    img.depth = std::move(res.depth);
    img.witness.reserve(res.witness.size() * 3);
    for (const glm::vec3& w : res.witness) img.witness.insert(img.witness.end(), {w.x, w.y, w.z});
    img.error_bound = std::move(res.error_bound);
    img.error_bound_m = res.error_bound_m;
    img.color_rgba = std::move(res.color);
    img.color_height = res.color_height;
    img.stats_json = std::move(res.stats_json);
    img.complete = res.complete;
    img.cpu_resident_bytes = res.vgr.cpu_resident_bytes;
    img.gpu_resident_bytes = res.vgr.gpu_resident_bytes;
    return img;
  }

  protocol::PointQueryResult point_query(const protocol::PointQuery& q, const SessionScene& scene) override {
    std::vector<glm::vec3> pts;
    pts.reserve(q.points.size());
    for (const protocol::Vec3& p : q.points) pts.push_back(vec(p));
    // The renderer's Embree truth in the session's pose (refit, not rebuilt,
    // when only dynamic objects moved since the last query or groundtruth
    // render).
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<ssdf::PointQueryResult> res;
    const NoteResidentAfter note(*this);
    try {
      res = renderer_->point_query(pts, q.max_distance_m, q.exclude_object, q.environment_set, scene.time_s,
                                   overrides_of(scene));
    } catch (const std::invalid_argument& e) {
      throw BackendError{protocol::ErrorCode::InvalidValue, e.what()};
    } catch (const vgr::PackageError& e) {
      // A chunk file deleted or corrupted under the running server: not a
      // bug (Internal) but damaged data, named; other requests go on.
      throw BackendError{protocol::ErrorCode::DataError, std::string("scene package: ") + e.what()};
    }
    log_event(LogLevel::Info, "point_query",
              {{"points", pts.size()}, {"objects_moved", scene.transforms.size()},
               {"ms", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()}});
    protocol::PointQueryResult out;
    for (const ssdf::PointQueryResult& r : res) {
      out.distance.push_back(r.distance);
      out.object_id.push_back(r.object_id);
      out.closest.push_back(vec(r.closest));
    }
    return out;
  }

  protocol::ClearanceResult clearance(const protocol::ClearanceRequest& q, const SessionScene& scene,
                                      const ClearanceProgressFn& progress) override {
    vgr::ClearanceOptions o;
    o.threshold_m = q.threshold_m;
    o.touching_m = q.touching_m;
    o.include_touching = q.include_touching;
    o.set_a = q.set_a;
    o.set_b = q.set_b;
    o.max_pairs = q.max_pairs;
    o.cache_budget_bytes = options_.clearance_cache_bytes;
    o.decode_workers = options_.decode_workers;
    o.time_s = scene.time_s;
    o.overrides = overrides_of(scene);
    vgr::ClearanceReport r;
    try {
      // Only the package is shared with the render thread (load_chunk is
      // thread-safe); the analysis poses its own SceneState.
      r = vgr::find_clearances(package_, o, [&](const vgr::ClearanceProgress& p) {
        note_clearance_cache(p.cache_bytes);
        return progress(protocol::ClearanceProgress{p.chunk_pairs_done, p.chunk_pairs_total, p.chunks_decoded,
                                                    p.pairs_found, p.elapsed_ms});
      });
    } catch (const std::invalid_argument& e) {
      note_clearance_cache(0);
      throw BackendError{protocol::ErrorCode::InvalidValue, e.what()};
    } catch (const vgr::PackageError& e) {
      note_clearance_cache(0);
      // A chunk file deleted or corrupted under the running server: not a
      // bug (Internal) but damaged data, named; other requests go on.
      throw BackendError{protocol::ErrorCode::DataError, std::string("scene package: ") + e.what()};
    } catch (...) {
      note_clearance_cache(0);
      throw;
    }
    note_clearance_cache(0);  // the analysis' cache is gone with it
    protocol::ClearanceResult out;
    out.threshold_m = r.threshold_m;
    out.touching_m = q.touching_m;
    out.complete = r.complete;
    out.cancelled = r.cancelled;
    out.error_bound_m = r.error_bound_m;
    out.pairs.reserve(r.pairs.size());
    for (const vgr::ClearancePair& p : r.pairs)
      out.pairs.push_back({p.a, p.b, p.distance_m, vec(p.witness_a), vec(p.witness_b),
                           protocol::ClearanceKind(uint8_t(p.kind))});
    out.stats_json = vgr::clearance_stats_json(r.stats);
    return out;
  }

  // A frame's transient buffers (fragment lists, decoded meshes on their way
  // to the caches, BVH builds) are freed after it, but glibc keeps freed heap
  // memory in its arenas: after a large-D frame that is a few hundred MiB of
  // RSS beyond the budgets (docs/architecture.md §13, "Memory budgets").
  // Handing it back costs a walk of the arenas, so only when enough is free.
  void idle() override {
#if defined(__GLIBC__)
    constexpr size_t kTrimAbove = 32u << 20;
    const struct mallinfo2 mi = mallinfo2();
    if (mi.fordblks < kTrimAbove) return;
    const auto t0 = std::chrono::steady_clock::now();
    malloc_trim(0);
    log_event(LogLevel::Debug, "malloc_trim",
              {{"free_bytes", mi.fordblks},
               {"ms", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()}});
#endif
  }

  void stop() override {
    renderer_.reset();  // GL objects before the context
    context_.reset();
  }

  const protocol::SceneInfo& scene_info() const override { return info_; }
  bool supports_point_query() const override { return true; }
  bool supports_clearance() const override { return true; }
  std::string describe() const override { return describe_.empty() ? "scene (not started)" : describe_; }
  MemoryReport memory() const override {
    std::lock_guard lock(memory_mutex_);
    return memory_;
  }

 private:
  // Render thread, after each job — failed ones too (a frame may load chunks
  // and build BVHs before it fails): what the renderer's caches hold.
  struct NoteResidentAfter {
    explicit NoteResidentAfter(SceneBackend& b) : backend(b) {}
    ~NoteResidentAfter() { backend.note_resident(); }
    NoteResidentAfter(const NoteResidentAfter&) = delete;
    NoteResidentAfter& operator=(const NoteResidentAfter&) = delete;
    SceneBackend& backend;
  };
  void note_resident() {
    const vgr::SceneRenderer::ResidentBytes r = renderer_->resident_bytes();
    std::lock_guard lock(memory_mutex_);
    memory_.budgets[0].used_bytes = r.gpu;
    memory_.budgets[1].used_bytes = r.chunk_cache;
    memory_.budgets[2].used_bytes = r.ray_bvh;
  }
  // Analysis thread.
  void note_clearance_cache(uint64_t bytes) {
    std::lock_guard lock(memory_mutex_);
    memory_.budgets[3].used_bytes = bytes;
  }

  vgr::Package package_;
  SceneBackendOptions options_;
  protocol::SceneInfo info_;
  std::optional<ssdf::GlContext> context_;
  std::optional<vgr::SceneRenderer> renderer_;
  std::string describe_;
  mutable std::mutex memory_mutex_;
  MemoryReport memory_;  // budgets in the order gpu, chunk_cache, ray_bvh, clearance_cache
};

}  // namespace

protocol::CameraMsg camera_framing(const protocol::Vec3& bmin, const protocol::Vec3& bmax) {
  glm::vec3 lo = vec(bmin), hi = vec(bmax);
  const bool valid = lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z && std::isfinite(lo.x + lo.y + lo.z + hi.x + hi.y + hi.z);
  const glm::vec3 center = valid ? 0.5f * (lo + hi) : glm::vec3(0.0f);
  float radius = valid ? 0.5f * glm::length(hi - lo) : 0.0f;
  if (!(radius > 1e-6f)) radius = 1.0f;
  protocol::CameraMsg c;
  c.fov_y_deg = 60.0f;
  c.width = c.height = 400;
  // The sphere fills the view: distance r / sin(fov/2), 10 % margin.
  const float dist = 1.1f * radius / std::sin(glm::radians(c.fov_y_deg) * 0.5f);
  const glm::vec3 dir = glm::normalize(glm::vec3(0.6f, 0.5f, 0.75f));
  c.position = vec(center + dir * dist);
  c.target = vec(center);
  c.up = {0.0f, 1.0f, 0.0f};
  c.near = std::max(1e-3f * radius, 0.5f * (dist - radius));
  c.far = dist + 2.0f * radius;
  return c;
}

SceneBackendOptions machine_scene_backend_options() {
  const vgr::DefaultBudgets d = vgr::default_budgets(vgr::probe_memory_limit());
  SceneBackendOptions o;
  o.gpu_budget_bytes = d.gpu.bytes;
  o.gpu_budget_source = d.gpu.source;
  o.cache_budget_bytes = d.chunk_cache.bytes;
  o.cache_budget_source = d.chunk_cache.source;
  o.ray_bvh_budget_bytes = d.ray_bvh.bytes;
  o.ray_bvh_budget_source = d.ray_bvh.source;
  o.clearance_cache_bytes = d.clearance_cache.bytes;
  o.clearance_cache_source = d.clearance_cache.source;
  o.memory_limit_bytes = d.limit.bytes;
  o.memory_limit_source = d.limit.source;
  o.derive_gpu_budget = true;
  return o;
}

std::unique_ptr<RenderBackend> make_scene_backend(const std::filesystem::path& scene_dir,
                                                  const SceneBackendOptions& options) {
  return std::make_unique<SceneBackend>(scene_dir, options);
}

}  // namespace server
