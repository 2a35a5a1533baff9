// Lambert shading of the colour image from depth-derived normals (client/shade.hpp).
#include <client/shade.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace client {

namespace {
struct V3 {
  float x, y, z;
};
V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
float dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
}  // namespace

void shade_lambert(std::span<uint8_t> rgba, int rows, std::span<const float> depth, const protocol::CameraMsg& cam,
                   const ShadeOptions& opt) {
  const int w = cam.width, h = cam.height;
  if (w < 1 || h < 1 || rows < h || rgba.size() != size_t(w) * size_t(rows) * 4 || depth.size() != size_t(w) * h)
    throw std::invalid_argument("shade_lambert: image " + std::to_string(rgba.size() / 4) + " px (" +
                                std::to_string(rows) + " rows) and depth " + std::to_string(depth.size()) +
                                " px do not fit a " + std::to_string(w) + "x" + std::to_string(h) + " camera");
  const float t = std::tan(cam.fov_y_deg * 3.14159265358979f / 360.0f);
  const float sx = 2.0f * t * float(w) / float(h) / float(w), sy = 2.0f * t / float(h);
  // View-space point of pixel (x, y) at linear depth z (the camera looks down -Z).
  auto point = [&](int x, int y) -> V3 {
    const float z = depth[size_t(y) * w + x];
    return {((float(x) + 0.5f) * sx - t * float(w) / float(h)) * z, (t - (float(y) + 0.5f) * sy) * z, -z};
  };
  auto has = [&](int x, int y) { return x >= 0 && y >= 0 && x < w && y < h && std::isfinite(depth[size_t(y) * w + x]); };
  V3 l{opt.light[0], opt.light[1], opt.light[2]};
  const float ll = std::sqrt(dot(l, l));
  l = {l.x / ll, l.y / ll, l.z / ll};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!has(x, y)) continue;
      const float z = depth[size_t(y) * w + x];
      const V3 p = point(x, y);
      // One-sided differences towards the neighbour of nearer depth, so a
      // silhouette does not bend the normal of the surface in front.
      auto side = [&](int dx, int dy) -> V3 {
        const bool a = has(x + dx, y + dy), b = has(x - dx, y - dy);
        if (!a && !b) return {0, 0, 0};
        const bool use_a = a && (!b || std::abs(depth[size_t(y + dy) * w + x + dx] - z) <=
                                           std::abs(depth[size_t(y - dy) * w + x - dx] - z));
        return use_a ? sub(point(x + dx, y + dy), p) : sub(p, point(x - dx, y - dy));
      };
      const V3 du = side(1, 0), dv = side(0, 1);
      V3 n = cross(dv, du);  // +x right, +y down the rows: dv x du faces the camera
      float nl = std::sqrt(dot(n, n));
      float lambert = 1.0f;
      if (nl > 0.0f && std::isfinite(nl)) {
        n = {n.x / nl, n.y / nl, n.z / nl};
        if (dot(n, p) > 0.0f) n = {-n.x, -n.y, -n.z};  // the visible side faces the camera
        lambert = std::max(0.0f, dot(n, l));
      }
      const float f = opt.ambient + (1.0f - opt.ambient) * lambert;
      uint8_t* px = &rgba[(size_t(y) * w + x) * 4];
      for (int c = 0; c < 3; ++c) px[c] = uint8_t(std::lround(std::clamp(float(px[c]) * f, 0.0f, 255.0f)));
    }
}

}  // namespace client
