// bench_narrow_phase: the clearance analysis' narrow phase (vgr/mesh_distance.hpp:
// TriangleBvh + mesh_distance(), exact triangle-triangle distance with both
// witnesses) against FCL 0.7 (BVHModel<OBBRSS<double>> + fcl::distance), the
// field's standard mesh-mesh distance, on the object pairs of a package
// (docs/architecture.md §10). One world-space mesh per object (its chunks
// posed by the manifest transform, at rest); candidate pairs are objects
// whose world boxes are within the threshold. Single thread on both sides.
//
// Timed per scene: the BVH builds (each object of a candidate pair once) and
// the distance queries of all candidate pairs:
//   ours            mesh_distance(a, b, -1, best), best.distance = threshold
//   ours clash-exit the same with the clearance analysis' penetration depth
//                   (2 x max_error_m): a hard clash ends the search
//   FCL             fcl::distance, enable_nearest_points, no bound (exact)
//   FCL bounded     the DistanceResult preset to min_distance = threshold
//                   (0.7 has no DistanceRequest::distance_upper_bound; the
//                   traversal prunes against the preset result all the same)
//   FCL abs_err     bounded, and abs_err = 1e-6 x diagonal (the agreement
//                   tolerance): an approximate answer inside what we accept
// Checked: distances (|d_ours - d_fcl| <= 1e-6 x diagonal on pairs both find
// within the threshold), witnesses (each on its own object, by the exact
// point-mesh distance; |on_a - on_b| = d), what FCL reports on crossing
// pairs (distance 0 / negative with enable_signed_distance / its witnesses),
// and on disagreement, or on every pair small enough (--brute-max), the
// brute-force minimum over all triangle pairs.
//
// FCL is optional (bench/CMakeLists.txt): without it the program times our
// side only and says FCL is missing.
//
//   build/bin/ssdf-data import /usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb --out /tmp/engine
//   build/bin/ssdf-data generate-factory --out /tmp/f1m --triangles 1000000 --seed 1
//   build/bin/bench_narrow_phase --scene /tmp/engine --scene /tmp/f1m:50
#include "bench_cli.hpp"

#include <vgr/format/package.hpp>
#include <vgr/mesh_distance.hpp>

#include <algorithm>
#include <array>
#include <cstdarg>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#ifdef SSDF_HAVE_FCL
#include <fcl/fcl.h>
#endif

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

struct ObjectMesh {
  uint32_t id = 0;
  std::vector<float> positions;  // world, as the clearance analysis poses them (float)
  std::vector<uint32_t> indices;
  vgr::Aabb box;
  size_t triangles() const { return indices.size() / 3; }
};

std::vector<ObjectMesh> load_objects(const vgr::Package& pkg) {
  std::vector<ObjectMesh> out;
  for (const vgr::ObjectInfo& o : pkg.manifest().objects) {
    ObjectMesh m;
    m.id = o.id;
    const glm::dmat4 to_world(o.transform);
    for (uint32_t c : o.chunks) {
      const vgr::ChunkMesh cm = pkg.load_chunk(c);
      const uint32_t base = uint32_t(m.positions.size() / 3);
      for (size_t v = 0; v < cm.vertex_count(); ++v) {
        const glm::dvec4 p = to_world * glm::dvec4(cm.positions[v * 3], cm.positions[v * 3 + 1], cm.positions[v * 3 + 2], 1.0);
        const glm::vec3 w(float(p.x), float(p.y), float(p.z));
        m.positions.insert(m.positions.end(), {w.x, w.y, w.z});
        m.box.add(w);
      }
      for (uint32_t i : cm.indices) m.indices.push_back(base + i);
    }
    if (m.triangles() > 0) out.push_back(std::move(m));
  }
  return out;
}

struct Found {
  bool found = false;
  uint64_t triangle_tests = 0;  // ours only
  double d = 0.0;
  glm::dvec3 pa{0.0}, pb{0.0};
};

