// Per-pixel geometric truth (GroundTruthScene::trace_visible, ::render): the
// camera ray of every pixel, then the quantity of the requested kernel over
// the true triangles (ssdf/reference/groundtruth.hpp).
#include "embree_scene.hpp"
#include <ssdf/stopwatch.hpp>

#include <chrono>

namespace ssdf {

using namespace embree_detail;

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

std::vector<glm::vec3> directed_directions(const KernelParams& params) {
  if (!params.directed_cone) return {glm::vec3(0, 0, 1)};
  std::vector<glm::vec3> cone;
  const int n = std::max(1, params.samples);
  const float cos_max = std::cos(glm::radians(std::clamp(params.cone_half_angle_deg, 0.0f, 90.0f)));
  for (int i = 0; i < n; ++i) {
    float u = radical_inverse(uint32_t(i), 2), v = radical_inverse(uint32_t(i), 3);
    float ct = 1.0f - u * (1.0f - cos_max);
    float st = std::sqrt(std::max(0.0f, 1.0f - ct * ct));
    float phi = 2.0f * float(M_PI) * v;
    cone.push_back(glm::vec3(st * std::cos(phi), st * std::sin(phi), ct));
  }
  return cone;
}

void orthonormal_basis(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
  float sign = std::copysign(1.0f, n.z);
  float a = -1.0f / (sign + n.z);
  float bb = n.x * n.y * a;
  t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  b = glm::vec3(bb, sign + n.y * n.y * a, -n.y);
}

GroundTruthImage GroundTruthScene::render(const ViewParams& view, const KernelParams& params, int threads) const {
  if (!committed()) throw GroundTruthError("GroundTruthScene: commit() before render()");
  if (view.width <= 0 || view.height <= 0) throw std::invalid_argument("GroundTruthScene::render: empty view");
  if (!(params.radius_m > 0.0f)) throw std::invalid_argument("GroundTruthScene::render: radius must be > 0");
  const auto t0 = Clock::now();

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

  const std::vector<glm::vec3> cone =
      params.kernel == KernelType::Directed ? directed_directions(params) : std::vector<glm::vec3>{};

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
          const PointQueryResult r = closest_point_query(s, p, A, allowed.data(), D);
          best = r.distance;
          best_id = r.object_id;
          break;
        }
        case KernelType::Directed: {
          glm::vec3 n = s.face_normal(geom_p, prim_p);
          float len = glm::length(n);
          n = len > 0.0f ? n / len : -dir / dir_len;
          if (glm::dot(n, dir) > 0.0f) n = -n;  // towards the camera
          glm::vec3 t, b;
          orthonormal_basis(n, t, b);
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

  img.ms = ms_since(t0);
  return img;
}

}  // namespace ssdf
