// The ground truth over a frame's two-level ray scene (ray_truth.hpp).
#include "ray_truth.hpp"

#include "stopwatch.hpp"

#include <ssdf/reference/embree_handle.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace vgr {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Embree hands our context pointer to the filter; RTCIntersectContext must
// come first so the cast back is valid (Embree's tutorials do the same).
struct TruthFilter {
  RTCIntersectContext context;
  const RayInstance* instances = nullptr;
  const uint8_t* allowed = nullptr;  // environment flag per instance
  bool own_back_face = false;        // accept only A's back faces (xray-back's exit), else only other objects
  uint32_t object = 0;               // A(x)
  glm::vec3 dir{0.0f};               // world-space ray direction
};

void truth_filter(const RTCFilterFunctionNArguments* args) {
  const auto* f = reinterpret_cast<const TruthFilter*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const uint32_t k = RTCHitN_instID(args->hit, args->N, i, 0);
    const RayInstance& inst = f->instances[k];
    const bool ok = f->own_back_face
                        ? inst.object_id == f->object && inst.facing(RTCHitN_primID(args->hit, args->N, i), f->dir) > 0.0f
                        : inst.object_id != f->object && f->allowed[k];
    if (!ok) args->valid[i] = 0;
  }
}

// The first accepted hit of the ray (origin, d) in [tnear, tfar]: its ray
// parameter and instance, or false.
bool trace(RTCScene top, TruthFilter& f, const glm::vec3& origin, const glm::vec3& d, float tnear, float tfar,
           float& t, uint32_t& instance) {
  RTCRayHit rh = ssdf::embree::make_ray(origin, d, tnear, tfar);
  rtcIntersect1(top, &f.context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  t = rh.ray.tfar;
  instance = rh.hit.instID[0];
  return true;
}

// What the primary ray of one pixel found.
struct Visible {
  float t = kInf;
  uint32_t instance = 0;
  uint32_t prim = 0;
  bool queried = false;  // A(x) is in the query set
};

}  // namespace

