// ssdf/grid_octree.hpp — the grid kernel's sparse octree over the fragment
// points, built on the CPU (docs/architecture.md §4). Pure CPU: no GL.
//
// The GPU writes every fragment's view-space point (kernel_grid_build.comp,
// GRID_POINTS); build_grid_octree() sorts them into an octree whose nodes
// are contiguous ranges of the Morton-sorted points, and pack_grid_octree()
// turns it into the texels kernel_grid_tree.comp reads.
#pragma once

#include <ssdf/shader_interface.hpp>

#include <array>
#include <cstdint>
#include <vector>

namespace ssdf {

// A point: view-space xyz, w = object id bits (0 = no point): the bits of a
// GridEntry, as the GPU writes them (kernel_grid_build.comp, GRID_POINTS).
using OctreePoint = std::array<float, 4>;
static_assert(sizeof(OctreePoint) == sizeof(GridEntry));

// One node as the builder lays it out (pack_grid_octree turns it into the
// query's records).
struct OctreeNode {
  float lo[4];       // box min, w = parent index (uint bits; the root's is 0)
  float hi[4];       // box max, w = first child / first point in `sorted` (uint bits)
  uint32_t info[4];  // count | kOctreeLeaf, min id, max id, unused
};
static_assert(sizeof(OctreeNode) == 48);

inline constexpr uint32_t kOctreeLeaf = 0x80000000u;  // info[0]: the node is a leaf
// Points per leaf: what one query step reads (16 texels = 16 entries or 8
// child records of 2 texels), so a leaf is one step.
inline constexpr uint32_t kOctreeLeafSize = 16;
// Children per inner node at most (the query evaluates all of them in one step).
inline constexpr uint32_t kOctreeMaxChildren = 8;
// The build's key: a Morton code of 16 bits per axis (cells of 1/65536 of
// the scene's extent; points that share one are split by count), so the
// radix sort takes four 12-bit passes.
inline constexpr int kOctreeMortonBits = 16;
// The query's meta word (kernel_grid_tree.comp): count | kOctreeMetaLeaf |
// sole id << kOctreeSoleIdShift (both in ssdf/shader_interface.hpp, with the
// record layout, OctreeRecord / OctreeLink); a sole id must stay below this.
inline constexpr uint32_t kOctreeSoleIdLimit = 1u << (32 - kOctreeSoleIdShift);

// The Morton frame of a point set: its bounding cube, kOctreeMortonBits
// cells per axis. code() interleaves the cell coordinates (x in bit 0).
struct OctreeMortonFrame {
  float lo[3] = {0, 0, 0};
  float scale = 0.0f;  // cells per metre (0 for a single point)
  // The bounding cube of the given points (all of them: filter first).
  static OctreeMortonFrame of(const std::vector<OctreePoint>& points);
  uint64_t code(const float* p) const;
};

// Sparse octree over the points of `points` with id != 0 and, where
// `environment_set` is not empty, id in it. Points are ordered by their
// Morton code in the bounding cube of the kept points (stable: equal codes
// keep their input order), so every node is a contiguous range of `sorted`;
// a level where all points fall in one octant makes no node; a range the
// codes cannot separate (equal codes) is cut into <= 8 consecutive parts.
// Leaves hold <= kOctreeLeafSize points, inner nodes <= kOctreeMaxChildren
// children, stored contiguously after their parent (node 0 is the root).
// Boxes and id ranges are those of the subtree's points. Writes the kept
// points in leaf order to `sorted`. An empty input gives a single empty leaf.
std::vector<OctreeNode> build_grid_octree(const std::vector<OctreePoint>& points, std::vector<OctreePoint>& sorted,
                                          const std::vector<uint32_t>& environment_set);

// The query's texels (kernel_grid_tree.comp): 2 record texels per node
// (OctreeRecord: lo.xyz + first, hi.xyz + meta), then 1 link texel per node
// (OctreeLink: parent, first, meta, 0), then the sorted points (xyz, id bits).
std::vector<std::array<uint32_t, 4>> pack_grid_octree(const std::vector<OctreeNode>& nodes,
                                                      const std::vector<OctreePoint>& sorted);

}  // namespace ssdf
