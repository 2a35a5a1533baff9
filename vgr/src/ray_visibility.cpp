// The planner's visibility pass by ray casting (ray_visibility.hpp).
#include "ray_visibility.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

namespace vgr {

namespace {
constexpr float kInf = std::numeric_limits<float>::infinity();
}  // namespace

RayVisibilityPass::RayVisibilityPass(RayScene& scene, EnsureBvhs ensure_bvhs)
    : scene_(scene), ensure_(std::move(ensure_bvhs)) {}

void RayVisibilityPass::begin(const ssdf::ViewParams& view) {
  view_ = view;
  width_ = view.buffer_width();
  height_ = view.buffer_height();
  depth_.assign(size_t(width_) * size_t(height_), kInf);
  pyramids_valid_ = false;
}

std::vector<uint8_t> RayVisibilityPass::draw(std::span<const MeshDraw> draws, DrawMode mode) {
  std::vector<uint8_t> out;
  if (draws.empty()) return out;
  std::vector<uint32_t> units;
  units.reserve(draws.size());
  for (const MeshDraw& d : draws) units.push_back(d.unit);
  ensure_(units);
  std::vector<RayInstance> instances;
  std::vector<uint32_t> draw_of;  // instance -> draw index
  for (size_t i = 0; i < draws.size(); ++i) {
    RayInstance inst;
    inst.unit = draws[i].unit;
    inst.model = draws[i].model;
    inst.bvh = scene_.find(draws[i].unit);
    if (!inst.bvh || inst.bvh->triangle_count == 0) continue;
    instances.push_back(inst);
    draw_of.push_back(uint32_t(i));
  }
  std::vector<std::atomic<uint8_t>> passed(draws.size());
  if (!instances.empty()) {
    ssdf::embree::Scene top = scene_.make_top_level(instances);
    const glm::mat4 inv_view = glm::inverse(view_.view);
    const glm::vec3 origin(inv_view[3]);
    const glm::mat3 to_world(inv_view);
    // The GL pass clips a hair beyond the camera's far plane.
    const float far = view_.far * (1.0f + 1e-6f);
    tbb::parallel_for(tbb::blocked_range<int>(0, height_, 4), [&](const tbb::blocked_range<int>& rows) {
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      for (int j = rows.begin(); j != rows.end(); ++j)
        for (int i = 0; i < width_; ++i) {
          float& z = depth_[size_t(j) * size_t(width_) + size_t(i)];
          const glm::vec3 d = to_world * view_.view_position(float(i), float(j), 1.0f);
          // Only nearer surfaces replace the depth.
          RTCRayHit rh = ssdf::embree::make_ray(origin, d, view_.near, std::min(far, z));
          rtcIntersect1(top.get(), &ctx, &rh);
          if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || !(rh.ray.tfar < z)) continue;
          z = rh.ray.tfar;
          passed[draw_of[rh.hit.instID[0]]].store(1, std::memory_order_relaxed);
        }
    });
  }
  pyramids_valid_ = false;
  if (mode == DrawMode::WriteQuery) {
    out.resize(draws.size());
    for (size_t i = 0; i < draws.size(); ++i) out[i] = passed[i].load();
    queries_ += uint32_t(draws.size());
  }
  return out;
}