// Exact distance from p to the mesh of bvh (p as a degenerate triangle).
double point_mesh_distance(const vgr::TriangleBvh& bvh, const glm::dvec3& p) {
  double best = std::numeric_limits<double>::infinity();
  const glm::dvec3 pt[3] = {p, p, p};
  // Descent pruned by the best so far (exact: box distance is a lower bound).
  const auto& nodes = bvh.nodes();
  std::vector<uint32_t> stack{0};
  while (!stack.empty()) {
    const auto& n = nodes[stack.back()];
    stack.pop_back();
    double d2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double g = std::max({0.0, double(n.min[k]) - p[k], p[k] - double(n.max[k])});
      d2 += g * g;
    }
    if (d2 > best * best) continue;
    if (n.leaf()) {
      for (uint32_t s = n.first; s < n.first + n.count; ++s) {
        const glm::dvec3 t[3] = {bvh.vertex(s, 0), bvh.vertex(s, 1), bvh.vertex(s, 2)};
        best = std::min(best, vgr::triangle_distance(pt, t).distance);
      }
    } else {
      stack.push_back(n.first);
      stack.push_back(n.first + 1);
    }
  }
  return best;
}

// The definition: the minimum over all triangle pairs of the exact triangle
// distance, skipping only pairs whose triangle boxes are farther than the
// threshold (a lower bound, so nothing at or below it is skipped).
// Returns infinity when nothing is within the threshold; -1 when the pair is
// over `limit` box tests.
double brute_force(const ObjectMesh& a, const ObjectMesh& b, double threshold, double limit) {
  auto tri = [](const ObjectMesh& m, size_t t, glm::dvec3 out[3], vgr::Aabb& box) {
    box = {};
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = m.indices[t * 3 + size_t(k)];
      out[k] = {m.positions[v * 3], m.positions[v * 3 + 1], m.positions[v * 3 + 2]};
      box.add(glm::vec3(out[k]));
    }
  };
  const double t2 = threshold * threshold;
  std::vector<size_t> la, lb;
  glm::dvec3 ta[3], tb[3];
  vgr::Aabb ba, bb;
  for (size_t i = 0; i < a.triangles(); ++i) {
    tri(a, i, ta, ba);
    if (vgr::box_distance_squared(ba.min, ba.max, b.box.min, b.box.max) <= t2) la.push_back(i);
  }
  for (size_t j = 0; j < b.triangles(); ++j) {
    tri(b, j, tb, bb);
    if (vgr::box_distance_squared(bb.min, bb.max, a.box.min, a.box.max) <= t2) lb.push_back(j);
  }
  if (double(la.size()) * double(lb.size()) > limit) return -1.0;
  std::vector<vgr::Aabb> boxes_b(lb.size());
  std::vector<std::array<glm::dvec3, 3>> tris_b(lb.size());
  for (size_t j = 0; j < lb.size(); ++j) tri(b, lb[j], tris_b[j].data(), boxes_b[j]);
  double best = std::numeric_limits<double>::infinity();
  for (size_t i : la) {
    tri(a, i, ta, ba);
    for (size_t j = 0; j < lb.size(); ++j) {
      if (vgr::box_distance_squared(ba.min, ba.max, boxes_b[j].min, boxes_b[j].max) > t2) continue;
      const double d = vgr::triangle_distance(ta, tris_b[j].data()).distance;
      if (d <= threshold) best = std::min(best, d);
    }
  }
  return best;
}

struct Options {
  double threshold_mm = -1.0;  // < 0: 1 % of the scene diagonal
  int reps = 1;
  double brute_max = 2e7;      // triangle-box tests per pair for the brute-force check
};

struct Variant {
  const char* name;
  double ms = 0.0;
  std::vector<Found> r;
  std::vector<double> pair_ms;  // of the fastest repetition
};

