// Factory generator: RNG, mesh primitives and OpenSubdiv control cages.
#include "factory_mesh.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace data_tools::factory {

namespace {
constexpr float kPi = std::numbers::pi_v<float>;

uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Two unit vectors perpendicular to d (and to each other).
void basis(const glm::vec3& d, const glm::vec3& up_hint, glm::vec3& side, glm::vec3& up) {
  glm::vec3 hint = std::abs(glm::dot(d, glm::normalize(up_hint))) > 0.95f
                       ? (std::abs(d.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 0, 1))
                       : glm::normalize(up_hint);
  side = glm::normalize(glm::cross(d, hint));
  up = glm::cross(side, d);
}
}  // namespace

Rng Rng::derive(uint64_t seed, uint64_t a, uint64_t b, uint64_t c) {
  uint64_t s = mix64(seed + 0x9e3779b97f4a7c15ull);
  s = mix64(s ^ (a + 0x632be59bd9b4e019ull));
  s = mix64(s ^ (b + 0x85157af5ull));
  s = mix64(s ^ (c + 0x2545f4914f6cdd1dull));
  return Rng(s);
}

uint64_t Rng::next() {
  state_ += 0x9e3779b97f4a7c15ull;
  return mix64(state_);
}

void Mesh::append(const Mesh& m, const glm::mat4& t) {
  const uint32_t base = uint32_t(vertex_count());
  for (size_t v = 0; v < m.vertex_count(); ++v)
    vertex(glm::vec3(t * glm::vec4(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2], 1.0f)));
  for (uint32_t i : m.indices) indices.push_back(base + i);
}

void Mesh::append(const vgr::ChunkMesh& m, const glm::mat4& t) {
  const uint32_t base = uint32_t(vertex_count());
  for (size_t v = 0; v < m.vertex_count(); ++v)
    vertex(glm::vec3(t * glm::vec4(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2], 1.0f)));
  for (uint32_t i : m.indices) indices.push_back(base + i);
}

// ---------------------------------------------------------------------------
// Primitives
// ---------------------------------------------------------------------------

namespace {
// Corners c[0..7] with bit 0 = +x, bit 1 = +y, bit 2 = +z; 12 outward triangles.
void box_from_corners(Mesh& m, const glm::vec3 (&c)[8]) {
  uint32_t v[8];
  for (int i = 0; i < 8; ++i) v[i] = m.vertex(c[i]);
  m.quad(v[0], v[4], v[6], v[2]);  // -x
  m.quad(v[1], v[3], v[7], v[5]);  // +x
  m.quad(v[0], v[1], v[5], v[4]);  // -y
  m.quad(v[2], v[6], v[7], v[3]);  // +y
  m.quad(v[0], v[2], v[3], v[1]);  // -z
  m.quad(v[4], v[5], v[7], v[6]);  // +z
}
}  // namespace

