// Geometric ground truth with Embree 3 (see ssdf/reference/groundtruth.hpp):
// the scene build, the ray filter and point-query callback, point queries.
// The per-pixel truth images are in groundtruth_render.cpp, the shared
// internals in embree_scene.hpp.
#include "embree_scene.hpp"

#include <glm/gtc/matrix_transform.hpp>

namespace ssdf {

using namespace embree_detail;

namespace embree_detail {

// Context filter (RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION): rejecting a hit
// makes Embree continue traversal, so the ray reports the *first* primitive
// satisfying the predicate — no epsilon offsets or re-shooting, and no
// self-hits on the visible triangle.
void ray_filter(const RTCFilterFunctionNArguments* args) {
  const auto* f = reinterpret_cast<const FilterContext*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const uint32_t geom = RTCHitN_geomID(args->hit, args->N, i);
    const uint32_t prim = RTCHitN_primID(args->hit, args->N, i);
    const uint32_t id = f->scene->geoms[geom].object_id;
    bool ok;
    if (f->accept == RayAccept::OtherObject) {
      ok = id != f->object && f->allowed[geom];
    } else {
      ok = id == f->object && glm::dot(f->scene->face_normal(geom, prim), f->dir) > 0.0f;
    }
    if (!ok) args->valid[i] = 0;
  }
}

// rtcPointQuery callback: exact closest point on each candidate triangle;
// shrinking the radius lets Embree cull the rest of the BVH (Embree tutorial
// "closest_point"). Returns true when the radius changed.
bool point_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<PointQueryState*>(args->userPtr);
  const auto& g = q->scene->geoms[args->geomID];
  if (g.object_id == q->skip_object) return false;
  if (q->allowed && !q->allowed[args->geomID]) return false;
  glm::vec3 a, b, c;
  q->scene->triangle(args->geomID, args->primID, a, b, c);
  const glm::vec3 cp = closest_point_on_triangle(q->p, a, b, c);
  const float d = glm::length(q->p - cp);
  if (d < args->query->radius) {
    args->query->radius = d;
    q->result.distance = d;
    q->result.object_id = g.object_id;
    q->result.closest = cp;
    return true;
  }
  return false;
}

PointQueryResult closest_point_query(const SceneState& s, const glm::vec3& p, uint32_t skip_object,
                                     const uint8_t* allowed, float radius) {
  PointQueryState q;
  q.scene = &s;
  q.p = p;
  q.skip_object = skip_object;
  q.allowed = allowed;
  RTCPointQuery pq;
  pq.x = p.x;
  pq.y = p.y;
  pq.z = p.z;
  pq.time = 0.0f;
  pq.radius = radius;
  RTCPointQueryContext pctx;
  rtcInitPointQueryContext(&pctx);
  rtcPointQuery(s.scene.get(), &pq, &pctx, &point_query_callback, &q);
  return q.result;
}

}  // namespace embree_detail

// ---------------------------------------------------------------------------
// [SECTION] GroundTruthScene: build
// ---------------------------------------------------------------------------
GroundTruthScene::GroundTruthScene(int threads, bool dynamic) : impl_(std::make_unique<Impl>()) {
  impl_->dynamic = dynamic;
  std::string config = threads > 0 ? "threads=" + std::to_string(threads) : std::string();
  impl_->device = Device(rtcNewDevice(config.empty() ? nullptr : config.c_str()));
  if (!impl_->device)
    throw GroundTruthError(std::string("Embree rtcNewDevice failed: ") + embree_error_name(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(impl_->device.get(), &SceneState::on_error, impl_.get());
  // Back-face culling would hide the back faces xray-back and the primary
  // ray (camera inside an object) need; Embree can be compiled with it on.
  if (rtcGetDeviceProperty(impl_->device.get(), RTC_DEVICE_PROPERTY_BACKFACE_CULLING_ENABLED))
    throw GroundTruthError("Embree was built with EMBREE_BACKFACE_CULLING; the ground truth needs back faces");
  impl_->scene = Scene(rtcNewScene(impl_->device.get()));
  impl_->check("rtcNewScene");
  // ROBUST: no accuracy-reducing traversal shortcuts (a ground truth must not
  // miss hits on shared edges); CONTEXT_FILTER: our id predicates.
  rtcSetSceneFlags(impl_->scene.get(), RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION));
  // Dynamic: Embree honours per-geometry build qualities (REFIT for the
  // meshes that will move or deform) only with the scene at LOW, which builds
  // a two-level structure — one BVH per geometry plus a top level over them;
  // a commit then re-does only the geometries committed since, and the top
  // level (rtcSetSceneBuildQuality(3), rtcSetGeometryBuildQuality(3)).
  rtcSetSceneBuildQuality(impl_->scene.get(), dynamic ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_HIGH);
  if (dynamic)
    rtcSetSceneFlags(impl_->scene.get(), RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION |
                                                       RTC_SCENE_FLAG_DYNAMIC));
}

