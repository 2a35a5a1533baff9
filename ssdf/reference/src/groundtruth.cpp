// Geometric ground truth with Embree 3 (see ssdf/reference/groundtruth.hpp).
//
// [SECTION] Embree handles (RAII)
// [SECTION] closest point on triangle (Ericson §5.1.5)
// [SECTION] filters: ray filter (id predicates), point-query callback
// [SECTION] GroundTruthScene: build
// [SECTION] GroundTruthScene: per-pixel truth and point queries
#include <ssdf/reference/groundtruth.hpp>

#include <embree3/rtcore.h>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <string>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <utility>

namespace ssdf {

// ---------------------------------------------------------------------------
// [SECTION] Embree handles (RAII)
// ---------------------------------------------------------------------------
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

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

const char* embree_error_name(RTCError e) {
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
float radical_inverse(uint32_t i, uint32_t base) {
  float inv = 1.0f / float(base), f = inv, r = 0.0f;
  while (i > 0) {
    r += f * float(i % base);
    i /= base;
    f *= inv;
  }
  return r;
}

// Orthonormal basis around unit n (Duff et al. 2017, "Building an
// Orthonormal Basis, Revisited", JCGT 6(1)).
void onb(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
  float sign = std::copysign(1.0f, n.z);
  float a = -1.0f / (sign + n.z);
  float bb = n.x * n.y * a;
  t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  b = glm::vec3(bb, sign + n.y * n.y * a, -n.y);
}

}  // namespace

// ---------------------------------------------------------------------------
// [SECTION] closest point on triangle (Ericson §5.1.5)
// ---------------------------------------------------------------------------
glm::vec3 closest_point_on_triangle(const glm::vec3& p, const glm::vec3& a, const glm::vec3& b,
                                    const glm::vec3& c) {
  // Ericson, Real-Time Collision Detection (2005), ClosestPtPointTriangle:
  // test the Voronoi regions of a, b, c, then of the edges, else the face.
  const glm::vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0.0f && d2 <= 0.0f) return a;
  const glm::vec3 bp = p - b;
  const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0.0f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) {
    const float v = d1 / (d1 - d3);
    return a + v * ab;
  }
  const glm::vec3 cp = p - c;
  const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0.0f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) {
    const float w = d2 / (d2 - d6);
    return a + w * ac;
  }
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) {
    const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return b + w * (c - b);
  }
  const float sum = va + vb + vc;
  if (!(sum != 0.0f) || !std::isfinite(sum)) {
    // Degenerate (zero-area) triangle that fell through every region test:
    // the nearest of its three edges.
    auto seg = [&](const glm::vec3& s0, const glm::vec3& s1) {
      glm::vec3 d = s1 - s0;
      float len2 = glm::dot(d, d);
      float t = len2 > 0.0f ? std::clamp(glm::dot(p - s0, d) / len2, 0.0f, 1.0f) : 0.0f;
      return s0 + t * d;
    };
    glm::vec3 q[3] = {seg(a, b), seg(b, c), seg(c, a)};
    int best = 0;
    float bd = glm::dot(p - q[0], p - q[0]);
    for (int i = 1; i < 3; ++i) {
      float d = glm::dot(p - q[i], p - q[i]);
      if (d < bd) { bd = d; best = i; }
    }
    return q[best];
  }
  const float denom = 1.0f / sum;
  const float v = vb * denom, w = vc * denom;
  return a + ab * v + ac * w;
}

// ---------------------------------------------------------------------------
// [SECTION] GroundTruthScene state
// ---------------------------------------------------------------------------
namespace {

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

}  // namespace

struct GroundTruthScene::Impl : SceneState {};

// ---------------------------------------------------------------------------
// [SECTION] filters: ray filter (id predicates), point-query callback
// ---------------------------------------------------------------------------
namespace {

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

struct PointQueryState {
  const SceneState* scene = nullptr;
  glm::vec3 p{0.0f};
  uint32_t skip_object = 0;          // 0 = none
  const uint8_t* allowed = nullptr;  // nullptr = all
  PointQueryResult result;
};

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

}  // namespace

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

