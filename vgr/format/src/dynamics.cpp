// Dynamic and deformable objects: motion/deformable file formats, rigid
// motion evaluation, OpenSubdiv Catmull-Clark refinement (PrimvarRefiner for
// one-shot static parts, a factorised StencilTable for per-frame deformation).
#include <vgr/format/dynamics.hpp>

#include "json_fields.hpp"

#include <nlohmann/json.hpp>

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/stencilTable.h>
#include <opensubdiv/far/stencilTableFactory.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <utility>

namespace vgr {

using nlohmann::json;
namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

namespace {

inline constexpr int kMaxLevel = 8;  // 4^8 quads per cage quad: far beyond any budget

// Field access that names the file and the JSON path on every failure
// (json_fields.hpp, shared with the manifest reader).
struct Fields : detail::JsonFields {
  double number(const json& v, const std::string& where) const {
    if (!v.is_number()) fail(where, std::string("expected a number, got ") + v.type_name());
    double x = v.get<double>();
    if (!std::isfinite(x)) fail(where, "not finite");
    return x;
  }
  double number(const json& obj, const char* key, const std::string& where) const {
    return number(field(obj, key, where), where + "." + key);
  }
  int64_t integer(const json& v, const std::string& where) const {
    if (!v.is_number_integer() && !v.is_number_unsigned()) fail(where, "expected an integer");
    if (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(INT64_MAX)) fail(where, "out of range");
    return v.get<int64_t>();
  }
  std::string string(const json& obj, const char* key, const std::string& where) const {
    const json& v = field(obj, key, where);
    if (!v.is_string()) fail(where + "." + key, "expected a string");
    return v.get<std::string>();
  }
  const json& array(const json& obj, const char* key, const std::string& where) const {
    const json& v = field(obj, key, where);
    if (!v.is_array()) fail(where + "." + key, "expected an array");
    return v;
  }
  glm::vec3 vec3(const json& v, const std::string& where) const {
    if (!v.is_array() || v.size() != 3) fail(where, "expected [x,y,z]");
    return {float(number(v[0], where + "[0]")), float(number(v[1], where + "[1]")), float(number(v[2], where + "[2]"))};
  }
  json parse(const std::string& text, const char* format) const {
    json doc;
    try {
      doc = json::parse(text);
    } catch (const json::exception& e) {
      throw PackageError(file + ": not valid JSON: " + e.what());
    }
    if (!doc.is_object()) fail("(root)", "expected an object");
    if (string(doc, "format", "(root)") != format) fail("format", std::string("expected \"") + format + "\"");
    int64_t version = integer(field(doc, "version", "(root)"), "version");
    if (version != 1) fail("version", "unsupported version " + std::to_string(version) + " (this build reads 1)");
    return doc;
  }
};

json vec3_json(const glm::vec3& v) { return json::array({double(v.x), double(v.y), double(v.z)}); }

// The Sdc/Far view of a cage. Far::TopologyDescriptor holds pointers into
// these vectors, so they must outlive Create().
struct FarTopology {
  std::vector<int> sizes;
  std::vector<Far::Index> indices;
  std::vector<Far::Index> crease_pairs;
  std::vector<float> crease_weights;
};

std::unique_ptr<Far::TopologyRefiner> make_refiner(const SubdivCage& cage, int level) {
  std::string defect = validate_cage(cage);
  if (!defect.empty()) throw std::invalid_argument("subdivision cage: " + defect);
  if (level < 0 || level > kMaxLevel)
    throw std::invalid_argument("subdivision level " + std::to_string(level) + " outside 0.." + std::to_string(kMaxLevel));
  FarTopology t;
  t.sizes.assign(cage.face_sizes.begin(), cage.face_sizes.end());
  t.indices.assign(cage.face_indices.begin(), cage.face_indices.end());
  for (const SubdivCrease& c : cage.creases) {
    t.crease_pairs.push_back(Far::Index(c.a));
    t.crease_pairs.push_back(Far::Index(c.b));
    t.crease_weights.push_back(c.sharpness);
  }
  Far::TopologyDescriptor desc;
  desc.numVertices = int(cage.vertices.size());
  desc.numFaces = int(cage.face_sizes.size());
  desc.numVertsPerFace = t.sizes.data();
  desc.vertIndicesPerFace = t.indices.data();
  desc.numCreases = int(cage.creases.size());
  desc.creaseVertexIndexPairs = t.crease_pairs.empty() ? nullptr : t.crease_pairs.data();
  desc.creaseWeights = t.crease_weights.empty() ? nullptr : t.crease_weights.data();

  Sdc::Options sdc;
  sdc.SetVtxBoundaryInterpolation(cage.corners_sharp ? Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER
                                                     : Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
  using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
  std::unique_ptr<Far::TopologyRefiner> refiner(
      Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
  if (!refiner) throw std::invalid_argument("subdivision cage: OpenSubdiv rejected the topology");
  if (level > 0) {
    Far::TopologyRefiner::UniformOptions uo(level);
    uo.fullTopologyInLastLevel = false;  // only face-vertices of the last level are read
    refiner->RefineUniform(uo);
  }
  return refiner;
}

// Triangles of the finest level: quads split along v0-v2 (fan for n-gons at
// level 0).
std::vector<uint32_t> refined_triangles(const Far::TopologyRefiner& refiner) {
  const Far::TopologyLevel& last = refiner.GetLevel(refiner.GetMaxLevel());
  std::vector<uint32_t> out;
  out.reserve(size_t(last.GetNumFaces()) * 6);
  for (int f = 0; f < last.GetNumFaces(); ++f) {
    Far::ConstIndexArray fv = last.GetFaceVertices(f);
    for (int k = 1; k + 1 < fv.size(); ++k)
      out.insert(out.end(), {uint32_t(fv[0]), uint32_t(fv[k]), uint32_t(fv[k + 1])});
  }
  return out;
}

// PrimvarRefiner's vertex concept: Clear() and AddWithWeight().
struct Point {
  float x, y, z;
  void Clear(void* = nullptr) { x = y = z = 0.0f; }
  void AddWithWeight(const Point& p, float w) { x += w * p.x; y += w * p.y; z += w * p.z; }
};

}  // namespace

// ---------------------------------------------------------------------------
// Motion
// ---------------------------------------------------------------------------

Motion parse_motion(const std::string& text, const std::string& file) {
  Fields r{file};
  json doc = r.parse(text, "ssdf-motion");
  Motion m;
  if (doc.contains("object")) m.object = r.string(doc, "object", "(root)");
  std::string wrap = doc.contains("wrap") ? r.string(doc, "wrap", "(root)") : "repeat";
  if (wrap == "repeat") m.wrap = MotionWrap::Repeat;
  else if (wrap == "clamp") m.wrap = MotionWrap::Clamp;
  else r.fail("wrap", "expected \"repeat\" or \"clamp\", got \"" + wrap + "\"");
  const json& keys = r.array(doc, "keys", "(root)");
  if (keys.size() < 2) r.fail("keys", "need at least 2 keys, got " + std::to_string(keys.size()));
  for (size_t i = 0; i < keys.size(); ++i) {
    std::string w = "keys[" + std::to_string(i) + "]";
    MotionKey k;
    k.t = r.number(keys[i], "t", w);
    if (i > 0 && !(k.t > m.keys.back().t)) r.fail(w + ".t", "times must increase strictly");
    k.translation = r.vec3(r.field(keys[i], "translation", w), w + ".translation");
    if (keys[i].contains("rotation")) {
      const json& q = keys[i]["rotation"];
      if (!q.is_array() || q.size() != 4) r.fail(w + ".rotation", "expected a quaternion [x,y,z,w]");
      glm::quat rot(float(r.number(q[3], w + ".rotation[3]")), float(r.number(q[0], w + ".rotation[0]")),
                    float(r.number(q[1], w + ".rotation[1]")), float(r.number(q[2], w + ".rotation[2]")));
      if (std::abs(glm::length(rot) - 1.0f) > 1e-3f) r.fail(w + ".rotation", "not a unit quaternion");
      k.rotation = glm::normalize(rot);
    }
    m.keys.push_back(k);
  }
  return m;
}

std::string serialize_motion(const Motion& m) {
  json keys = json::array();
  for (const MotionKey& k : m.keys)
    keys.push_back({{"t", k.t},
                    {"translation", vec3_json(k.translation)},
                    {"rotation", json::array({double(k.rotation.x), double(k.rotation.y), double(k.rotation.z),
                                              double(k.rotation.w)})}});
  json doc = {{"format", "ssdf-motion"},
              {"version", 1},
              {"object", m.object},
              {"space", "world"},
              {"wrap", m.wrap == MotionWrap::Repeat ? "repeat" : "clamp"},
              {"keys", std::move(keys)}};
  return doc.dump(1) + "\n";
}

glm::mat4 motion_transform(const Motion& m, double t) {
  if (m.keys.empty()) return glm::mat4(1.0f);
  if (m.keys.size() == 1 || !std::isfinite(t)) t = m.keys.front().t;
  const double t0 = m.keys.front().t, period = m.period();
  double tau = t;
  if (m.wrap == MotionWrap::Repeat && period > 0.0) {
    tau = std::fmod(t - t0, period);
    if (tau < 0.0) tau += period;
    tau += t0;
  } else {
    tau = std::clamp(t, t0, m.keys.back().t);
  }
  // First key with time > tau; the segment is [it-1, it].
  auto it = std::upper_bound(m.keys.begin(), m.keys.end(), tau, [](double v, const MotionKey& k) { return v < k.t; });
  if (it == m.keys.begin()) it = m.keys.begin() + 1;
  if (it == m.keys.end()) it = m.keys.end() - 1;
  const MotionKey& a = *(it - 1);
  const MotionKey& b = *it;
  const float s = float(std::clamp((tau - a.t) / (b.t - a.t), 0.0, 1.0));
  const glm::vec3 tr = glm::mix(a.translation, b.translation, s);
  const glm::quat q = glm::slerp(a.rotation, b.rotation, s);  // glm takes the short way round
  return glm::translate(glm::mat4(1.0f), tr) * glm::mat4_cast(q);
}

Aabb motion_swept_bounds(const Motion& m, const Aabb& bounds) {
  if (bounds.empty() || m.keys.empty()) return bounds;
  constexpr int kSamples = 32;
  // Farthest corner from the object origin: the radius a rotation sweeps.
  float radius = 0.0f;
  for (int i = 0; i < 8; ++i)
    radius = std::max(radius, glm::length(glm::vec3{(i & 1) ? bounds.max.x : bounds.min.x,
                                                    (i & 2) ? bounds.max.y : bounds.min.y,
                                                    (i & 4) ? bounds.max.z : bounds.min.z}));
  Aabb out;
  float pad = 0.0f;
  for (size_t k = 0; k + 1 < m.keys.size(); ++k) {
    const MotionKey& a = m.keys[k];
    const MotionKey& b = m.keys[k + 1];
    // Angle between the segment's rotations; per sample step the arc leaves
    // its chord by at most r (1 - cos(step / 2)).
    float angle = 2.0f * std::acos(std::min(1.0f, std::abs(glm::dot(a.rotation, b.rotation))));
    pad = std::max(pad, radius * (1.0f - std::cos(0.5f * angle / kSamples)));
    for (int s = 0; s <= kSamples; ++s) {
      float u = float(s) / kSamples;
      glm::mat4 x = glm::translate(glm::mat4(1.0f), glm::mix(a.translation, b.translation, u)) *
                    glm::mat4_cast(glm::slerp(a.rotation, b.rotation, u));
      out.add(bounds.transformed(x));
    }
  }
  return out.dilated(pad);
}

// ---------------------------------------------------------------------------
// Cages and refinement
// ---------------------------------------------------------------------------

std::string validate_cage(const SubdivCage& cage) {
  const size_t nv = cage.vertices.size();
  if (nv == 0) return "vertices: empty";
  if (cage.face_sizes.empty()) return "face_sizes: empty";
  if (nv > (1u << 24)) return "vertices: more than 2^24";
  for (size_t i = 0; i < nv; ++i)
    if (!std::isfinite(cage.vertices[i].x) || !std::isfinite(cage.vertices[i].y) || !std::isfinite(cage.vertices[i].z))
      return "vertices[" + std::to_string(i) + "]: not finite";
  uint64_t total = 0;
  for (size_t f = 0; f < cage.face_sizes.size(); ++f) {
    if (cage.face_sizes[f] < 3 || cage.face_sizes[f] > 64)
      return "face_sizes[" + std::to_string(f) + "]: " + std::to_string(cage.face_sizes[f]) + " (must be 3..64)";
    total += cage.face_sizes[f];
  }
  if (total != cage.face_indices.size())
    return "face_indices: " + std::to_string(cage.face_indices.size()) + " entries but face_sizes sum to " +
           std::to_string(total);
  std::set<std::pair<uint32_t, uint32_t>> edges;
  size_t at = 0;
  for (size_t f = 0; f < cage.face_sizes.size(); ++f) {
    const uint32_t n = cage.face_sizes[f];
    for (uint32_t k = 0; k < n; ++k) {
      uint32_t a = cage.face_indices[at + k], b = cage.face_indices[at + (k + 1) % n];
      if (a >= nv) return "face_indices[" + std::to_string(at + k) + "]: vertex " + std::to_string(a) + " out of range";
      if (a == b) return "face " + std::to_string(f) + ": repeated vertex " + std::to_string(a);
      edges.insert({std::min(a, b), std::max(a, b)});
    }
    at += n;
  }
  for (size_t c = 0; c < cage.creases.size(); ++c) {
    const SubdivCrease& e = cage.creases[c];
    if (!std::isfinite(e.sharpness) || e.sharpness < 0.0f)
      return "creases[" + std::to_string(c) + "]: sharpness must be a finite number >= 0";
    if (!edges.count({std::min(e.a, e.b), std::max(e.a, e.b)}))
      return "creases[" + std::to_string(c) + "]: " + std::to_string(e.a) + "-" + std::to_string(e.b) +
             " is not an edge of the cage";
  }
  return {};
}

uint64_t refined_triangle_count(const SubdivCage& cage, int level) {
  uint64_t tris = 0;
  for (uint32_t n : cage.face_sizes) tris += level == 0 ? uint64_t(n - 2) : uint64_t(n) * 2ull << (2 * (level - 1));
  return tris;
}

ChunkMesh refine_cage(const SubdivCage& cage, int level) {
  std::unique_ptr<Far::TopologyRefiner> refiner = make_refiner(cage, level);
  std::vector<Point> buffer(size_t(refiner->GetNumVerticesTotal()));
  for (size_t i = 0; i < cage.vertices.size(); ++i)
    buffer[i] = {cage.vertices[i].x, cage.vertices[i].y, cage.vertices[i].z};
  // Level by level, each level's vertices right after the previous level's
  // (the layout of OpenSubdiv's far_tutorial_1 / PrimvarRefiner docs).
  Far::PrimvarRefiner primvar(*refiner);
  Point* src = buffer.data();
  for (int l = 1; l <= level; ++l) {
    Point* dst = src + refiner->GetLevel(l - 1).GetNumVertices();
    primvar.Interpolate(l, src, dst);
    src = dst;
  }
  const size_t nv = size_t(refiner->GetLevel(level).GetNumVertices());
  ChunkMesh out;
  out.positions.resize(nv * 3);
  for (size_t v = 0; v < nv; ++v) {
    out.positions[3 * v] = src[v].x;
    out.positions[3 * v + 1] = src[v].y;
    out.positions[3 * v + 2] = src[v].z;
  }
  out.indices = refined_triangles(*refiner);
  return out;
}

// ---------------------------------------------------------------------------
// Deformables
// ---------------------------------------------------------------------------

DeformableSpec parse_deformable(const std::string& text, const std::string& file) {
  Fields r{file};
  json doc = r.parse(text, "ssdf-deformable");
  DeformableSpec s;
  if (doc.contains("object")) s.object = r.string(doc, "object", "(root)");
  if (doc.contains("scheme") && r.string(doc, "scheme", "(root)") != "catmark")
    r.fail("scheme", "only \"catmark\" (Catmull-Clark) is supported");
  if (doc.contains("space") && r.string(doc, "space", "(root)") != "object") r.fail("space", "expected \"object\"");
  std::string boundary = doc.contains("boundary") ? r.string(doc, "boundary", "(root)") : "edge_only";
  if (boundary == "edge_and_corner") s.cage.corners_sharp = true;
  else if (boundary != "edge_only") r.fail("boundary", "expected \"edge_only\" or \"edge_and_corner\"");
  int64_t level = r.integer(r.field(doc, "level", "(root)"), "level");
  if (level < 0 || level > kMaxLevel) r.fail("level", std::to_string(level) + " outside 0.." + std::to_string(kMaxLevel));
  s.level = int(level);

  const json& cage = r.field(doc, "cage", "(root)");
  const json& verts = r.array(cage, "vertices", "cage");
  for (size_t i = 0; i < verts.size(); ++i) s.cage.vertices.push_back(r.vec3(verts[i], "cage.vertices[" + std::to_string(i) + "]"));
  auto uints = [&](const char* key, std::vector<uint32_t>& out) {
    const json& a = r.array(cage, key, "cage");
    for (size_t i = 0; i < a.size(); ++i) {
      int64_t v = r.integer(a[i], std::string("cage.") + key + "[" + std::to_string(i) + "]");
      if (v < 0 || v > int64_t(UINT32_MAX)) r.fail(std::string("cage.") + key + "[" + std::to_string(i) + "]", "out of range");
      out.push_back(uint32_t(v));
    }
  };
  uints("face_sizes", s.cage.face_sizes);
  uints("face_indices", s.cage.face_indices);
  if (cage.contains("creases")) {
    const json& cr = r.array(cage, "creases", "cage");
    for (size_t i = 0; i < cr.size(); ++i) {
      std::string w = "cage.creases[" + std::to_string(i) + "]";
      if (!cr[i].is_array() || cr[i].size() != 3) r.fail(w, "expected [vertex_a, vertex_b, sharpness]");
      int64_t a = r.integer(cr[i][0], w + "[0]"), b = r.integer(cr[i][1], w + "[1]");
      if (a < 0 || b < 0 || a > int64_t(UINT32_MAX) || b > int64_t(UINT32_MAX)) r.fail(w, "vertex out of range");
      s.cage.creases.push_back({uint32_t(a), uint32_t(b), float(r.number(cr[i][2], w + "[2]"))});
    }
  }
  std::string defect = validate_cage(s.cage);
  if (!defect.empty()) r.fail("cage", defect);

  const json& weights = r.array(doc, "weights", "(root)");
  if (weights.size() != s.cage.vertices.size())
    r.fail("weights", std::to_string(weights.size()) + " entries for " + std::to_string(s.cage.vertices.size()) +
                          " cage vertices");
  for (size_t i = 0; i < weights.size(); ++i) s.weights.push_back(float(r.number(weights[i], "weights[" + std::to_string(i) + "]")));

  const json& anim = r.field(doc, "animation", "(root)");
  if (r.string(anim, "type", "animation") != "waves") r.fail("animation.type", "expected \"waves\"");
  const json& waves = r.array(anim, "waves", "animation");
  for (size_t i = 0; i < waves.size(); ++i) {
    std::string w = "animation.waves[" + std::to_string(i) + "]";
    DeformWave dw;
    dw.amplitude = r.vec3(r.field(waves[i], "amplitude", w), w + ".amplitude");
    dw.frequency_hz = r.number(waves[i], "frequency_hz", w);
    if (dw.frequency_hz < 0.0 || dw.frequency_hz > 1e3) r.fail(w + ".frequency_hz", "must be in 0..1000");
    dw.wave_vector = r.vec3(r.field(waves[i], "wave_vector", w), w + ".wave_vector");
    dw.phase = r.number(waves[i], "phase", w);
    s.waves.push_back(dw);
  }
  return s;
}

std::string serialize_deformable(const DeformableSpec& s) {
  json verts = json::array();
  for (const glm::vec3& v : s.cage.vertices) verts.push_back(vec3_json(v));
  json cage = {{"vertices", std::move(verts)}, {"face_sizes", s.cage.face_sizes}, {"face_indices", s.cage.face_indices}};
  if (!s.cage.creases.empty()) {
    json cr = json::array();
    for (const SubdivCrease& c : s.cage.creases) cr.push_back(json::array({c.a, c.b, double(c.sharpness)}));
    cage["creases"] = std::move(cr);
  }
  json weights = json::array();
  for (float w : s.weights) weights.push_back(double(w));
  json waves = json::array();
  for (const DeformWave& w : s.waves)
    waves.push_back({{"amplitude", vec3_json(w.amplitude)},
                     {"frequency_hz", w.frequency_hz},
                     {"wave_vector", vec3_json(w.wave_vector)},
                     {"phase", w.phase}});
  json doc = {{"format", "ssdf-deformable"},
              {"version", 1},
              {"object", s.object},
              {"scheme", "catmark"},
              {"boundary", s.cage.corners_sharp ? "edge_and_corner" : "edge_only"},
              {"space", "object"},
              {"level", s.level},
              {"cage", std::move(cage)},
              {"weights", std::move(weights)},
              {"animation", {{"type", "waves"}, {"waves", std::move(waves)}}}};
  return doc.dump(1) + "\n";
}

std::vector<glm::vec3> animate_cage(const DeformableSpec& s, double t) {
  std::vector<glm::vec3> out = s.cage.vertices;
  if (t == 0.0) return out;  // d_i(0) = 0 by construction: the rest cage, bit for bit
  const double two_pi = 2.0 * std::numbers::pi;
  for (size_t i = 0; i < out.size(); ++i) {
    const float w = i < s.weights.size() ? s.weights[i] : 0.0f;
    if (w == 0.0f) continue;
    const glm::vec3 p = s.cage.vertices[i];
    glm::dvec3 d(0.0);
    for (const DeformWave& wave : s.waves) {
      const double arg0 = double(glm::dot(wave.wave_vector, p)) + wave.phase;
      d += glm::dvec3(wave.amplitude) * (std::sin(two_pi * wave.frequency_hz * t + arg0) - std::sin(arg0));
    }
    out[i] += glm::vec3(double(w) * d);
  }
  return out;
}

DeformableModel::DeformableModel(DeformableSpec spec) : spec_(std::move(spec)) {
  if (spec_.weights.size() != spec_.cage.vertices.size())
    throw std::invalid_argument("deformable: " + std::to_string(spec_.weights.size()) + " weights for " +
                                std::to_string(spec_.cage.vertices.size()) + " cage vertices");
  std::unique_ptr<Far::TopologyRefiner> refiner = make_refiner(spec_.cage, spec_.level);
  indices_ = refined_triangles(*refiner);
  vertex_count_ = size_t(refiner->GetLevel(spec_.level).GetNumVertices());
  if (spec_.level == 0) {
    // No refinement: identity stencils.
    stencil_sizes_.assign(vertex_count_, 1);
    stencil_offsets_.resize(vertex_count_);
    stencil_indices_.resize(vertex_count_);
    for (size_t v = 0; v < vertex_count_; ++v) stencil_offsets_[v] = uint32_t(v), stencil_indices_[v] = int(v);
    stencil_weights_.assign(vertex_count_, 1.0f);
    return;
  }
  // Stencils of the finest level only, factorised down to the control
  // vertices (OpenSubdiv far_tutorial_4): one weighted sum per vertex.
  Far::StencilTableFactory::Options opt;
  opt.interpolationMode = Far::StencilTableFactory::INTERPOLATE_VERTEX;
  opt.generateOffsets = true;
  opt.generateControlVerts = false;
  opt.generateIntermediateLevels = false;
  opt.factorizeIntermediateLevels = true;
  std::unique_ptr<const Far::StencilTable> table(Far::StencilTableFactory::Create(*refiner, opt));
  if (!table || size_t(table->GetNumStencils()) != vertex_count_)
    throw std::invalid_argument("deformable: OpenSubdiv produced " + std::to_string(table ? table->GetNumStencils() : 0) +
                                " stencils for " + std::to_string(vertex_count_) + " refined vertices");
  stencil_sizes_ = table->GetSizes();
  stencil_offsets_.assign(table->GetOffsets().begin(), table->GetOffsets().end());
  stencil_indices_ = table->GetControlIndices();
  stencil_weights_ = table->GetWeights();
}

void DeformableModel::evaluate(double t, std::vector<float>& positions) const {
  const std::vector<glm::vec3> cage = animate_cage(spec_, t);
  positions.resize(vertex_count_ * 3);
  for (size_t v = 0; v < vertex_count_; ++v) {
    const uint32_t begin = stencil_offsets_[v];
    const int n = stencil_sizes_[v];
    glm::vec3 p(0.0f);
    for (int k = 0; k < n; ++k) p += stencil_weights_[begin + k] * cage[size_t(stencil_indices_[begin + k])];
    positions[3 * v] = p.x;
    positions[3 * v + 1] = p.y;
    positions[3 * v + 2] = p.z;
  }
}

ChunkMesh DeformableModel::mesh_at(double t) const {
  ChunkMesh m;
  evaluate(t, m.positions);
  m.indices = indices_;
  return m;
}

}  // namespace vgr