void RayVisibilityPass::build_pyramids() {
  level_size_.clear();
  occlusion_.clear();
  relevance_.clear();
  int w = width_, h = height_;
  std::vector<float> occ(depth_), rel(depth_.size());
  for (size_t p = 0; p < depth_.size(); ++p) rel[p] = std::isfinite(depth_[p]) ? depth_[p] : -kInf;
  level_size_.push_back({w, h});
  occlusion_.push_back(std::move(occ));
  relevance_.push_back(std::move(rel));
  while (w > 1 || h > 1) {
    const int nw = (w + 1) / 2, nh = (h + 1) / 2;
    for (auto* pyr : {&occlusion_, &relevance_}) {
      const std::vector<float>& src = pyr->back();
      std::vector<float> dst(size_t(nw) * size_t(nh));
      for (int y = 0; y < nh; ++y)
        for (int x = 0; x < nw; ++x) {
          float m = -kInf;
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
              const int sx = std::min(2 * x + dx, w - 1), sy = std::min(2 * y + dy, h - 1);
              m = std::max(m, src[size_t(sy) * size_t(w) + size_t(sx)]);
            }
          dst[size_t(y) * size_t(nw) + size_t(x)] = m;
        }
      pyr->push_back(std::move(dst));
    }
    w = nw;
    h = nh;
    level_size_.push_back({w, h});
  }
  pyramids_valid_ = true;
}

bool RayVisibilityPass::box_passes(const Aabb& box, const std::vector<std::vector<float>>& pyramid) const {
  // Corners in view space: their nearest linear depth, and their pixels.
  float zmin = kInf;
  bool behind = false, in_front = false;
  float x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
  for (int c = 0; c < 8; ++c) {
    const glm::vec3 p((c & 1) ? box.max.x : box.min.x, (c & 2) ? box.max.y : box.min.y,
                      (c & 4) ? box.max.z : box.min.z);
    const glm::vec4 v = view_.view * glm::vec4(p, 1.0f);
    const float z = -v.z;
    zmin = std::min(zmin, z);
    if (z <= view_.near) {
      behind = true;
      continue;
    }
    in_front = true;
    const glm::vec4 clip = view_.projection * v;
    const float px = (clip.x / clip.w * 0.5f + 0.5f) * float(width_);
    const float py = (clip.y / clip.w * 0.5f + 0.5f) * float(height_);
    x0 = std::min(x0, px);
    x1 = std::max(x1, px);
    y0 = std::min(y0, py);
    y1 = std::max(y1, py);
  }
  if (!in_front) return false;  // entirely behind the near plane: clipped away
  int ix0 = 0, iy0 = 0, ix1 = width_ - 1, iy1 = height_ - 1;
  if (!behind) {
    // Pixels whose centre the projected box may cover (one pixel of slack
    // on each side for rounding).
    ix0 = std::max(0, int(std::floor(x0)) - 1);
    iy0 = std::max(0, int(std::floor(y0)) - 1);
    ix1 = std::min(width_ - 1, int(std::floor(x1)) + 1);
    iy1 = std::min(height_ - 1, int(std::floor(y1)) + 1);
    if (ix0 > ix1 || iy0 > iy1) return false;  // off screen
  }
  const float z = std::max(zmin, view_.near) * (1.0f - 1e-6f);
  // The level where the rectangle spans at most 2 x 2 texels.
  int level = 0;
  while (level + 1 < int(pyramid.size()) && ((ix1 >> level) - (ix0 >> level) > 1 || (iy1 >> level) - (iy0 >> level) > 1))
    ++level;
  const int w = level_size_[size_t(level)].first;
  const std::vector<float>& t = pyramid[size_t(level)];
  for (int y = iy0 >> level; y <= (iy1 >> level); ++y)
    for (int x = ix0 >> level; x <= (ix1 >> level); ++x)
      if (t[size_t(y) * size_t(w) + size_t(x)] >= z) return true;
  return false;
}

std::vector<uint8_t> RayVisibilityPass::query_boxes(std::span<const Aabb> boxes, BoxTest test) {
  std::vector<uint8_t> out(boxes.size(), 0);
  if (boxes.empty()) return out;
  if (!pyramids_valid_) build_pyramids();
  const auto& pyramid = test == BoxTest::Occlusion ? occlusion_ : relevance_;
  tbb::parallel_for(size_t(0), boxes.size(), [&](size_t i) { out[i] = box_passes(boxes[i], pyramid) ? 1 : 0; });
  queries_ += uint32_t(boxes.size());
  return out;
}

}  // namespace vgr
