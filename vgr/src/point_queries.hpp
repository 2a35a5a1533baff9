// vgr/src/point_queries.hpp — closest-point queries out of core (internal;
// docs/architecture.md §11): over the per-unit Embree BVHs of RayScene,
// built only for the units a query can reach, instead of one BVH over the
// whole scene.
//
// Per batch of points (Morton order, so a batch's units are near each other
// and fit the cache budget together), two rounds:
//   1. each point queries the unit whose world box is nearest (the manifest's
//      rest-pose hierarchy, best first; moved chunks and deformables one by
//      one): an upper bound b on its distance (or max_distance);
//   2. each point queries every other unit whose box is within b.
// Round 2 finds the exact nearest point: any closer triangle lies in a unit
// whose box is closer than b. Queries run in each unit's object space (the
// point moved by the inverse transform; distances scale by a similarity
// transform's factor); a transform that is not a similarity (shear,
// non-uniform scale) is answered by brute force over the unit's triangles in
// world space, still exact.
#pragma once

#include "ray_scene.hpp"
#include "render_units.hpp"

#include <ssdf/reference/groundtruth.hpp>

#include <glm/glm.hpp>

#include <functional>
#include <span>
#include <vector>

namespace vgr {

struct PointQueryStats {
  uint64_t unit_queries = 0;   // (point, unit) BVH queries
  uint32_t units_reached = 0;  // distinct units queried
  uint32_t batches = 0;
};

// exclude_objects: the object each query skips (0 = none): empty (none),
// one id for every point, or one per point (the ground truth's A(x)).
// ensure_bvhs(units): make every listed unit's BVH present in `scene` (and
// mark it used) — the renderer's builder (decode from the CPU cache or the
// package). Called once per round per batch, after scene.begin_frame().
std::vector<ssdf::PointQueryResult> query_points_out_of_core(
    RayScene& scene, const RenderUnits& units, std::span<const glm::vec3> points, float max_distance,
    std::span<const uint32_t> exclude_objects, std::span<const uint32_t> environment,
    const std::function<void(const std::vector<uint32_t>&)>& ensure_bvhs, PointQueryStats& stats);

}  // namespace vgr
