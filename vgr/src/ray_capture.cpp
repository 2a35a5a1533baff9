// The ray-cast A-buffer (ray_capture.hpp).
#include "ray_capture.hpp"

#include "stopwatch.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace vgr {

namespace {

struct Hit {
  float t;
  uint32_t instance;
  uint32_t prim;
};

// Embree hands our context pointer to the filter; RTCIntersectContext must
// come first so the cast back is valid (Embree's tutorials do the same).
struct CollectContext {
  RTCIntersectContext context;
  std::vector<Hit>* hits = nullptr;
};

// Every hit is recorded and rejected, so traversal goes on to the next one
// and the ray's tfar stays at the far plane: all intersections in [near, far].
void collect_hits(const RTCFilterFunctionNArguments* args) {
  auto* ctx = reinterpret_cast<CollectContext*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    ctx->hits->push_back({RTCRayN_tfar(args->ray, args->N, i), RTCHitN_instID(args->hit, args->N, i, 0),
                          RTCHitN_primID(args->hit, args->N, i)});
    args->valid[i] = 0;
  }
}

}  // namespace

ssdf::FragmentBufferData ray_capture(RTCScene top, const std::vector<RayInstance>& instances,
                                     const ssdf::ViewParams& view, bool triangle_refs, RayCaptureStats& stats) {
  const int W = view.buffer_width(), H = view.buffer_height();
  const size_t pixels = size_t(W) * size_t(H);
  ssdf::FragmentBufferData out;
  out.width = W;
  out.height = H;
  out.visible_depth.assign(pixels, std::numeric_limits<float>::infinity());
  out.visible_id.assign(pixels, 0u);
  out.visible_normal.assign(pixels, glm::vec4(0.0f, 0.0f, 1.0f, 0.0f));

  const glm::mat4 inv_view = glm::inverse(view.view);
  const glm::vec3 origin(inv_view[3]);
  const glm::mat3 to_world(inv_view);
  const glm::mat3 to_view(view.view);

  // Per row: its fragments (pixel order) and per-pixel counts; refs as
  // (instance, prim) keys until the table is known.
  struct Row {
    std::vector<ssdf::Fragment> fragments;
    std::vector<uint64_t> keys;
    std::vector<uint32_t> counts;
    uint64_t duplicates = 0;
  };
  std::vector<Row> rows(static_cast<size_t>(H));
  auto t_trace = Clock::now();
  tbb::parallel_for(tbb::blocked_range<int>(0, H, 1), [&](const tbb::blocked_range<int>& range) {
    std::vector<Hit> hits;
    hits.reserve(64);
    CollectContext ctx;
    rtcInitIntersectContext(&ctx.context);
    ctx.context.filter = collect_hits;
    ctx.hits = &hits;
    for (int j = range.begin(); j != range.end(); ++j) {
      Row& row = rows[size_t(j)];
      row.counts.assign(size_t(W), 0u);
      for (int i = 0; i < W; ++i) {
        // The rasteriser's pixel-centre ray (abuf_pixel_ray in
        // abuffer_common.glsl), view-space z = -1 so that t is linear depth.
        const glm::vec3 r = view.view_position(float(i), float(j), 1.0f);
        const glm::vec3 d = to_world * r;
        RTCRayHit rh = ssdf::embree::make_ray(origin, d, view.near, view.far);
        hits.clear();
        rtcIntersect1(top, &ctx.context, &rh);
        if (hits.empty()) continue;
        // Depth order, then one fragment per triangle (a BVH may report a
        // primitive referenced from two leaves twice).
        std::sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) {
          if (a.instance != b.instance) return a.instance < b.instance;
          if (a.prim != b.prim) return a.prim < b.prim;
          return a.t < b.t;
        });
        size_t n = 0;
        for (size_t k = 0; k < hits.size(); ++k) {
          if (n > 0 && hits[n - 1].instance == hits[k].instance && hits[n - 1].prim == hits[k].prim) {
            ++row.duplicates;
            continue;
          }
          hits[n++] = hits[k];
        }
        hits.resize(n);
        const size_t p = size_t(j) * size_t(W) + size_t(i);
        size_t nearest = 0;
        for (size_t k = 0; k < hits.size(); ++k) {
          const Hit& h = hits[k];
          const RayInstance& inst = instances[h.instance];
          const uint32_t id_flags = (inst.object_id & ssdf::kObjectIdMask) |
                                    (inst.facing(h.prim, d) < 0.0f ? ssdf::kFrontFacingBit : 0u);
          row.fragments.push_back({h.t, id_flags});
          if (triangle_refs) row.keys.push_back((uint64_t(h.instance) << 32) | h.prim);
          const Hit& best = hits[nearest];
          const uint32_t best_id = instances[best.instance].object_id;
          if (k > 0 && (h.t < best.t || (h.t == best.t && inst.object_id < best_id))) nearest = k;
        }
        row.counts[size_t(i)] = uint32_t(hits.size());
        const Hit& v = hits[nearest];
        const RayInstance& vi = instances[v.instance];
        glm::vec3 a, b, c;
        vi.bvh->triangle(v.prim, a, b, c);
        // Normals transform with the inverse transpose; turned to face the camera.
        glm::vec3 nv = to_view * (glm::transpose(vi.world_to_object) * glm::cross(b - a, c - a));
        const float len = glm::length(nv);
        nv = len > 0.0f ? nv / len : glm::vec3(0.0f, 0.0f, 1.0f);
        if (glm::dot(nv, r) > 0.0f) nv = -nv;
        out.visible_depth[p] = v.t;
        out.visible_id[p] = vi.object_id & ssdf::kObjectIdMask;
        out.visible_normal[p] = glm::vec4(nv, 0.0f);
      }
    }
  });
  stats.trace_ms = ms_since(t_trace);
  stats.rays = pixels;

  auto t_assemble = Clock::now();
  out.offsets.resize(pixels + 1);
  std::vector<uint64_t> row_first(size_t(H) + 1, 0);
  uint64_t total = 0, duplicates = 0;
  uint32_t max_dc = 0;
  for (int j = 0; j < H; ++j) {
    row_first[size_t(j)] = total;
    const Row& row = rows[size_t(j)];
    for (int i = 0; i < W; ++i) {
      out.offsets[size_t(j) * size_t(W) + size_t(i)] = uint32_t(total);
      total += row.counts[size_t(i)];
      max_dc = std::max(max_dc, row.counts[size_t(i)]);
    }
    duplicates += row.duplicates;
  }
  if (total >= (uint64_t(1) << 32))
    throw std::invalid_argument("ray capture: " + std::to_string(total) +
                                " fragments exceed the 32-bit fragment offsets; lower the resolution");
  out.offsets[pixels] = uint32_t(total);
  row_first[size_t(H)] = total;
  out.fragments.resize(total);
  std::vector<uint64_t> keys(triangle_refs ? total : 0);
  tbb::parallel_for(0, H, [&](int j) {
    const Row& row = rows[size_t(j)];
    std::copy(row.fragments.begin(), row.fragments.end(), out.fragments.begin() + std::ptrdiff_t(row_first[size_t(j)]));
    if (triangle_refs)
      std::copy(row.keys.begin(), row.keys.end(), keys.begin() + std::ptrdiff_t(row_first[size_t(j)]));
  });
  if (triangle_refs && total > 0) {
    // The table: each hit triangle once, in (instance, prim) order, with its
    // corners in view space (model and view applied) like the rasterised
    // capture's table (abuffer_triangles.comp).
    std::vector<uint64_t> table_keys = keys;
    tbb::parallel_sort(table_keys.begin(), table_keys.end());
    table_keys.erase(std::unique(table_keys.begin(), table_keys.end()), table_keys.end());
    out.triangles.resize(table_keys.size() * ssdf::kTriangleFloats);
    tbb::parallel_for(size_t(0), table_keys.size(), [&](size_t e) {
      const RayInstance& inst = instances[uint32_t(table_keys[e] >> 32)];
      glm::vec3 corner[3];
      inst.bvh->triangle(uint32_t(table_keys[e]), corner[0], corner[1], corner[2]);
      float* dst = out.triangles.data() + e * ssdf::kTriangleFloats;
      for (int k = 0; k < 3; ++k) {
        const glm::vec4 v = view.view * (inst.model * glm::vec4(corner[k], 1.0f));
        dst[3 * k] = v.x;
        dst[3 * k + 1] = v.y;
        dst[3 * k + 2] = v.z;
      }
    });
    out.triangle_refs.resize(total);
    tbb::parallel_for(size_t(0), size_t(total), [&](size_t f) {
      out.triangle_refs[f] =
          uint32_t(std::lower_bound(table_keys.begin(), table_keys.end(), keys[f]) - table_keys.begin());
    });
    stats.triangles = table_keys.size();
  }
  stats.assemble_ms = ms_since(t_assemble);
  stats.fragments = total;
  stats.duplicate_hits = duplicates;
  stats.max_depth_complexity = max_dc;
  return out;
}

}  // namespace vgr