void add_box(Mesh& m, const glm::vec3& lo, const glm::vec3& hi) {
  glm::vec3 c[8];
  for (int i = 0; i < 8; ++i) c[i] = {(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
  box_from_corners(m, c);
}

void add_box(Mesh& m, const glm::mat4& frame, const glm::vec3& half) {
  glm::vec3 c[8];
  for (int i = 0; i < 8; ++i)
    c[i] = glm::vec3(frame * glm::vec4((i & 1) ? half.x : -half.x, (i & 2) ? half.y : -half.y,
                                       (i & 4) ? half.z : -half.z, 1.0f));
  box_from_corners(m, c);
}

void add_beam(Mesh& m, const glm::vec3& a, const glm::vec3& b, float width, float height, const glm::vec3& up_hint) {
  const glm::vec3 d = b - a;
  const float len = glm::length(d);
  if (!(len > 1e-6f)) return;
  glm::vec3 side, up;
  basis(d / len, up_hint, side, up);
  glm::mat4 frame(glm::vec4(d / len, 0), glm::vec4(up, 0), glm::vec4(side, 0), glm::vec4(0.5f * (a + b), 1));
  add_box(m, frame, {0.5f * len, 0.5f * height, 0.5f * width});
}

void add_i_profile(Mesh& m, const glm::vec3& base, float height, float s) {
  const float tf = 0.063f * s;                        // flange thickness (HEB 300: 19 mm)
  const float tw = 0.011f;                            // web thickness
  add_box(m, base + glm::vec3(-0.5f * s, 0, -0.5f * s), base + glm::vec3(-0.5f * s + tf, height, 0.5f * s));
  add_box(m, base + glm::vec3(0.5f * s - tf, 0, -0.5f * s), base + glm::vec3(0.5f * s, height, 0.5f * s));
  add_box(m, base + glm::vec3(-0.5f * s + tf, 0, -0.5f * tw), base + glm::vec3(0.5f * s - tf, height, 0.5f * tw));
  // Base plate.
  add_box(m, base + glm::vec3(-0.6f * s - 0.05f, 0, -0.6f * s - 0.05f), base + glm::vec3(0.6f * s + 0.05f, 0.025f, 0.6f * s + 0.05f));
}

void add_cylinder(Mesh& m, const glm::vec3& a, const glm::vec3& b, float r, int n, bool caps) {
  const glm::vec3 d = b - a;
  const float len = glm::length(d);
  if (!(len > 1e-6f) || n < 3) return;
  glm::vec3 side, up;
  basis(d / len, glm::vec3(0, 1, 0), side, up);
  const uint32_t first = uint32_t(m.vertex_count());
  for (int i = 0; i < n; ++i) {
    const float th = 2.0f * kPi * float(i) / float(n);
    const glm::vec3 off = r * (std::cos(th) * side + std::sin(th) * up);
    m.vertex(a + off);
    m.vertex(b + off);
  }
  for (int i = 0; i < n; ++i) {
    const uint32_t a0 = first + 2 * i, b0 = a0 + 1;
    const uint32_t a1 = first + 2 * ((i + 1) % n), b1 = a1 + 1;
    m.quad(a0, a1, b1, b0);
  }
  if (caps) {
    const uint32_t ca = m.vertex(a), cb = m.vertex(b);
    for (int i = 0; i < n; ++i) {
      const uint32_t a0 = first + 2 * i, a1 = first + 2 * ((i + 1) % n);
      m.tri(ca, a1, a0);
      m.tri(cb, a0 + 1, a1 + 1);
    }
  }
}

void add_grid(Mesh& m, const glm::vec3& origin, const glm::vec3& u, const glm::vec3& v, int nu, int nv) {
  const uint32_t first = uint32_t(m.vertex_count());
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) m.vertex(origin + u * (float(i) / nu) + v * (float(j) / nv));
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const uint32_t a = first + j * (nu + 1) + i;
      m.quad(a, a + 1, a + nu + 2, a + nu + 1);
    }
}

// ---------------------------------------------------------------------------
// Cages
// ---------------------------------------------------------------------------

CarShape random_car_shape(Rng& rng) {
  CarShape s;
  s.length = rng.rangef(4.2f, 4.9f);
  s.half_width = rng.rangef(0.86f, 0.93f);
  s.roof = rng.rangef(1.18f, 1.3f);        // above the sill; the sill rides ~0.77 m above the floor
  s.hood = rng.rangef(0.66f, 0.74f);
  s.hatchback = rng.chance(0.4);
  s.deck = s.hatchback ? s.roof - 0.05f : rng.rangef(0.76f, 0.84f);
  s.cabin_front = s.length * rng.rangef(0.08f, 0.14f);
  s.cabin_rear = s.hatchback ? -0.5f * s.length + 0.25f : -s.length * rng.rangef(0.22f, 0.28f);
  return s;
}