void appendf(std::string& out, const char* f, ...) {
  char buf[1024];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(buf, sizeof buf, f, ap);
  va_end(ap);
  out += buf;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

void run_scene(const std::string& scene, double threshold_mm_arg, const Options& opt, std::string& row,
               std::string& details) {
  const vgr::Package pkg = vgr::Package::open(scene);
  const vgr::Manifest& man = pkg.manifest();
  const double diag = glm::length(glm::dvec3(man.bounds.max) - glm::dvec3(man.bounds.min));
  const double thr = threshold_mm_arg >= 0.0 ? threshold_mm_arg / 1000.0 : 0.01 * diag;
  const double tol = 1e-6 * diag;
  const double pen_depth = 2.0 * double(man.max_error_m);

  const std::vector<ObjectMesh> objs = load_objects(pkg);
  struct PairIdx {
    uint32_t a, b;
  };
  std::vector<PairIdx> pairs;
  for (uint32_t i = 0; i < objs.size(); ++i)
    for (uint32_t j = i + 1; j < objs.size(); ++j)
      if (vgr::box_distance_squared(objs[i].box.min, objs[i].box.max, objs[j].box.min, objs[j].box.max) <= thr * thr)
        pairs.push_back({i, j});
  std::vector<char> used(objs.size(), 0);
  for (const PairIdx& p : pairs) used[p.a] = used[p.b] = 1;
  uint64_t used_tris = 0;
  size_t used_objects = 0;
  for (size_t i = 0; i < objs.size(); ++i)
    if (used[i]) used_tris += objs[i].triangles(), ++used_objects;

  // ---- BVH builds ------------------------------------------------------------------
  std::vector<vgr::TriangleBvh> ours(objs.size());
  double ours_build_ms = 1e300;
  uint64_t ours_bytes = 0;
  for (int rep = 0; rep < opt.reps; ++rep) {
    std::vector<vgr::TriangleBvh> built(objs.size());
    const auto t0 = Clock::now();
    for (size_t i = 0; i < objs.size(); ++i)
      if (used[i]) built[i] = vgr::TriangleBvh(objs[i].positions, objs[i].indices);
    ours_build_ms = std::min(ours_build_ms, ms_since(t0));
    ours = std::move(built);
  }
  for (size_t i = 0; i < objs.size(); ++i)
    if (used[i]) ours_bytes += ours[i].bytes();

  std::vector<Variant> variants;
  auto time_variant = [&](const char* name, auto&& query) {
    Variant v{name, 1e300, {}, {}};
    for (int rep = 0; rep < opt.reps; ++rep) {
      std::vector<Found> r(pairs.size());
      std::vector<double> each(pairs.size());
      const auto t0 = Clock::now();
      for (size_t k = 0; k < pairs.size(); ++k) {
        const auto tk = Clock::now();
        r[k] = query(pairs[k].a, pairs[k].b);
        each[k] = ms_since(tk);
      }
      const double ms = ms_since(t0);
      if (ms < v.ms) v.ms = ms, v.pair_ms = std::move(each);
      v.r = std::move(r);
    }
    variants.push_back(std::move(v));
  };
  auto ours_query = [&](double depth) {
    return [&, depth](uint32_t a, uint32_t b) {
      vgr::MeshDistance best;
      best.distance = thr;
      vgr::mesh_distance(ours[a], ours[b], depth, best);
      return Found{best.found, best.triangle_pairs, best.distance, best.on_a, best.on_b};
    };
  };
  time_variant("ours", ours_query(-1.0));
  time_variant("ours clash-exit", ours_query(pen_depth));

  double fcl_build_ms = -1.0;
  uint64_t fcl_bytes = 0;
  [[maybe_unused]] size_t fcl_zero = 0, fcl_negative = 0, fcl_signed_negative = 0, fcl_zero_gap = 0;
  [[maybe_unused]] double fcl_zero_worst_gap = 0.0;
  [[maybe_unused]] double kernel_ours_ns = 0.0, kernel_fcl_ns = 0.0, kernel_worst = 0.0;
  [[maybe_unused]] size_t kernel_pairs = 0, kernel_disagree = 0;
  [[maybe_unused]] uint64_t fcl_tests[3] = {0, 0, 0};
#ifdef SSDF_HAVE_FCL
  using Model = fcl::BVHModel<fcl::OBBRSS<double>>;
  std::vector<std::vector<fcl::Vector3d>> fv(objs.size());
  std::vector<std::vector<fcl::Triangle>> ft(objs.size());
  for (size_t i = 0; i < objs.size(); ++i) {
    if (!used[i]) continue;
    const ObjectMesh& m = objs[i];
    fv[i].reserve(m.positions.size() / 3);
    for (size_t v = 0; v < m.positions.size() / 3; ++v)
      fv[i].emplace_back(m.positions[v * 3], m.positions[v * 3 + 1], m.positions[v * 3 + 2]);
    ft[i].reserve(m.triangles());
    for (size_t t = 0; t < m.triangles(); ++t) ft[i].emplace_back(m.indices[t * 3], m.indices[t * 3 + 1], m.indices[t * 3 + 2]);
  }
  std::vector<std::unique_ptr<Model>> fm(objs.size());
  fcl_build_ms = 1e300;
  for (int rep = 0; rep < opt.reps; ++rep) {
    std::vector<std::unique_ptr<Model>> built(objs.size());
    const auto t0 = Clock::now();
    for (size_t i = 0; i < objs.size(); ++i) {
      if (!used[i]) continue;
      built[i] = std::make_unique<Model>();
      built[i]->beginModel(int(ft[i].size()), int(fv[i].size()));
      built[i]->addSubModel(fv[i], ft[i]);
      built[i]->endModel();
    }
    fcl_build_ms = std::min(fcl_build_ms, ms_since(t0));
    fm = std::move(built);
  }
  for (size_t i = 0; i < objs.size(); ++i)
    if (used[i])  // BVHModel::memUsage() returns BVH_OK in 0.7, not bytes: count what it holds
      fcl_bytes += uint64_t(fm[i]->getNumBVs()) * sizeof(fcl::BVNode<fcl::OBBRSS<double>>) +
                   uint64_t(fm[i]->num_tris) * (sizeof(fcl::Triangle) + sizeof(unsigned)) +
                   uint64_t(fm[i]->num_vertices) * sizeof(fcl::Vector3d) + sizeof(Model);
  const fcl::Transform3d I = fcl::Transform3d::Identity();
  auto fcl_query = [&](bool bounded, double abs_err) {
    return [&, bounded, abs_err](uint32_t a, uint32_t b) {
      fcl::DistanceRequestd req(true, false, 0.0, abs_err);
      fcl::DistanceResultd res;
      if (bounded) res.min_distance = thr;
      fcl::distance(fm[a].get(), I, fm[b].get(), I, req, res);
      Found f;
      f.found = res.b1 != fcl::DistanceResultd::NONE && res.min_distance <= thr;
      f.d = res.min_distance;
      f.pa = {res.nearest_points[0].x(), res.nearest_points[0].y(), res.nearest_points[0].z()};
      f.pb = {res.nearest_points[1].x(), res.nearest_points[1].y(), res.nearest_points[1].z()};
      return f;
    };
  };
  time_variant("FCL", fcl_query(false, 0.0));
  time_variant("FCL bounded", fcl_query(true, 0.0));
  time_variant("FCL abs_err", fcl_query(true, tol));
  // What FCL says on crossing pairs: the distance, with and without
  // enable_signed_distance, and the gap between its two "nearest points".
  for (size_t k = 0; k < pairs.size(); ++k) {
    const Found& f = variants[2].r[k];
    if (f.d < 0.0) ++fcl_negative;
    if (f.d != 0.0) continue;
    ++fcl_zero;
    const double gap = glm::length(f.pa - f.pb);
    if (gap > tol) ++fcl_zero_gap;
    fcl_zero_worst_gap = std::max(fcl_zero_worst_gap, gap);
    fcl::DistanceRequestd req(true, true);
    fcl::DistanceResultd res;
    fcl::distance(fm[pairs[k].a].get(), I, fm[pairs[k].b].get(), I, req, res);
    if (res.min_distance < 0.0) ++fcl_signed_negative;
  }
  // FCL's triangle tests (the bounded traversal again, untimed, with its
  // statistics on), by the same classes as ours.
  for (size_t k = 0; k < pairs.size(); ++k) {
    fcl::detail::MeshDistanceTraversalNodeOBBRSS<double> node;
    fcl::DistanceRequestd req(true);
    fcl::DistanceResultd res;
    res.min_distance = thr;
    fcl::detail::initialize(node, *fm[pairs[k].a], I, *fm[pairs[k].b], I, req, res);
    node.enable_statistics = true;
    fcl::detail::distance(&node);
    const Found& f = variants[0].r[k];
    fcl_tests[f.found ? (f.d == 0.0 ? 0 : 1) : 2] += uint64_t(node.num_leaf_tests) + 1;  // + the preprocess pair
  }
  // The two triangle kernels on the same triangle pairs: pairs of triangles of
  // candidate object pairs whose boxes are within the threshold (what the
  // descents test), up to 256 per object pair.
  std::vector<std::array<glm::dvec3, 6>> kpairs;
  {
    uint64_t rng = 0x9e3779b97f4a7c15ull;
    auto next = [&rng] { rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17; return rng; };
    for (const PairIdx& p : pairs) {
      const ObjectMesh &A = objs[p.a], &B = objs[p.b];
      for (int s = 0, tries = 0; s < 256 && tries < 4096; ++tries) {
        const size_t i = next() % A.triangles(), j = next() % B.triangles();
        std::array<glm::dvec3, 6> t;
        vgr::Aabb ba, bb;
        for (int k = 0; k < 3; ++k) {
          const uint32_t va = A.indices[i * 3 + size_t(k)], vb = B.indices[j * 3 + size_t(k)];
          t[size_t(k)] = {A.positions[va * 3], A.positions[va * 3 + 1], A.positions[va * 3 + 2]};
          t[size_t(k) + 3] = {B.positions[vb * 3], B.positions[vb * 3 + 1], B.positions[vb * 3 + 2]};
          ba.add(glm::vec3(t[size_t(k)])), bb.add(glm::vec3(t[size_t(k) + 3]));
        }
        if (vgr::box_distance_squared(ba.min, ba.max, bb.min, bb.max) > thr * thr) continue;
        kpairs.push_back(t);
        ++s;
      }
    }
  }
  std::vector<double> kd_ours(kpairs.size()), kd_fcl(kpairs.size());
  const auto tk0 = Clock::now();
  for (size_t i = 0; i < kpairs.size(); ++i) kd_ours[i] = vgr::triangle_distance(&kpairs[i][0], &kpairs[i][3]).distance;
  kernel_ours_ns = kpairs.empty() ? 0.0 : ms_since(tk0) * 1e6 / double(kpairs.size());
  std::vector<std::array<fcl::Vector3d, 6>> kf(kpairs.size());
  for (size_t i = 0; i < kpairs.size(); ++i)
    for (int k = 0; k < 6; ++k) kf[i][size_t(k)] = {kpairs[i][size_t(k)].x, kpairs[i][size_t(k)].y, kpairs[i][size_t(k)].z};
  const auto tk1 = Clock::now();
  for (size_t i = 0; i < kf.size(); ++i) {
    fcl::Vector3d P, Q;
    kd_fcl[i] = fcl::detail::TriangleDistance<double>::triDistance(&kf[i][0], &kf[i][3], P, Q);
  }
  kernel_fcl_ns = kf.empty() ? 0.0 : ms_since(tk1) * 1e6 / double(kf.size());
  kernel_pairs = kpairs.size();
  for (size_t i = 0; i < kpairs.size(); ++i) {
    const double dd = std::abs(kd_ours[i] - kd_fcl[i]);
    kernel_worst = std::max(kernel_worst, dd);
    kernel_disagree += dd > tol;
  }
#endif

  // ---- agreement ---------------------------------------------------------------------
  struct Check {
    size_t found = 0, bad_witness = 0, bad_segment = 0;
    double worst_witness = 0.0, worst_segment = 0.0;
  };
  auto check_witnesses = [&](const Variant& v) {
    Check c;
    for (size_t k = 0; k < pairs.size(); ++k) {
      const Found& f = v.r[k];
      if (!f.found) continue;
      ++c.found;
      const double wa = point_mesh_distance(ours[pairs[k].a], f.pa), wb = point_mesh_distance(ours[pairs[k].b], f.pb);
      const double w = std::max(wa, wb), s = std::abs(glm::length(f.pa - f.pb) - f.d);
      c.bad_witness += w > tol;
      c.bad_segment += s > tol;
      c.worst_witness = std::max(c.worst_witness, w);
      c.worst_segment = std::max(c.worst_segment, s);
    }
    return c;
  };
  std::vector<Check> checks;
  for (const Variant& v : variants) checks.push_back(check_witnesses(v));

  // Distances against ours, and the brute force where they disagree or the
  // pair is small enough.
  struct Agree {
    size_t both = 0, disagree = 0, only_one = 0;
    double worst = 0.0;
  };
  std::vector<Agree> agree(variants.size());
  size_t brute_checked = 0, brute_wrong_ours = 0, brute_wrong_fcl = 0;
  double brute_worst_ours = 0.0, brute_worst_fcl = 0.0;
  for (size_t k = 0; k < pairs.size(); ++k) {
    const Found& o = variants[0].r[k];
    bool disagreement = false;
    for (size_t vi = 1; vi < variants.size(); ++vi) {
      const Found& f = variants[vi].r[k];
      Agree& g = agree[vi];
      if (o.found && f.found) {
        ++g.both;
        const double dd = std::abs(o.d - f.d);
        g.worst = std::max(g.worst, dd);
        if (dd > tol && vi != 1) ++g.disagree, disagreement = true;  // clash-exit stops at a crossing by design
      } else if (o.found != f.found) {
        // one side found it within the threshold, the other did not: a
        // disagreement unless the distance is the threshold itself (rounding)
        const double d = o.found ? o.d : f.d;
        if (thr - d > tol) ++g.only_one, disagreement = true;
      }
    }
    const Found* fc = variants.size() > 2 ? &variants[2].r[k] : nullptr;
    const ObjectMesh &A = objs[pairs[k].a], &B = objs[pairs[k].b];
    if (disagreement || double(A.triangles()) * double(B.triangles()) <= opt.brute_max) {
      const double bf = brute_force(A, B, thr, opt.brute_max);
      if (bf >= 0.0) {
        ++brute_checked;
        // error against the definition (a side that finds nothing while the
        // brute force does is off by at least thr - bf, and vice versa)
        auto error = [&](const Found& r) {
          if (r.found) return std::isinf(bf) ? thr - r.d : std::abs(r.d - bf);
          return std::isinf(bf) ? 0.0 : thr - bf;
        };
        const double eo2 = error(o), ef2 = fc ? error(*fc) : 0.0;
        brute_wrong_ours += eo2 > tol;
        brute_wrong_fcl += ef2 > tol;
        brute_worst_ours = std::max(brute_worst_ours, eo2);
        brute_worst_fcl = std::max(brute_worst_fcl, ef2);
        if (eo2 > tol || ef2 > tol)
          std::fprintf(stderr, "  pair %u-%u (%zu x %zu tris): ours %s %.9g, FCL %s %.9g, brute force %.9g\n",
                       A.id, objs[pairs[k].b].id, A.triangles(), B.triangles(), o.found ? "found" : "-", o.d,
                       fc && fc->found ? "found" : "-", fc ? fc->d : 0.0, bf);
      }
    }
  }

  // ---- the tables ----------------------------------------------------------------------
  const Variant* v_fcl = variants.size() > 2 ? &variants[2] : nullptr;
  const Variant* v_fclb = variants.size() > 3 ? &variants[3] : nullptr;
  const Variant* v_fcla = variants.size() > 4 ? &variants[4] : nullptr;
  auto ms = [](const Variant* v) { return v ? fmt("%.1f", v->ms) : std::string("—"); };
  auto ratio = [&](const Variant* v) { return v ? fmt("%.2f", v->ms / variants[0].ms) : std::string("—"); };
  const size_t within = checks[0].found;
  appendf(row, "| %s | %zu / %.2f M | %.4g mm | %zu (%zu ≤ thr) | %.1f | %s | %.1f | %.1f | %s | %s | %s | %s / %s / %s | "
              "%zu | %s | %.0f | %s |\n",
              scene.c_str(), used_objects, double(used_tris) / 1e6, thr * 1000.0, pairs.size(), within, ours_build_ms,
              fcl_build_ms >= 0 ? fmt("%.1f", fcl_build_ms).c_str() : "—", variants[0].ms, variants[1].ms,
              ms(v_fcl).c_str(), ms(v_fclb).c_str(), ms(v_fcla).c_str(), ratio(v_fcl).c_str(), ratio(v_fclb).c_str(),
              ratio(v_fcla).c_str(), v_fcl ? agree[2].disagree + agree[2].only_one : 0,
              v_fcl ? fmt("%.3g", agree[2].worst).c_str() : "—", double(ours_bytes) / double(std::max<uint64_t>(used_tris, 1)),
              v_fcl ? fmt("%.0f", double(fcl_bytes) / double(std::max<uint64_t>(used_tris, 1))).c_str() : "—");
  appendf(details, "\n  %s: diagonal %.6g m, tolerance 1e-6 x diag = %.3g m, clash-exit depth %.3g m\n", scene.c_str(), diag, tol,
              pen_depth);
  for (size_t vi = 0; vi < variants.size(); ++vi) {
    const Check& c = checks[vi];
    appendf(details, "  %-16s %9.1f ms  found %zu  witness off its object > tol: %zu (worst %.3g m)  "
                "||a-b| - d| > tol: %zu (worst %.3g m)",
                variants[vi].name, variants[vi].ms, c.found, c.bad_witness, c.worst_witness, c.bad_segment, c.worst_segment);
    if (vi > 0)
      appendf(details, "  vs ours: both %zu, |Δd| > tol %zu, found by one only %zu, worst |Δd| %.3g m", agree[vi].both,
                  agree[vi].disagree, agree[vi].only_one, agree[vi].worst);
    appendf(details, "\n");
  }
  // Where the time goes: pairs at distance 0 (touching or crossing), pairs
  // within the threshold, pairs beyond it (by our answer).
  {
    size_t n[3] = {0, 0, 0};
    for (const Found& f : variants[0].r) ++n[f.found ? (f.d == 0.0 ? 0 : 1) : 2];
    appendf(details, "  time by class (pairs at d = 0: %zu, 0 < d <= thr: %zu, beyond thr: %zu):\n", n[0], n[1], n[2]);
    for (const Variant& v : variants) {
      double t[3] = {0, 0, 0};
      for (size_t k = 0; k < pairs.size(); ++k) {
        const Found& f = variants[0].r[k];
        t[f.found ? (f.d == 0.0 ? 0 : 1) : 2] += v.pair_ms[k];
      }
      appendf(details, "    %-16s %9.1f / %9.1f / %9.1f ms\n", v.name, t[0], t[1], t[2]);
    }
    for (size_t vi = 0; vi < 2; ++vi) {
      uint64_t tests[3] = {0, 0, 0};
      for (size_t k = 0; k < pairs.size(); ++k) {
        const Found& f = variants[0].r[k];
        tests[f.found ? (f.d == 0.0 ? 0 : 1) : 2] += variants[vi].r[k].triangle_tests;
      }
      appendf(details, "    %-16s triangle tests %llu / %llu / %llu\n", variants[vi].name, (unsigned long long)tests[0],
              (unsigned long long)tests[1], (unsigned long long)tests[2]);
    }
#ifdef SSDF_HAVE_FCL
    appendf(details, "    %-16s triangle tests %llu / %llu / %llu\n", "FCL bounded", (unsigned long long)fcl_tests[0],
            (unsigned long long)fcl_tests[1], (unsigned long long)fcl_tests[2]);
#endif
  }
#ifdef SSDF_HAVE_FCL
  appendf(details, "  FCL on crossing pairs: %zu pairs at distance 0 (%zu negative without signed distance, %zu negative with "
              "enable_signed_distance); its two nearest points differ by > tol on %zu of them (worst %.3g m)\n",
              fcl_zero, fcl_negative, fcl_signed_negative, fcl_zero_gap, fcl_zero_worst_gap);
  appendf(details, "  triangle kernels on %zu triangle pairs of the candidates within the threshold: ours %.0f ns, "
          "FCL TriangleDistance::triDistance %.0f ns per pair; |Δd| > tol on %zu (worst %.3g m)\n",
          kernel_pairs, kernel_ours_ns, kernel_fcl_ns, kernel_disagree, kernel_worst);
#endif
  appendf(details, "  brute force (pairs that disagree or have ≤ %.3g triangle pairs): %zu pairs checked; off by > tol: "
          "ours %zu (worst %.3g m)", opt.brute_max, brute_checked, brute_wrong_ours, brute_worst_ours);
  if (variants.size() > 2) appendf(details, ", FCL %zu (worst %.3g m)", brute_wrong_fcl, brute_worst_fcl);
  appendf(details, "\n");
  appendf(details, "\n");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The clearance narrow phase (TriangleBvh + mesh_distance) against FCL 0.7 on a package's object pairs"};
  std::vector<std::string> scenes;
  Options opt;
  app.add_option("--scene", scenes, "scene package, DIR or DIR:THRESHOLD_MM (repeatable)")->required();
  app.add_option("--threshold-mm", opt.threshold_mm, "clearance for scenes without their own (default: 1 % of the diagonal)");
  app.add_option("--reps", opt.reps, "repetitions, the fastest counts")->check(CLI::Range(1, 100))->capture_default_str();
  app.add_option("--brute-max", opt.brute_max, "brute-force check of every pair up to this many triangle pairs")
      ->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;

#ifdef SSDF_HAVE_FCL
  std::printf("FCL %s, single thread on both sides\n\n", FCL_VERSION);
#else
  std::printf("FCL is missing (install libfcl-dev and reconfigure): our side only\n\n");
#endif
  std::printf("| scene | objects / triangles in pairs | threshold | pairs | BVH ms ours | BVH ms FCL | query ms ours | "
              "ours clash-exit | FCL | FCL bounded | FCL abs_err | FCL / ours (plain / bounded / abs_err) | "
              "disagreements | worst \\|Δd\\| (m) | B/tri ours | B/tri FCL |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  int rc = 0;
  std::string rows, details;
  for (const std::string& s : scenes) {
    std::string dir = s;
    double thr = opt.threshold_mm;
    if (const size_t colon = s.rfind(':'); colon != std::string::npos) {
      try {
        thr = std::stod(s.substr(colon + 1));
        dir = s.substr(0, colon);
      } catch (const std::exception&) {
      }
    }
    try {
      std::string row, detail;
      run_scene(dir, thr, opt, row, detail);
      rows += row;
      details += detail;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench_narrow_phase: %s: %s\n", dir.c_str(), e.what());
      rc = 1;
    }
  }
  std::printf("%s\n%s", rows.c_str(), details.c_str());
  return rc;
}