// ---------------------------------------------------------------------------
// [SECTION] GroundTruthScene: per-pixel truth and point queries
// ---------------------------------------------------------------------------
namespace {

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

PrimaryRays primary_rays(const ViewParams& view) {
  PrimaryRays r;
  glm::mat4 inv = glm::inverse(view.view);
  r.origin = glm::vec3(inv[3]);
  r.to_world = glm::mat3(inv);
  r.view = &view;
  return r;
}

RTCRayHit make_ray(const glm::vec3& o, const glm::vec3& d, float tnear, float tfar) {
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

}  // namespace

bool GroundTruthScene::trace_visible(const ViewParams& view, int x, int y, float& depth, uint32_t& object_id,
                                     glm::vec3& point, glm::vec3& normal) const {
  if (!committed()) throw GroundTruthError("GroundTruthScene: commit() before queries");
  PrimaryRays rays = primary_rays(view);
  const glm::vec3 d = rays.dir(x, y);
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh = make_ray(rays.origin, d, view.near, view.far);
  rtcIntersect1(impl_->scene.get(), &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  depth = rh.ray.tfar;
  object_id = impl_->geoms[rh.hit.geomID].object_id;
  point = rays.origin + depth * d;
  glm::vec3 n = impl_->face_normal(rh.hit.geomID, rh.hit.primID);
  float len = glm::length(n);
  n = len > 0.0f ? n / len : -glm::normalize(d);
  normal = glm::dot(n, d) > 0.0f ? -n : n;
  return true;
}

GroundTruthImage GroundTruthScene::render(const ViewParams& view, const KernelParams& params, int threads) const {
  if (!committed()) throw GroundTruthError("GroundTruthScene: commit() before render()");
  if (view.width <= 0 || view.height <= 0) throw std::invalid_argument("GroundTruthScene::render: empty view");
  if (!(params.radius_m > 0.0f)) throw std::invalid_argument("GroundTruthScene::render: radius must be > 0");
  const auto t0 = std::chrono::steady_clock::now();

  const SceneState& s = *impl_;
  const int W = view.width, H = view.height;
  const float D = params.radius_m;
  GroundTruthImage img;
  img.width = W;
  img.height = H;
  img.distance.assign(size_t(W) * H, kNaN);
  img.nearest_id.assign(size_t(W) * H, 0);
  img.visible_depth.assign(size_t(W) * H, kInf);
  img.visible_id.assign(size_t(W) * H, 0);

  const std::vector<uint8_t> allowed = s.allowed_geoms(params.environment_set);
  std::vector<uint32_t> query(params.query_set.begin(), params.query_set.end());
  std::sort(query.begin(), query.end());

  // Directed: directions in the cone around the normal (local frame, z =
  // axis), Halton(2,3) mapped uniformly onto the spherical cap; index 0 is
  // the axis itself, so the cone result is never worse than "1 Vector".
  std::vector<glm::vec3> cone;
  if (params.kernel == KernelType::Directed) {
    if (!params.directed_cone) {
      cone.push_back(glm::vec3(0, 0, 1));
    } else {
      const int n = std::max(1, params.samples);
      const float cos_max = std::cos(glm::radians(std::clamp(params.cone_half_angle_deg, 0.0f, 90.0f)));
      for (int i = 0; i < n; ++i) {
        float u = radical_inverse(uint32_t(i), 2), v = radical_inverse(uint32_t(i), 3);
        float ct = 1.0f - u * (1.0f - cos_max);
        float st = std::sqrt(std::max(0.0f, 1.0f - ct * ct));
        float phi = 2.0f * float(M_PI) * v;
        cone.push_back(glm::vec3(st * std::cos(phi), st * std::sin(phi), ct));
      }
    }
  }

  const PrimaryRays rays = primary_rays(view);
  RTCScene scene = s.scene.get();

  parallel_for(size_t(H), threads, 1, [&](size_t row) {
    const int y = int(row);
    RTCIntersectContext plain;
    rtcInitIntersectContext(&plain);
    FilterContext filt;
    rtcInitIntersectContext(&filt.context);
    filt.context.filter = &ray_filter;
    filt.scene = &s;
    filt.allowed = allowed.data();

    for (int x = 0; x < W; ++x) {
      const size_t px = size_t(y) * W + x;
      const glm::vec3 dir = rays.dir(x, y);
      RTCRayHit rh = make_ray(rays.origin, dir, view.near, view.far);
      rtcIntersect1(scene, &plain, &rh);
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;  // no surface: NaN, id 0
      const float tp = rh.ray.tfar;
      const uint32_t geom_p = rh.hit.geomID, prim_p = rh.hit.primID;
      const uint32_t A = s.geoms[geom_p].object_id;
      img.visible_depth[px] = tp;
      img.visible_id[px] = A;
      if (!query.empty() && !std::binary_search(query.begin(), query.end(), A)) continue;  // NaN
      const glm::vec3 p = rays.origin + tp * dir;
      const float dir_len = glm::length(dir);

      float best = kInf;
      uint32_t best_id = 0;
      switch (params.kernel) {
        case KernelType::Random:
        case KernelType::Halton:
        case KernelType::ExactImage:
        case KernelType::Grid: {
          PointQueryState q;
          q.scene = &s;
          q.p = p;
          q.skip_object = A;
          q.allowed = allowed.data();
          RTCPointQuery pq;
          pq.x = p.x;
          pq.y = p.y;
          pq.z = p.z;
          pq.time = 0.0f;
          pq.radius = D;
          RTCPointQueryContext pctx;
          rtcInitPointQueryContext(&pctx);
          rtcPointQuery(scene, &pq, &pctx, &point_query_callback, &q);
          best = q.result.distance;
          best_id = q.result.object_id;
          break;
        }
        case KernelType::Directed: {
          glm::vec3 n = s.face_normal(geom_p, prim_p);
          float len = glm::length(n);
          n = len > 0.0f ? n / len : -dir / dir_len;
          if (glm::dot(n, dir) > 0.0f) n = -n;  // towards the camera
          glm::vec3 t, b;
          onb(n, t, b);
          filt.accept = RayAccept::OtherObject;
          filt.object = A;
          for (const glm::vec3& l : cone) {
            const glm::vec3 d = glm::normalize(l.x * t + l.y * b + l.z * n);
            filt.dir = d;
            // Unit direction: t is metres. The filter skips A entirely, so
            // the ray may start exactly at p without self-hits.
            RTCRayHit r2 = make_ray(p, d, 0.0f, std::min(best, D));
            rtcIntersect1(scene, &filt.context, &r2);
            if (r2.hit.geomID != RTC_INVALID_GEOMETRY_ID && r2.ray.tfar < best) {
              best = r2.ray.tfar;
              best_id = s.geoms[r2.hit.geomID].object_id;
            }
          }
          break;
        }
        case KernelType::XRay:
        case KernelType::XRayBack: {
          float t_start = tp;
          if (params.kernel == KernelType::XRayBack) {
            const glm::vec3 n = s.face_normal(geom_p, prim_p);
            if (glm::dot(n, dir) <= 0.0f) {
              // Front-facing visible triangle: find where the ray leaves A,
              // its next back-facing hit. None: an open sheet, start at p.
              filt.accept = RayAccept::OwnBackFace;
              filt.object = A;
              filt.dir = dir;
              RTCRayHit r2 = make_ray(rays.origin, dir, tp, view.far);
              rtcIntersect1(scene, &filt.context, &r2);
              if (r2.hit.geomID != RTC_INVALID_GEOMETRY_ID) t_start = r2.ray.tfar;
            }
          }
          filt.accept = RayAccept::OtherObject;
          filt.object = A;
          filt.dir = dir;
          const float tfar = std::min(view.far, t_start + D / dir_len);
          RTCRayHit r2 = make_ray(rays.origin, dir, t_start, tfar);
          rtcIntersect1(scene, &filt.context, &r2);
          if (r2.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            best = (r2.ray.tfar - t_start) * dir_len;
            best_id = s.geoms[r2.hit.geomID].object_id;
          }
          break;
        }
      }
      if (best < D) {
        img.distance[px] = best;
        img.nearest_id[px] = best_id;
      } else {
        img.distance[px] = kInf;
        img.nearest_id[px] = 0;
      }
    }
  });

  img.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return img;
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
    PointQueryState q;
    q.scene = &s;
    q.p = p;
    q.skip_object = exclude_object;
    q.allowed = allowed.data();
    RTCPointQuery pq;
    pq.x = p.x;
    pq.y = p.y;
    pq.z = p.z;
    pq.time = 0.0f;
    pq.radius = max_distance;  // +inf is allowed: Embree's closest_point tutorial starts there
    RTCPointQueryContext pctx;
    rtcInitPointQueryContext(&pctx);
    rtcPointQuery(s.scene.get(), &pq, &pctx, &point_query_callback, &q);
    out[i] = q.result;
  });
  return out;
}

}  // namespace ssdf