vgr::SubdivCage car_body_cage(const CarShape& s) {
  // Sections along x (front = +x) placed at the styling breaks so that
  // transverse creases can sit exactly on them: bumper, hood, windscreen
  // base and top, roof, rear window base, deck, rear bumper.
  constexpr int kRing = 14;
  const float hx = 0.5f * s.length;
  const float cf = s.cabin_front;                            // windscreen base
  const float wt = cf - 0.75f;                               // windscreen top = roof front
  const float rt = s.hatchback ? s.cabin_rear + 0.12f : s.cabin_rear + 0.55f;  // roof rear
  const float cr = s.cabin_rear;                             // rear window base / deck front
  std::vector<float> xs = {hx, hx - 0.07f, hx - 0.4f, 0.5f * (hx - 0.4f + cf), cf, wt,
                           wt + (rt - wt) / 3.0f, wt + 2.0f * (rt - wt) / 3.0f, rt, cr};
  if (cr - (-hx + 0.4f) > 0.45f) xs.push_back(0.5f * (cr - hx + 0.4f));
  for (float x : {-hx + 0.4f, -hx + 0.07f, -hx}) xs.push_back(x);
  const int sections = int(xs.size());
  // Top line (height above the sill) as a function of x.
  auto top_at = [&](float x) {
    if (x >= cf) return glm::mix(s.hood, s.hood - 0.1f, std::pow((x - cf) / (hx - cf), 1.5f));  // hood
    if (x >= wt) return glm::mix(s.roof, s.hood, (x - wt) / (cf - wt));                           // windscreen
    if (x >= rt) return s.roof + 0.02f * (1.0f - std::pow((2.0f * x - wt - rt) / (wt - rt), 2.0f)); // roof crown
    if (x >= cr) return glm::mix(s.deck, s.roof, (x - cr) / (rt - cr));                           // rear window
    return glm::mix(s.deck, s.deck - 0.06f, (cr - x) / (cr + hx));                                // deck
  };
  const float belt_line = s.hood + 0.04f;
  vgr::SubdivCage cage;
  for (int i = 0; i < sections; ++i) {
    const float x = xs[i];
    const float top = top_at(x);
    const float belt = std::min(belt_line, top - 0.03f);
    // Plan-view taper towards the bumpers.
    const float e = std::abs(x) / hx;
    const float w = s.half_width * (1.0f - 0.16f * std::pow(e, 6.0f));
    // Greenhouse factor: 0 over hood/deck, 1 where the cabin stands.
    const float g = std::clamp((top - belt - 0.03f) / 0.3f, 0.0f, 1.0f);
    const glm::vec2 half[8] = {{0.0f, 0.0f},
                               {0.8f * w, 0.0f},
                               {w, 0.12f},
                               {w, 0.45f},
                               {0.98f * w, belt},
                               {glm::mix(0.93f * w, 0.8f * w, g), glm::mix(belt + 0.01f, 0.5f * (belt + top), g)},
                               {glm::mix(0.6f * w, 0.66f * w, g), top},
                               {0.0f, top + 0.02f}};
    for (int k = 0; k < 8; ++k) cage.vertices.push_back({x, half[k].y, half[k].x});
    for (int k = 8; k < kRing; ++k) cage.vertices.push_back({x, half[kRing - k].y, -half[kRing - k].x});
  }
  auto idx = [&](int i, int k) { return uint32_t(i * kRing + (k % kRing)); };
  // Front cap (section 0) and rear cap, oriented so that their edges pair up
  // with the side quads' (a consistent orientation for OpenSubdiv).
  cage.face_sizes.push_back(kRing);
  for (int k = kRing - 1; k >= 0; --k) cage.face_indices.push_back(idx(0, k));
  for (int i = 0; i + 1 < sections; ++i)
    for (int k = 0; k < kRing; ++k) {
      cage.face_sizes.push_back(4);
      cage.face_indices.insert(cage.face_indices.end(), {idx(i, k), idx(i, k + 1), idx(i + 1, k + 1), idx(i + 1, k)});
    }
  cage.face_sizes.push_back(kRing);
  for (int k = 0; k < kRing; ++k) cage.face_indices.push_back(idx(sections - 1, k));
  // Semi-sharp creases (OpenSubdiv sharpness): the belt line and the sills
  // along the body, the roof edges, the windscreen and rear-window breaks
  // across it, and the bumper faces' rims.
  for (int i = 1; i + 2 < sections; ++i) {
    for (int k : {4, kRing - 4}) cage.creases.push_back({idx(i, k), idx(i + 1, k), 2.0f});
    for (int k : {2, kRing - 2}) cage.creases.push_back({idx(i, k), idx(i + 1, k), 1.0f});
  }
  for (int i = 4; i < 9; ++i)  // cf .. rt: the roof edge above the greenhouse
    for (int k : {6, kRing - 6}) cage.creases.push_back({idx(i, k), idx(i + 1, k), 1.5f});
  for (int i : {4, 5, 8, 9})
    for (int k = 4; k < kRing - 4; ++k) cage.creases.push_back({idx(i, k), idx(i, k + 1), i == 4 || i == 9 ? 2.0f : 1.2f});
  for (int i : {0, sections - 1})
    for (int k = 0; k < kRing; ++k) cage.creases.push_back({idx(i, k), idx(i, k + 1), 1.0f});
  return cage;
}

