// vgr/src/ray_truth.hpp — the geometric ground truth out of core (internal;
// docs/architecture.md §12): the quantities of ssdf/reference/groundtruth.hpp
// (GroundTruthScene::render), computed over a frame's two-level ray scene
// (ray_scene.hpp: one instance per unit the frame planner found relevant)
// instead of one BVH over every chunk of the scene.
//
// Why the frame's units suffice: the planner's set is conservative for the
// kernel asked for (frame_planner.cpp). Every triangle within D of a visible
// point lies in a unit whose D-dilated box contains that point, so it passes
// the relevance test; directed and xray-back, which read beyond D of the
// visible point, get every unit of the D-dilated frustum, and each of their
// rays stays inside it. So the truth over those units equals the truth over
// the whole scene.
//
// The per-pixel steps follow GroundTruthScene::render: the primary ray of
// the pixel centre through the top level (visible point p, object A, face
// normal), then for the distance kernels (random, halton, exact-image, grid)
// the nearest point of another object within D — asked of
// `closest_points`, the out-of-core point queries (point_queries.hpp), one
// query per pixel skipping its own A — and for directed, xray and xray-back
// rays through the top level with a context filter that reads each hit's
// instance (object id, environment flag, facing as GL decides it).
#pragma once

#include "ray_scene.hpp"

#include <ssdf/camera.hpp>
#include <ssdf/kernels.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <glm/glm.hpp>

#include <functional>
#include <span>
#include <vector>

namespace vgr {

// closest_points(points, exclude, max_distance): for each point the nearest
// point within max_distance on an object other than exclude[i] (in the
// environment set), as query_points_out_of_core answers.
using ClosestPoints = std::function<std::vector<ssdf::PointQueryResult>(
    std::span<const glm::vec3> points, std::span<const uint32_t> exclude, float max_distance)>;

struct RayTruthStats {
  double trace_ms = 0.0;   // primary rays (+ directed / xray rays)
  double query_ms = 0.0;   // the distance kernels' point queries
  uint64_t primary_rays = 0;
  uint64_t point_queries = 0;
};

// The truth image of camera pixels (GL row order, the guard band left out,
// like GroundTruthScene::render). `top` and `instances` are the frame's
// two-level scene (RayScene::top_level / instances()); they are read only
// before closest_points is first called, which may evict BVHs. witness, when
// given, receives the world-space point each finite distance was measured to
// (NaN elsewhere).
ssdf::GroundTruthImage ray_truth(RTCScene top, const std::vector<RayInstance>& instances,
                                 const ssdf::ViewParams& view, const ssdf::KernelParams& params,
                                 const ClosestPoints& closest_points, std::vector<glm::vec3>* witness,
                                 RayTruthStats& stats);

}  // namespace vgr