ssdf::GroundTruthImage ray_truth(RTCScene top, const std::vector<RayInstance>& instances,
                                 const ssdf::ViewParams& view, const ssdf::KernelParams& params,
                                 const ClosestPoints& closest_points, std::vector<glm::vec3>* witness,
                                 RayTruthStats& stats) {
  if (view.width <= 0 || view.height <= 0) throw std::invalid_argument("ground truth: empty view");
  if (!(params.radius_m > 0.0f)) throw std::invalid_argument("ground truth: radius must be > 0");
  const int W = view.width, H = view.height;
  const size_t pixels = size_t(W) * size_t(H);
  const float D = params.radius_m;
  ssdf::GroundTruthImage img;
  img.width = W;
  img.height = H;
  img.distance.assign(pixels, kNaN);
  img.nearest_id.assign(pixels, 0);
  img.visible_depth.assign(pixels, kInf);
  img.visible_id.assign(pixels, 0);
  if (witness) witness->assign(pixels, glm::vec3(kNaN));

  std::vector<uint32_t> environment(params.environment_set.begin(), params.environment_set.end());
  std::sort(environment.begin(), environment.end());
  std::vector<uint8_t> allowed(instances.size(), 1);
  if (!environment.empty())
    for (size_t k = 0; k < instances.size(); ++k)
      allowed[k] = std::binary_search(environment.begin(), environment.end(), instances[k].object_id) ? 1 : 0;
  std::vector<uint32_t> query(params.query_set.begin(), params.query_set.end());
  std::sort(query.begin(), query.end());

  const glm::mat4 inv_view = glm::inverse(view.view);
  const glm::vec3 origin(inv_view[3]);
  const glm::mat3 to_world(inv_view);
  // Camera pixel (x, y) of the guarded buffer's ray, scaled so that t is
  // linear view depth (GroundTruthScene's primary rays).
  auto ray_dir = [&](int x, int y) {
    return to_world * view.view_position(float(x + view.guard_px), float(y + view.guard_px), 1.0f);
  };
  const bool distance_kernel = params.kernel == ssdf::KernelType::Random ||
                               params.kernel == ssdf::KernelType::Halton ||
                               params.kernel == ssdf::KernelType::ExactImage || params.kernel == ssdf::KernelType::Grid;
  const std::vector<glm::vec3> cone =
      params.kernel == ssdf::KernelType::Directed ? ssdf::directed_directions(params) : std::vector<glm::vec3>{};

  std::vector<Visible> visible(pixels);
  auto t_trace = Clock::now();
  tbb::parallel_for(tbb::blocked_range<int>(0, H, 1), [&](const tbb::blocked_range<int>& range) {
    RTCIntersectContext plain;
    rtcInitIntersectContext(&plain);
    TruthFilter filt;
    rtcInitIntersectContext(&filt.context);
    filt.context.filter = truth_filter;
    filt.instances = instances.data();
    filt.allowed = allowed.data();
    for (int y = range.begin(); y != range.end(); ++y)
      for (int x = 0; x < W; ++x) {
        const size_t px = size_t(y) * size_t(W) + size_t(x);
        const glm::vec3 dir = ray_dir(x, y);
        RTCRayHit rh = ssdf::embree::make_ray(origin, dir, view.near, view.far);
        rtcIntersect1(top, &plain, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;  // no surface: NaN, id 0
        Visible& v = visible[px];
        v.t = rh.ray.tfar;
        v.instance = rh.hit.instID[0];
        v.prim = rh.hit.primID;
        const RayInstance& inst = instances[v.instance];
        const uint32_t A = inst.object_id;
        img.visible_depth[px] = v.t;
        img.visible_id[px] = A;
        v.queried = query.empty() || std::binary_search(query.begin(), query.end(), A);
        if (!v.queried || distance_kernel) continue;  // NaN, or the point queries below

        const glm::vec3 p = origin + v.t * dir;
        const float dir_len = glm::length(dir);
        float best = kInf;
        uint32_t best_id = 0;
        glm::vec3 best_point(kNaN);
        filt.object = A;
        filt.own_back_face = false;
        float t = 0.0f;
        uint32_t hit = 0;
        if (params.kernel == ssdf::KernelType::Directed) {
          // The visible face's world normal (normals take the inverse
          // transpose), turned towards the camera.
          glm::vec3 a, b, c;
          inst.bvh->triangle(v.prim, a, b, c);
          glm::vec3 n = glm::transpose(inst.world_to_object) * glm::cross(b - a, c - a);
          const float len = glm::length(n);
          n = len > 0.0f ? n / len : -dir / dir_len;
          if (glm::dot(n, dir) > 0.0f) n = -n;
          glm::vec3 tb, bb;
          ssdf::orthonormal_basis(n, tb, bb);
          for (const glm::vec3& l : cone) {
            const glm::vec3 d = glm::normalize(l.x * tb + l.y * bb + l.z * n);
            filt.dir = d;
            // Unit direction: t is metres. The filter skips A entirely, so
            // the ray may start exactly at p without self-hits.
            if (trace(top, filt, p, d, 0.0f, std::min(best, D), t, hit) && t < best) {
              best = t;
              best_id = instances[hit].object_id;
              best_point = p + t * d;
            }
          }
        } else {
          float t_start = v.t;
          if (params.kernel == ssdf::KernelType::XRayBack && !(inst.facing(v.prim, dir) > 0.0f)) {
            // Front-facing visible triangle: the ray leaves A at its next
            // back-facing hit. None: an open sheet, measured from p.
            filt.own_back_face = true;
            filt.dir = dir;
            if (trace(top, filt, origin, dir, v.t, view.far, t, hit)) t_start = t;
            filt.own_back_face = false;
          }
          filt.dir = dir;
          const float tfar = std::min(view.far, t_start + D / dir_len);
          if (trace(top, filt, origin, dir, t_start, tfar, t, hit)) {
            best = (t - t_start) * dir_len;
            best_id = instances[hit].object_id;
            best_point = origin + t * dir;
          }
        }
        if (best < D) {
          img.distance[px] = best;
          img.nearest_id[px] = best_id;
          if (witness) (*witness)[px] = best_point;
        } else {
          img.distance[px] = kInf;
        }
      }
  });
  stats.trace_ms += ms_since(t_trace);
  stats.primary_rays += pixels;
  if (!distance_kernel) return img;

  // The distance kernels: the nearest point of another object within D of
  // each queried p, out of core. After this call the top level may be gone.
  auto t_query = Clock::now();
  std::vector<glm::vec3> points;
  std::vector<uint32_t> exclude;
  std::vector<size_t> at;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t px = size_t(y) * size_t(W) + size_t(x);
      const Visible& v = visible[px];
      if (!v.queried || !std::isfinite(v.t)) continue;
      points.push_back(origin + v.t * ray_dir(x, y));
      exclude.push_back(instances[v.instance].object_id);
      at.push_back(px);
    }
  const std::vector<ssdf::PointQueryResult> found = closest_points(points, exclude, D);
  for (size_t i = 0; i < at.size(); ++i) {
    const ssdf::PointQueryResult& r = found[i];
    const size_t px = at[i];
    if (r.object_id != 0 && r.distance < D) {
      img.distance[px] = r.distance;
      img.nearest_id[px] = r.object_id;
      if (witness) (*witness)[px] = r.closest;
    } else {
      img.distance[px] = kInf;
    }
  }
  stats.point_queries += points.size();
  stats.query_ms += ms_since(t_query);
  return img;
}

}  // namespace vgr