vgr::SubdivCage rounded_box_cage(const glm::vec3& half, float bevel) {
  vgr::SubdivCage cage;
  float coord[3][4];
  for (int a = 0; a < 3; ++a) {
    const float b = std::min(bevel, 0.45f * half[a]);
    coord[a][0] = -half[a], coord[a][1] = -half[a] + b, coord[a][2] = half[a] - b, coord[a][3] = half[a];
  }
  int index[4][4][4];
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) {
        const bool surface = i == 0 || i == 3 || j == 0 || j == 3 || k == 0 || k == 3;
        index[i][j][k] = -1;
        if (!surface) continue;
        index[i][j][k] = int(cage.vertices.size());
        cage.vertices.push_back({coord[0][i], coord[1][j], coord[2][k]});
      }
  // Each side: axis a at layer 0 or 3; (u, v) = the cyclic next axes, so
  // u x v = +a and increasing-(u, v) order faces +a.
  for (int a = 0; a < 3; ++a)
    for (int layer : {0, 3}) {
      const int ua = (a + 1) % 3, va = (a + 2) % 3;
      for (int p = 0; p < 3; ++p)
        for (int q = 0; q < 3; ++q) {
          int corner[4][2] = {{p, q}, {p + 1, q}, {p + 1, q + 1}, {p, q + 1}};
          uint32_t f[4];
          for (int c = 0; c < 4; ++c) {
            int ijk[3];
            ijk[a] = layer, ijk[ua] = corner[c][0], ijk[va] = corner[c][1];
            f[c] = uint32_t(index[ijk[0]][ijk[1]][ijk[2]]);
          }
          cage.face_sizes.push_back(4);
          if (layer == 3) cage.face_indices.insert(cage.face_indices.end(), {f[0], f[1], f[2], f[3]});
          else cage.face_indices.insert(cage.face_indices.end(), {f[0], f[3], f[2], f[1]});
        }
    }
  return cage;
}

vgr::SubdivCage tube_cage(const std::vector<glm::vec3>& path, float radius, int ring) {
  vgr::SubdivCage cage;
  const size_t n = path.size();
  // A regular ring of n points on radius R refines (uniform cubic B-spline:
  // weights 1/6, 4/6, 1/6) to a circle of radius R (2 + cos(2 pi / n)) / 3.
  const float r_cage = radius * 3.0f / (2.0f + std::cos(2.0f * kPi / float(ring)));
  // Parallel-transport frames along the path (no twist).
  glm::vec3 t0 = glm::normalize(path[1] - path[0]);
  glm::vec3 side, up;
  basis(t0, glm::vec3(0, 1, 0), side, up);
  for (size_t k = 0; k < n; ++k) {
    glm::vec3 t = k + 1 < n ? path[k + 1] - path[k > 0 ? k - 1 : 0] : path[k] - path[k - 1];
    t = glm::normalize(t);
    side = glm::normalize(side - glm::dot(side, t) * t);
    up = glm::cross(side, t);
    for (int j = 0; j < ring; ++j) {
      const float th = 2.0f * kPi * float(j) / float(ring);
      cage.vertices.push_back(path[k] + r_cage * (std::cos(th) * side + std::sin(th) * up));
    }
  }
  for (size_t k = 0; k + 1 < n; ++k)
    for (int j = 0; j < ring; ++j) {
      const uint32_t a = uint32_t(k * ring + j), b = uint32_t(k * ring + (j + 1) % ring);
      cage.face_sizes.push_back(4);
      cage.face_indices.insert(cage.face_indices.end(), {a, b, b + uint32_t(ring), a + uint32_t(ring)});
    }
  return cage;
}

vgr::SubdivCage panel_cage(float sx, float sz, float dome) {
  vgr::SubdivCage cage;
  constexpr int nx = 4, nz = 3;
  for (int j = 0; j <= nz; ++j)
    for (int i = 0; i <= nx; ++i) {
      const float u = float(i) / nx - 0.5f, v = float(j) / nz - 0.5f;
      cage.vertices.push_back({u * sx, dome * (1.0f - 4.0f * u * u) * (1.0f - 4.0f * v * v), v * sz});
    }
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      const uint32_t a = uint32_t(j * (nx + 1) + i);
      cage.face_sizes.push_back(4);
      cage.face_indices.insert(cage.face_indices.end(), {a, a + nx + 1, a + nx + 2, a + 1});
    }
  cage.corners_sharp = true;  // keep the sheet's corners where the cage puts them
  return cage;
}

}  // namespace data_tools::factory
