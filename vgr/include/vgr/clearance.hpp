// vgr/clearance.hpp — model-wide clearance analysis (docs/architecture.md §10):
// every pair of objects closer than a clearance, with the exact distance and
// both witness points, over the whole package and not only what a view sees.
//
//   broad phase   the world boxes of the chunks (and of deformable objects,
//                 evaluated at the pose's time), sweep and prune on x with
//                 boxes dilated by the threshold: candidate chunk pairs of
//                 two different objects
//   order         chunks numbered along a Morton curve of their box centres;
//                 candidate pairs processed in that order in batches, so the
//                 chunks a batch needs are near each other and few
//   out of core   chunks decoded by vgr::ChunkStreamer (the renderer's
//                 streamer), kept with their BVHs in an LRU (vgr::LruBudget)
//                 under `cache_budget_bytes`; the next batch is prefetched
//   narrow phase  mesh_distance() per chunk pair on both cores (TBB), bounded
//                 by the best distance its object pair has so far
//
// The result is exact to float rounding on the package's geometry (the
// decoded, quantised vertices posed in world space); against the source model
// it is within the two objects' quantisation and tessellation bounds
// (error_bound_m says so). Penetration deeper than the touching tolerance
// and than that same geometric error is a hard clash at distance 0; pairs
// within the touching tolerance that do not penetrate are "touching". Objects
// wholly inside a closed other object without crossing surfaces are reported
// by their surface distance.
//
// Thread-safety: find_clearances() only reads the Package (whose load_chunk
// is thread-safe) and builds its own SceneState; it can run beside a renderer
// on another thread.
#pragma once

#include <vgr/format/package.hpp>

#include <glm/glm.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace vgr {

enum class ClearanceKind : uint8_t { Clearance = 0, Touching = 1, Hard = 2 };
const char* to_string(ClearanceKind kind);

struct ClearanceOptions {
  float threshold_m = 0.05f;          // report pairs at or below this distance
  float touching_m = 0.0f;            // at or below this and not penetrating: touching
  bool include_touching = true;       // false: touching pairs are left out
  std::vector<uint32_t> set_a, set_b; // both empty: all vs all; a only: a vs every other object; both: a vs b
  size_t max_pairs = 100000;          // more pairs: the closest max_pairs, complete = false
  uint64_t cache_budget_bytes = 256ull << 20;  // decoded chunks + their BVHs
  unsigned decode_workers = 0;        // 0 = one per hardware thread
  unsigned threads = 0;               // narrow phase; 0 = all cores
  double time_s = 0.0;                // the pose: animation time ...
  std::map<uint32_t, glm::mat4> overrides;  // ... and per-object transforms (object -> world)
};

struct ClearancePair {
  uint32_t a = 0, b = 0;              // object ids, a < b
  float distance_m = 0.0f;
  glm::vec3 witness_a{0.0f}, witness_b{0.0f};  // closest points, on a and on b (world)
  ClearanceKind kind = ClearanceKind::Clearance;
};

struct ClearanceProgress {
  uint64_t chunk_pairs_done = 0, chunk_pairs_total = 0;
  uint64_t chunks_decoded = 0;        // decodes so far (a chunk evicted and needed again counts twice)
  size_t pairs_found = 0;             // object pairs under the threshold so far
  double elapsed_ms = 0.0;
  uint64_t cache_bytes = 0;           // decoded chunks + BVHs held at the last batch (at most the budget)
};

struct ClearanceStats {
  uint64_t chunks = 0;                // chunks of the selected objects
  uint64_t candidate_chunk_pairs = 0; // broad-phase output
  uint64_t skipped_chunk_pairs = 0;   // pruned by their object pair's best distance
  uint64_t candidate_object_pairs = 0;
  uint64_t chunks_decoded = 0;
  uint64_t triangle_pairs = 0;        // exact triangle tests
  uint64_t cache_budget_bytes = 0, cache_peak_bytes = 0;
  double broad_ms = 0.0, decode_wait_ms = 0.0, bvh_ms = 0.0, narrow_ms = 0.0, total_ms = 0.0;
  double decode_ms = 0.0;             // decoder time summed over the streamer's workers
};

struct ClearanceReport {
  std::vector<ClearancePair> pairs;   // one per unordered object pair, by distance then (a, b)
  bool complete = true;               // false: cancelled, or more than max_pairs
  bool cancelled = false;
  float threshold_m = 0.0f;
  float error_bound_m = 0.0f;         // |reported - source-model distance| bound
  ClearanceStats stats;
};

// The stats as a JSON object (times, counts, cache figures).
std::string clearance_stats_json(const ClearanceStats& stats);

// Progress callback, called from the calling thread between batches (about
// every 100 ms of work); return false to cancel (the report is then partial,
// complete = false, cancelled = true).
using ClearanceProgressFn = std::function<bool(const ClearanceProgress&)>;

// Runs the analysis. Throws std::invalid_argument for bad options (threshold
// not finite or negative, unknown object ids, max_pairs 0) and PackageError
// when a chunk the analysis needs cannot be read (naming the file).
ClearanceReport find_clearances(const Package& package, const ClearanceOptions& options,
                                const ClearanceProgressFn& progress = {});

}  // namespace vgr