GroundTruthScene::~GroundTruthScene() {
  if (impl_) {
    impl_->scene = Scene();   // scene before device
    impl_->device = Device();
  }
}
GroundTruthScene::GroundTruthScene(GroundTruthScene&&) noexcept = default;
GroundTruthScene& GroundTruthScene::operator=(GroundTruthScene&&) noexcept = default;

bool GroundTruthScene::committed() const { return impl_ && impl_->committed; }
uint64_t GroundTruthScene::triangle_count() const { return impl_ ? impl_->triangles : 0; }
size_t GroundTruthScene::mesh_count() const { return impl_ ? impl_->geoms.size() : 0; }

uint32_t GroundTruthScene::add_mesh(uint32_t object_id, std::span<const float> positions,
                                    std::span<const uint32_t> indices, const glm::mat4& model, bool refittable) {
  if (!impl_) throw GroundTruthError("GroundTruthScene: used after move");
  if (impl_->built) throw GroundTruthError("GroundTruthScene::add_mesh: scene already committed");
  if (object_id == 0) throw std::invalid_argument("GroundTruthScene::add_mesh: object id 0 is reserved for 'none'");
  if (positions.size() % 3 != 0)
    throw std::invalid_argument("GroundTruthScene::add_mesh: positions not a multiple of 3 floats");
  if (indices.size() % 3 != 0)
    throw std::invalid_argument("GroundTruthScene::add_mesh: indices not a multiple of 3");
  const size_t nv = positions.size() / 3, nt = indices.size() / 3;
  if (nt == 0) return kNoMesh;
  if (nv > 0xffffffffu || nt > 0xffffffffu)
    throw std::invalid_argument("GroundTruthScene::add_mesh: mesh too large for one geometry");
  for (size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= nv)
      throw std::invalid_argument("GroundTruthScene::add_mesh: index " + std::to_string(i) + " = " +
                                  std::to_string(indices[i]) + " >= vertex count " + std::to_string(nv));

  RTCGeometry geom = rtcNewGeometry(impl_->device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  impl_->check("rtcNewGeometry");
  // Embree-owned buffers (padded as Embree needs for its SIMD loads); we keep
  // raw pointers for the closest-point callback, valid while the scene lives.
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* t = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
  if (!v || !t) {
    rtcReleaseGeometry(geom);
    impl_->check("rtcSetNewGeometryBuffer");
    throw GroundTruthError("Embree rtcSetNewGeometryBuffer returned no memory");
  }
  for (size_t i = 0; i < nv; ++i) {
    glm::vec4 w = model * glm::vec4(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2], 1.0f);
    if (!std::isfinite(w.x) || !std::isfinite(w.y) || !std::isfinite(w.z)) {
      rtcReleaseGeometry(geom);
      throw std::invalid_argument("GroundTruthScene::add_mesh: vertex " + std::to_string(i) +
                                  " is not finite in world space");
    }
    v[3 * i] = w.x;
    v[3 * i + 1] = w.y;
    v[3 * i + 2] = w.z;
  }
  std::copy(indices.begin(), indices.end(), t);
  if (impl_->dynamic) rtcSetGeometryBuildQuality(geom, refittable ? RTC_BUILD_QUALITY_REFIT : RTC_BUILD_QUALITY_MEDIUM);
  rtcCommitGeometry(geom);
  const unsigned id = rtcAttachGeometry(impl_->scene.get(), geom);
  rtcReleaseGeometry(geom);  // the scene holds its reference
  impl_->check("rtcAttachGeometry");
  if (impl_->geoms.size() <= id) impl_->geoms.resize(size_t(id) + 1);
  impl_->geoms[id] = SceneState::Geom{v, t, uint32_t(nt), object_id, uint32_t(nv), refittable && impl_->dynamic};
  impl_->triangles += nt;
  return id;
}

