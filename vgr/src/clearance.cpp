// Model-wide clearance analysis: broad phase, out-of-core order, narrow phase
// (vgr/clearance.hpp, docs/architecture.md §10).
#include <vgr/clearance.hpp>

#include <vgr/mesh_distance.hpp>
#include <vgr/residency.hpp>
#include <vgr/scene_state.hpp>
#include <vgr/streamer.hpp>

#include "stopwatch.hpp"

#include <nlohmann/json.hpp>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <unordered_map>
#include <tuple>
#include <unordered_set>

namespace vgr {

const char* to_string(ClearanceKind kind) {
  switch (kind) {
    case ClearanceKind::Clearance: return "clearance";
    case ClearanceKind::Touching: return "touching";
    case ClearanceKind::Hard: return "hard";
  }
  return "clearance";
}

std::string clearance_stats_json(const ClearanceStats& s) {
  nlohmann::ordered_json j;
  j["chunks"] = s.chunks;
  j["candidate_chunk_pairs"] = s.candidate_chunk_pairs;
  j["skipped_chunk_pairs"] = s.skipped_chunk_pairs;
  j["candidate_object_pairs"] = s.candidate_object_pairs;
  j["chunks_decoded"] = s.chunks_decoded;
  j["triangle_pairs"] = s.triangle_pairs;
  j["cache_budget_bytes"] = s.cache_budget_bytes;
  j["cache_peak_bytes"] = s.cache_peak_bytes;
  j["ms"] = {{"broad", s.broad_ms}, {"decode_wait", s.decode_wait_ms}, {"decode_workers", s.decode_ms},
             {"bvh", s.bvh_ms}, {"narrow", s.narrow_ms}, {"total", s.total_ms}};
  return j.dump();
}

namespace {

using Clock = std::chrono::steady_clock;

// A piece of geometry the analysis pairs up: one chunk, or one deformable
// object's evaluated mesh.
struct Unit {
  uint32_t object = 0;
  uint32_t chunk = 0;         // chunk index (deformable: the object's first chunk, for ordering only)
  int deformable = -1;        // index into SceneState::deformables(), or -1
  Aabb box;                   // world
  uint64_t est_bytes = 0;     // BVH estimate, for batching
  uint32_t rank = 0;          // position along the Morton curve
};

struct ChunkPair {
  uint32_t u, v;              // units, object(u) < object(v)
  float box_distance;
};

struct PairBest {
  MeshDistance d;             // distance = the best so far (starts at the threshold)
  uint32_t unit_a = 0, unit_b = 0;
  bool penetrating = false;
};

uint64_t object_pair_key(uint32_t a, uint32_t b) { return (uint64_t(a) << 32) | b; }

// 30-bit Morton code of a point in the unit cube (10 bits per axis).
uint32_t morton(const glm::vec3& p01) {
  auto spread = [](uint32_t x) {
    x &= 0x3ffu;
    x = (x | (x << 16)) & 0x030000ffu;
    x = (x | (x << 8)) & 0x0300f00fu;
    x = (x | (x << 4)) & 0x030c30c3u;
    x = (x | (x << 2)) & 0x09249249u;
    return x;
  };
  auto q = [](float f) { return uint32_t(std::clamp(f, 0.0f, 1.0f) * 1023.0f); };
  return (spread(q(p01.x)) << 2) | (spread(q(p01.y)) << 1) | spread(q(p01.z));
}

// BVH bytes of a chunk: 36 B of corners + 4 B of index per triangle and about
// one 32 B node per two triangles (leaves of up to four).
uint64_t bvh_bytes_estimate(uint64_t triangles) { return triangles * 56 + 64; }

TriangleBvh world_bvh(const ChunkMesh& mesh, const glm::mat4& to_world) {
  std::vector<float> world(mesh.positions.size());
  const glm::dmat4 m(to_world);
  for (size_t v = 0; v < mesh.vertex_count(); ++v) {
    const glm::dvec4 p = m * glm::dvec4(mesh.positions[v * 3], mesh.positions[v * 3 + 1], mesh.positions[v * 3 + 2], 1.0);
    world[v * 3] = float(p.x);
    world[v * 3 + 1] = float(p.y);
    world[v * 3 + 2] = float(p.z);
  }
  return TriangleBvh(world, mesh.indices);
}

void check_ids(const Manifest& m, const std::vector<uint32_t>& ids, const char* what) {
  for (uint32_t id : ids)
    if (!m.find_object(id))
      throw std::invalid_argument(std::string("clearance: ") + what + ": object " + std::to_string(id) +
                                  " is not in the scene");
}

}  // namespace

ClearanceReport find_clearances(const Package& package, const ClearanceOptions& opt,
                                const ClearanceProgressFn& progress) {
  const auto t_start = Clock::now();
  const Manifest& man = package.manifest();
  if (!std::isfinite(opt.threshold_m) || opt.threshold_m < 0.0f)
    throw std::invalid_argument("clearance: threshold must be finite and >= 0 (got " +
                                std::to_string(opt.threshold_m) + ")");
  if (!std::isfinite(opt.touching_m) || opt.touching_m < 0.0f)
    throw std::invalid_argument("clearance: touching tolerance must be finite and >= 0");
  if (opt.max_pairs == 0) throw std::invalid_argument("clearance: max_pairs must be >= 1");
  check_ids(man, opt.set_a, "set a");
  check_ids(man, opt.set_b, "set b");

  ClearanceReport report;
  report.threshold_m = opt.threshold_m;
  // Both objects' vertices may each be off by their chunks' quantisation
  // bound and, for curved source geometry (STEP, IFC), by the import's
  // tessellation; the arithmetic is double over float vertices.
  report.error_bound_m = 2.0f * (man.max_error_m + man.tessellation_error_m);
  ClearanceStats& st = report.stats;
  st.cache_budget_bytes = opt.cache_budget_bytes;

  SceneState state(package);
  state.update(opt.time_s, opt.overrides);

  // Which pairs are wanted.
  const size_t n_obj = man.objects.size();
  std::vector<uint8_t> in_a(n_obj + 1, 0), in_b(n_obj + 1, 0);
  const bool all_a = opt.set_a.empty() && opt.set_b.empty();
  for (uint32_t id : opt.set_a) in_a[id] = 1;
  for (uint32_t id : opt.set_b) in_b[id] = 1;
  if (all_a) std::fill(in_a.begin(), in_a.end(), 1);
  if (opt.set_b.empty()) std::fill(in_b.begin(), in_b.end(), 1);  // a vs everything
  if (opt.set_a.empty()) std::fill(in_a.begin(), in_a.end(), 1);  // b vs everything
  auto wanted = [&](uint32_t x, uint32_t y) { return (in_a[x] && in_b[y]) || (in_a[y] && in_b[x]); };

  // ---- units ------------------------------------------------------------------
  std::vector<Unit> units;
  std::vector<int> deformable_of(n_obj + 1, -1);
  for (size_t i = 0; i < state.deformables().size(); ++i) deformable_of[state.deformables()[i].object_id] = int(i);
  for (const ObjectInfo& o : man.objects) {
    if (!in_a[o.id] && !in_b[o.id]) continue;
    if (deformable_of[o.id] >= 0) {
      const SceneState::Deformable& d = state.deformables()[size_t(deformable_of[o.id])];
      if (d.world_bounds.empty()) continue;
      units.push_back({o.id, o.chunks.empty() ? 0u : o.chunks.front(), deformable_of[o.id], d.world_bounds,
                       bvh_bytes_estimate(d.model->indices().size() / 3), 0});
      continue;
    }
    for (uint32_t c : o.chunks) {
      const Aabb& box = state.chunk_bounds().world[c];
      if (box.empty() || man.chunks[c].triangles == 0) continue;
      units.push_back({o.id, c, -1, box, bvh_bytes_estimate(man.chunks[c].triangles), 0});
    }
  }
  st.chunks = units.size();

  // ---- broad phase: sweep and prune on x -----------------------------------------
  const auto t_broad = Clock::now();
  const float thr = opt.threshold_m;
  std::vector<uint32_t> by_x(units.size());
  std::iota(by_x.begin(), by_x.end(), 0u);
  std::sort(by_x.begin(), by_x.end(), [&](uint32_t l, uint32_t r) {
    return units[l].box.min.x < units[r].box.min.x || (units[l].box.min.x == units[r].box.min.x && l < r);
  });
  std::vector<ChunkPair> pairs;
  std::vector<uint32_t> active;
  const double thr2 = double(thr) * double(thr);
  for (uint32_t i : by_x) {
    const Unit& ui = units[i];
    // Drop the boxes that end (dilated) before this one starts.
    active.erase(std::remove_if(active.begin(), active.end(),
                                [&](uint32_t j) { return units[j].box.max.x + thr < ui.box.min.x; }),
                 active.end());
    for (uint32_t j : active) {
      const Unit& uj = units[j];
      if (uj.object == ui.object || !wanted(ui.object, uj.object)) continue;
      const double d2 = box_distance_squared(ui.box.min, ui.box.max, uj.box.min, uj.box.max);
      if (d2 > thr2) continue;
      const bool i_first = ui.object < uj.object;
      pairs.push_back({i_first ? i : j, i_first ? j : i, float(std::sqrt(d2))});
    }
    active.push_back(i);
  }
  st.candidate_chunk_pairs = pairs.size();

  // ---- order: Morton ranks, pairs by (lower rank, higher rank) -------------------
  Aabb scene_box;
  for (const Unit& u : units) scene_box.add(u.box);
  {
    const glm::vec3 ext = glm::max(scene_box.extent(), glm::vec3(1e-6f));
    std::vector<std::pair<uint32_t, uint32_t>> codes(units.size());
    for (size_t i = 0; i < units.size(); ++i)
      codes[i] = {morton((units[i].box.center() - scene_box.min) / ext), uint32_t(i)};
    std::sort(codes.begin(), codes.end());
    for (size_t r = 0; r < codes.size(); ++r) units[codes[r].second].rank = uint32_t(r);
  }
  std::sort(pairs.begin(), pairs.end(), [&](const ChunkPair& l, const ChunkPair& r) {
    const uint32_t l0 = std::min(units[l.u].rank, units[l.v].rank), l1 = std::max(units[l.u].rank, units[l.v].rank);
    const uint32_t r0 = std::min(units[r.u].rank, units[r.v].rank), r1 = std::max(units[r.u].rank, units[r.v].rank);
    return l0 != r0 ? l0 < r0 : l1 < r1;
  });
  std::unordered_map<uint64_t, PairBest> best;  // object pair -> best so far
  for (const ChunkPair& p : pairs) {
    auto [it, fresh] = best.try_emplace(object_pair_key(units[p.u].object, units[p.v].object));
    if (fresh) it->second.d.distance = thr;
  }
  st.candidate_object_pairs = best.size();
  st.broad_ms = ms_since(t_broad);

  // ---- out of core: the cache of BVHs, the streamer ------------------------------
  // Crossings within the geometry's own error (quantisation, and the
  // tessellation of curved STEP/IFC surfaces) are contact, not penetration.
  const double penetration_depth =
      std::max(double(opt.touching_m), 2.0 * (double(man.max_error_m) + double(man.tessellation_error_m)));
  const unsigned workers = opt.decode_workers ? opt.decode_workers : std::max(1u, std::thread::hardware_concurrency());
  ChunkStreamer streamer(package, workers);
  LruBudget lru(opt.cache_budget_bytes);
  std::unordered_map<uint32_t, std::shared_ptr<const TriangleBvh>> cache;  // unit -> BVH (in lru)
  std::unordered_map<uint32_t, uint32_t> unit_of_chunk;
  for (uint32_t i = 0; i < units.size(); ++i)
    if (units[i].deformable < 0) unit_of_chunk[units[i].chunk] = i;

  std::optional<tbb::task_arena> arena;
  if (opt.threads > 0) arena.emplace(int(opt.threads));
  auto parallel = [&](size_t n, auto&& body) {
    auto run = [&] { tbb::parallel_for(size_t(0), n, [&](size_t i) { body(i); }); };
    if (arena) arena->execute(run);
    else run();
  };

  // Batches: consecutive pairs whose new chunks fit half the budget (the rest
  // holds what the next batches reuse), at most kBatchPairs.
  constexpr size_t kBatchPairs = 2048;
  ClearanceProgress prog;
  prog.chunk_pairs_total = pairs.size();
  auto last_progress = Clock::now();
  uint64_t batch_no = 0;
  size_t next = 0;
  auto pair_skippable = [&](const ChunkPair& p) {
    const PairBest& b = best.at(object_pair_key(units[p.u].object, units[p.v].object));
    // Slack for the float box distance: a chunk pair that may tie is kept.
    return b.penetrating || double(p.box_distance) > b.d.distance * (1.0 + 1e-6) + 1e-12;
  };
  while (next < pairs.size()) {
    ++batch_no;
    // Collect the batch.
    std::vector<size_t> batch;
    std::vector<uint32_t> needed;  // units not cached, in first-use order
    std::unordered_set<uint32_t> needed_set, batch_units;
    uint64_t needed_bytes = 0;
    while (next < pairs.size() && batch.size() < kBatchPairs) {
      const ChunkPair& p = pairs[next];
      if (pair_skippable(p)) {
        ++st.skipped_chunk_pairs;
        ++prog.chunk_pairs_done;
        ++next;
        continue;
      }
      uint64_t extra = 0;
      for (uint32_t u : {p.u, p.v})
        if (!cache.count(u) && !needed_set.count(u)) extra += units[u].est_bytes;
      if (!batch.empty() && needed_bytes + extra > opt.cache_budget_bytes / 2) break;
      for (uint32_t u : {p.u, p.v}) {
        batch_units.insert(u);
        if (!cache.count(u) && needed_set.insert(u).second) needed.push_back(u);
      }
      needed_bytes += extra;
      batch.push_back(next++);
    }
    if (batch.empty()) continue;

    // Load what is missing: chunks through the streamer, deformables from the
    // evaluated pose. BVHs are built on all cores.
    std::vector<uint32_t> chunk_units;
    std::vector<std::pair<uint32_t, ChunkMesh>> meshes;
    for (uint32_t u : needed) {
      if (units[u].deformable >= 0) {
        const SceneState::Deformable& d = state.deformables()[size_t(units[u].deformable)];
        ChunkMesh m;
        m.positions = d.positions;
        m.indices = d.model->indices();
        meshes.emplace_back(u, std::move(m));
      } else {
        streamer.request(units[u].chunk, ChunkPriority::Visible, float(units[u].rank));
        chunk_units.push_back(u);
      }
    }
    const auto t_wait = Clock::now();
    size_t outstanding = chunk_units.size();
    while (outstanding > 0) {
      streamer.wait_for_completed(50.0);
      for (LoadedChunk& lc : streamer.take_completed()) {
        if (!lc.error.empty()) throw PackageError(lc.error);
        meshes.emplace_back(unit_of_chunk.at(lc.index), std::move(lc.mesh));
        ++st.chunks_decoded;
        --outstanding;
      }
      if (progress && ms_since(last_progress) > 250.0) {
        prog.elapsed_ms = ms_since(t_start);
        prog.chunks_decoded = st.chunks_decoded;
        last_progress = Clock::now();
        if (!progress(prog)) {
          report.cancelled = true;
          break;
        }
      }
    }
    st.decode_wait_ms += ms_since(t_wait);
    if (report.cancelled) break;
    const auto t_bvh = Clock::now();
    std::vector<std::shared_ptr<const TriangleBvh>> built(meshes.size());
    parallel(meshes.size(), [&](size_t i) {
      const Unit& u = units[meshes[i].first];
      built[i] = std::make_shared<const TriangleBvh>(world_bvh(meshes[i].second, state.transform(u.object)));
    });
    st.bvh_ms += ms_since(t_bvh);
    // Into the cache (used in this batch: never evicted by it); what does not
    // fit stays for this batch only.
    std::unordered_map<uint32_t, std::shared_ptr<const TriangleBvh>> transient;
    for (uint32_t u : batch_units)
      if (cache.count(u)) lru.touch(u, batch_no);
    for (size_t i = 0; i < built.size(); ++i) {
      const uint32_t u = meshes[i].first;
      bool inserted = false;
      for (uint32_t gone : lru.insert(u, built[i]->bytes(), batch_no, &inserted)) cache.erase(gone);
      if (inserted)
        cache[u] = built[i];
      else
        transient[u] = built[i];
    }
    meshes.clear();
    built.clear();
    uint64_t transient_bytes = 0;
    for (auto& [u, b] : transient) transient_bytes += b->bytes();
    st.cache_peak_bytes = std::max(st.cache_peak_bytes, lru.used() + transient_bytes);
    prog.cache_bytes = lru.used() + transient_bytes;
    auto bvh_of = [&](uint32_t u) -> const TriangleBvh& {
      auto it = cache.find(u);
      return it != cache.end() ? *it->second : *transient.at(u);
    };

    // Narrow phase: every chunk pair of the batch on all cores, each bounded
    // by its object pair's best before the batch; merged in pair order, so
    // the result does not depend on threads or batch boundaries.
    const auto t_narrow = Clock::now();
    std::vector<MeshDistance> found(batch.size());
    parallel(batch.size(), [&](size_t k) {
      const ChunkPair& p = pairs[batch[k]];
      const PairBest& b = best.at(object_pair_key(units[p.u].object, units[p.v].object));
      found[k].distance = b.d.distance;
      mesh_distance(bvh_of(p.u), bvh_of(p.v), penetration_depth, found[k]);
    });
    for (size_t k = 0; k < batch.size(); ++k) {
      const ChunkPair& p = pairs[batch[k]];
      const MeshDistance& f = found[k];
      st.triangle_pairs += f.triangle_pairs;
      if (!f.found) continue;
      PairBest& b = best.at(object_pair_key(units[p.u].object, units[p.v].object));
      if (b.penetrating) continue;  // the first penetrating chunk pair in order is the witness
      // Ties between chunk pairs: the lower (chunk of a, triangle, chunk of
      // b, triangle) wins.
      auto key_of = [&](uint32_t ua, uint32_t ta, uint32_t ub, uint32_t tb) {
        return std::tuple(units[ua].chunk, ta, units[ub].chunk, tb);
      };
      const bool better = f.penetrating || !b.d.found || f.distance < b.d.distance ||
                          (f.distance == b.d.distance &&
                           key_of(p.u, f.tri_a, p.v, f.tri_b) < key_of(b.unit_a, b.d.tri_a, b.unit_b, b.d.tri_b));
      if (!better) continue;
      const uint64_t tp = b.d.triangle_pairs;
      b.d = f;
      b.d.triangle_pairs = tp;
      b.unit_a = p.u;
      b.unit_b = p.v;
      b.penetrating = f.penetrating;
    }
    st.narrow_ms += ms_since(t_narrow);
    prog.chunk_pairs_done += batch.size();
    prog.chunks_decoded = st.chunks_decoded;
    st.decode_ms = streamer.decode_ms_total();
    if (progress && (ms_since(last_progress) > 100.0 || next >= pairs.size())) {
      prog.pairs_found = size_t(std::count_if(best.begin(), best.end(), [](const auto& kv) { return kv.second.d.found; }));
      prog.elapsed_ms = ms_since(t_start);
      last_progress = Clock::now();
      if (!progress(prog)) {
        report.cancelled = true;
        break;
      }
    }
  }

  // ---- the report ------------------------------------------------------------------
  for (const auto& [key, b] : best) {
    if (!b.d.found) continue;
    ClearancePair out;
    out.a = uint32_t(key >> 32);
    out.b = uint32_t(key & 0xffffffffu);
    out.distance_m = b.penetrating ? 0.0f : float(b.d.distance);
    out.witness_a = glm::vec3(b.d.on_a);
    out.witness_b = glm::vec3(b.d.on_b);
    out.kind = b.penetrating                             ? ClearanceKind::Hard
               : b.d.distance <= double(opt.touching_m) ? ClearanceKind::Touching
                                                        : ClearanceKind::Clearance;
    if (out.kind == ClearanceKind::Touching && !opt.include_touching) continue;
    report.pairs.push_back(out);
  }
  std::sort(report.pairs.begin(), report.pairs.end(), [](const ClearancePair& l, const ClearancePair& r) {
    return l.distance_m != r.distance_m ? l.distance_m < r.distance_m : std::pair(l.a, l.b) < std::pair(r.a, r.b);
  });
  if (report.pairs.size() > opt.max_pairs) {
    report.pairs.resize(opt.max_pairs);
    report.complete = false;
  }
  if (report.cancelled) report.complete = false;
  st.decode_ms = streamer.decode_ms_total();
  st.total_ms = ms_since(t_start);
  return report;
}

}  // namespace vgr
