// vgr/src/ray_capture.hpp — the A-buffer by Embree ray casting (internal;
// docs/architecture.md §11): for every pixel of the guarded buffer, every
// intersection along its pixel-centre ray within [near, far] — the same
// fragments the rasterised A-buffer stores (ssdf/abuffer.hpp: each fragment's
// depth is where the pixel-centre ray meets its triangle), with object id,
// facing bit and, on request, a reference into a table of the triangles the
// rays hit. The result is a ssdf::FragmentBufferData in the layout every
// kernel reads (ssdf/fragment_buffer.hpp), so the kernels run unchanged.
//
// Where the two differ: pixels whose centre lies on a triangle edge (GL's
// top-left fill rule vs Embree's watertight test) and depths within float
// rounding (the ray's t vs the rasteriser's plane intersection).
//
// Cost follows the pixels: one ray per pixel through a two-level BVH (the
// resident units' instances), every hit collected by a context filter that
// rejects it so traversal goes on. Rows run on all cores (TBB).
#pragma once

#include "ray_scene.hpp"

#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>

#include <cstdint>
#include <vector>

namespace vgr {

struct RayCaptureStats {
  uint64_t rays = 0;
  uint64_t fragments = 0;
  uint64_t duplicate_hits = 0;     // the same triangle reported twice on one ray (dropped)
  uint32_t max_depth_complexity = 0;
  uint64_t triangles = 0;          // entries of the hit-triangle table (triangle refs only)
  double trace_ms = 0.0;           // rays + per-pixel sort (all cores)
  double assemble_ms = 0.0;        // offsets, concatenation, triangle table
};

// Traces `view`'s buffer pixels through `top` (RayScene::top_level) whose
// instance k is instances[k]. triangle_refs: also fill data.triangle_refs /
// data.triangles (view-space corners of each hit triangle, ssdf
// kTriangleFloats per entry).
ssdf::FragmentBufferData ray_capture(RTCScene top, const std::vector<RayInstance>& instances,
                                     const ssdf::ViewParams& view, bool triangle_refs, RayCaptureStats& stats);

}  // namespace vgr