void GroundTruthScene::update_mesh(uint32_t mesh, std::span<const float> positions, const glm::mat4& model) {
  if (!impl_) throw GroundTruthError("GroundTruthScene: used after move");
  if (!impl_->dynamic) throw GroundTruthError("GroundTruthScene::update_mesh: the scene was not created dynamic");
  if (mesh >= impl_->geoms.size() || impl_->geoms[mesh].vertices == nullptr)
    throw std::invalid_argument("GroundTruthScene::update_mesh: no mesh " + std::to_string(mesh));
  SceneState::Geom& g = impl_->geoms[mesh];
  if (positions.size() != size_t(g.vertex_count) * 3)
    throw std::invalid_argument("GroundTruthScene::update_mesh: mesh " + std::to_string(mesh) + " has " +
                                std::to_string(g.vertex_count) + " vertices, got " +
                                std::to_string(positions.size() / 3) + " (topology changes need a new scene)");
  // Validate everything before touching the buffer: a throw leaves the mesh as it was.
  std::vector<glm::vec3> world(g.vertex_count);
  for (size_t i = 0; i < world.size(); ++i) {
    glm::vec4 w = model * glm::vec4(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2], 1.0f);
    if (!std::isfinite(w.x) || !std::isfinite(w.y) || !std::isfinite(w.z))
      throw std::invalid_argument("GroundTruthScene::update_mesh: vertex " + std::to_string(i) +
                                  " is not finite in world space");
    world[i] = glm::vec3(w);
  }
  // The buffer is Embree's (rtcSetNewGeometryBuffer): written in place, then
  // flagged (rtcUpdateGeometryBuffer) and the geometry re-committed; the
  // scene's next commit() refits (REFIT geometries) or rebuilds that
  // geometry's BVH only, plus the top level.
  float* v = const_cast<float*>(g.vertices);
  for (size_t i = 0; i < world.size(); ++i) {
    v[3 * i] = world[i].x;
    v[3 * i + 1] = world[i].y;
    v[3 * i + 2] = world[i].z;
  }
  RTCGeometry geom = rtcGetGeometry(impl_->scene.get(), mesh);
  rtcUpdateGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0);
  rtcCommitGeometry(geom);
  impl_->check("rtcCommitGeometry (update)");
  impl_->committed = false;
}

bool GroundTruthScene::dynamic() const { return impl_ && impl_->dynamic; }

void GroundTruthScene::commit() {
  if (!impl_) throw GroundTruthError("GroundTruthScene: used after move");
  if (impl_->committed) return;
  rtcCommitScene(impl_->scene.get());
  impl_->check("rtcCommitScene");
  impl_->committed = true;
  impl_->built = true;
}

std::vector<PointQueryResult> GroundTruthScene::query_points(std::span<const glm::vec3> points, float max_distance,
                                                             uint32_t exclude_object,
                                                             std::span<const uint32_t> environment,
                                                             int threads) const {
  if (!committed()) throw GroundTruthError("GroundTruthScene: commit() before query_points()");
  if (!(max_distance > 0.0f)) throw std::invalid_argument("GroundTruthScene::query_points: max_distance must be > 0");
  const SceneState& s = *impl_;
  const std::vector<uint8_t> allowed = s.allowed_geoms(environment);
  std::vector<PointQueryResult> out(points.size());
  parallel_for(points.size(), threads, 256, [&](size_t i) {
    const glm::vec3 p = points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return;  // stays +inf / NaN point
    // +inf radius is allowed: Embree's closest_point tutorial starts there.
    out[i] = closest_point_query(s, p, exclude_object, allowed.data(), max_distance);
  });
  return out;
}

}  // namespace ssdf
