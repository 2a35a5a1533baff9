// bench_kernels.cpp — the paper's Table 1 for the distance kernels (issue 3):
// per A-buffer resolution (200², 400², 800²) kernel milliseconds of random /
// halton (64, 128, 256 samples), exact-image, grid, naive grid, X-ray and
// 1-vector (directed along the normal), on a synthetic dense scene (a floor,
// a back wall and hundreds of overlapping random spheres, boxes and tilted
// quads several layers deep) whose fragment buffer is ray cast on the CPU
// and uploaded directly (no A-buffer cost in these numbers).
//
// Prints Markdown. Also checks, per resolution, that grid equals naive grid
// bit for bit and (where exact-image runs) exact-image; --cell-sweep times
// the grid for several cell sizes. Never asserts on time (CONTRIBUTING.md).
//
// Usage: bench_kernels [--res 200,400,800] [--samples 64,128,256] [--radius M]
//                      [--objects N] [--reps R] [--cell-sweep] [--cells 1,0.5,0.25] [--exact-budget-s S]
//                      [--skip random,naive,exact,xray,directed,...]  (row-name prefixes)
#include <ssdf/camera.hpp>
#include <ssdf/fragment_buffer.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/kernels.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"
#include <glm/glm.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

using namespace ssdf;

namespace {

// --- synthetic scene (view space: camera at the origin looking down -Z) ---

struct Shape {
  int kind = 0;  // 0 sphere, 1 box, 2 quad
  uint32_t id = 1;
  glm::dvec3 c{0.0}, n{0, 0, 1}, u{1, 0, 0}, v{0, 1, 0};
  double hu = 1, hv = 1, r = 1;
  glm::dvec3 lo{-1.0}, hi{1.0};
  double bound = 1;  // bounding-sphere radius about c
};

struct Hit {
  double t;
  glm::dvec3 n;
};

void intersect(const Shape& s, glm::dvec3 d, std::vector<Hit>& hits) {
  if (s.kind == 2) {
    double dn = glm::dot(d, s.n);
    if (std::fabs(dn) < 1e-12) return;
    double t = glm::dot(s.c, s.n) / dn;
    glm::dvec3 h = t * d - s.c;
    if (std::fabs(glm::dot(h, s.u)) <= s.hu && std::fabs(glm::dot(h, s.v)) <= s.hv) hits.push_back({t, s.n});
  } else if (s.kind == 0) {
    double a = glm::dot(d, d), b = -2.0 * glm::dot(d, s.c), cc = glm::dot(s.c, s.c) - s.r * s.r;
    double disc = b * b - 4 * a * cc;
    if (disc <= 0) return;
    for (double sg : {-1.0, 1.0}) {
      double t = (-b + sg * std::sqrt(disc)) / (2 * a);
      hits.push_back({t, glm::normalize(t * d - s.c)});
    }
  } else {
    double t0 = -1e30, t1 = 1e30;
    glm::dvec3 n0(0.0), n1(0.0);
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(d[a]) < 1e-15) {
        if (0.0 < s.lo[a] || 0.0 > s.hi[a]) return;
        continue;
      }
      double ta = s.lo[a] / d[a], tb = s.hi[a] / d[a], na = -1, nb = 1;
      if (ta > tb) std::swap(ta, tb), std::swap(na, nb);
      if (ta > t0) t0 = ta, n0 = glm::dvec3(0.0), n0[a] = na;
      if (tb < t1) t1 = tb, n1 = glm::dvec3(0.0), n1[a] = nb;
    }
    if (t0 >= t1) return;
    hits.push_back({t0, n0});
    hits.push_back({t1, n1});
  }
}

std::vector<Shape> dense_scene(int objects, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<Shape> shapes;
  // Floor and back wall (ids 1, 2): every pixel has a surface.
  Shape floor;
  floor.kind = 2, floor.id = 1, floor.c = {0, -2.0, -10}, floor.n = {0, 1, 0}, floor.u = {1, 0, 0},
  floor.v = {0, 0, 1}, floor.hu = 20, floor.hv = 10;
  Shape wall = floor;
  wall.id = 2, wall.c = {0, 3, -16}, wall.n = {0, 0, 1}, wall.u = {1, 0, 0}, wall.v = {0, 1, 0}, wall.hu = 20,
  wall.hv = 6;
  for (Shape* s : {&floor, &wall}) {
    s->bound = std::sqrt(s->hu * s->hu + s->hv * s->hv);
    shapes.push_back(*s);
  }
  for (int k = 0; k < objects; ++k) {
    double z = 3.0 + 10.0 * u01(rng);
    double half = z * std::tan(M_PI / 6.0);  // fov 60, square
    Shape s;
    s.id = uint32_t(k + 3);
    s.c = {(2 * u01(rng) - 1) * half, (2 * u01(rng) - 1) * half * 0.9 - 0.2, -z};
    double size = 0.15 + 0.6 * u01(rng);
    s.kind = k % 3;
    if (s.kind == 0) {
      s.r = size;
      s.bound = size;
    } else if (s.kind == 1) {
      glm::dvec3 e(size, size * (0.4 + u01(rng)), size * (0.5 + u01(rng)));
      s.lo = s.c - e;
      s.hi = s.c + e;
      s.bound = glm::length(e);
    } else {
      s.n = glm::normalize(glm::dvec3(2 * u01(rng) - 1, 2 * u01(rng) - 1, 1.0));
      glm::dvec3 t(1, 2 * u01(rng) - 1, 0);
      s.u = glm::normalize(t - glm::dot(t, s.n) * s.n);
      s.v = glm::cross(s.n, s.u);
      s.hu = size * 1.5;
      s.hv = size;
      s.bound = std::sqrt(s.hu * s.hu + s.hv * s.hv);
    }
    shapes.push_back(s);
  }
  return shapes;
}

FragmentBufferData raycast(const ViewParams& view, const std::vector<Shape>& shapes) {
  const int w = view.buffer_width(), h = view.buffer_height();
  std::vector<std::vector<Fragment>> per(size_t(w) * h);
  std::vector<double> best_t(per.size(), 1e30);
  std::vector<glm::vec4> normals(per.size(), glm::vec4(0, 0, 1, 0));
  std::vector<Hit> hits;
  for (const Shape& s : shapes) {
    // Screen rectangle of the bounding sphere (the exact-image bound).
    int x0 = 0, x1 = w - 1, y0 = 0, y1 = h - 1;
    double z = -s.c.z, zmin = z - s.bound, zmax = z + s.bound;
    if (zmin > view.near) {
      auto px = [&](double edge, bool upper, double scale, int size) {
        double zz = (upper == (edge > 0)) ? zmin : zmax;
        return (edge / (zz * scale) + 1.0) * 0.5 * size - 0.5 + view.guard_px;
      };
      double sx = view.tan_half_fov_y * view.aspect, sy = view.tan_half_fov_y;
      x0 = std::max(0, int(std::floor(px(s.c.x - s.bound, false, sx, view.width))) - 1);
      x1 = std::min(w - 1, int(std::ceil(px(s.c.x + s.bound, true, sx, view.width))) + 1);
      y0 = std::max(0, int(std::floor(px(s.c.y - s.bound, false, sy, view.height))) - 1);
      y1 = std::min(h - 1, int(std::ceil(px(s.c.y + s.bound, true, sy, view.height))) + 1);
    }
    for (int j = y0; j <= y1; ++j)
      for (int i = x0; i <= x1; ++i) {
        glm::dvec3 dir(view.view_position(float(i), float(j), 1.0f));
        hits.clear();
        intersect(s, dir, hits);
        size_t p = size_t(j) * w + i;
        for (const Hit& hh : hits) {
          if (hh.t < view.near || hh.t > view.far) continue;
          bool front = glm::dot(hh.n, dir) < 0.0;
          per[p].push_back({float(hh.t), s.id | (front ? kFrontFacingBit : 0u)});
          if (hh.t < best_t[p]) {
            best_t[p] = hh.t;
            normals[p] = glm::vec4(glm::vec3(front ? hh.n : -hh.n), 0.0f);
          }
        }
      }
  }
  FragmentBufferData d;
  d.width = w;
  d.height = h;
  d.offsets.reserve(per.size() + 1);
  d.offsets.push_back(0);
  for (auto& v : per) {
    d.fragments.insert(d.fragments.end(), v.begin(), v.end());
    d.offsets.push_back(uint32_t(d.fragments.size()));
  }
  derive_visible_surface(d);
  d.visible_normal = normals;
  return d;
}

// --- measurement ---

struct Options {
  std::vector<int> res = {200, 400, 800};
  std::vector<int> samples = {64, 128, 256};
  float radius = 1.0f;
  int objects = 400;
  int reps = 3;
  bool cell_sweep = false;
  std::vector<float> cells = {1.0f, 0.5f, 0.25f, 0.125f};  // --cells: fractions of D for --cell-sweep
  double exact_budget_s = 60.0;  // skip exact-image where its estimated time exceeds this
  std::vector<std::string> skip;  // row-name prefixes not to run
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Timing {
  double ms = 0, build_ms = 0;
};

Timing time_kernel(DistanceKernels& k, const FragmentBuffer& fb, const ViewParams& view, const KernelParams& p,
                   int reps) {
  std::vector<double> ms, build;
  k.run(fb, view, p, false);  // warm-up (first dispatch, grid allocation)
  for (int r = 0; r < reps; ++r) {
    k.run(fb, view, p, false);
    ms.push_back(k.stats().ms);
    build.push_back(k.stats().build_ms);
  }
  return {median(ms), median(build)};
}

// Brute force over every fragment for one output pixel (double), to say
// which side of a mismatch is right.
std::pair<double, uint32_t> cpu_distance(const FragmentBufferData& d, const ViewParams& view, size_t o, float radius) {
  int x = int(o % view.width) + view.guard_px, y = int(o / view.width) + view.guard_px;
  size_t bp = size_t(y) * d.width + x;
  uint32_t a = d.visible_id[bp];
  glm::dvec3 p = glm::dvec3(view.view_position(float(x), float(y), 1.0f)) * double(d.visible_depth[bp]);
  double best = radius;
  uint32_t id = 0;
  int bi = -1, bj = -1;
  float bz = 0;
  for (int j = 0; j < d.height; ++j)
    for (int i = 0; i < d.width; ++i) {
      size_t q = size_t(j) * d.width + i;
      glm::dvec3 dir(view.view_position(float(i), float(j), 1.0f));
      for (uint32_t k = d.offsets[q]; k < d.offsets[q + 1]; ++k) {
        uint32_t fid = d.fragments[k].id_flags & kObjectIdMask;
        if (fid == a) continue;
        double dist = glm::length(dir * double(d.fragments[k].depth) - p);
        if (dist < best) best = dist, id = fid, bi = i, bj = j, bz = d.fragments[k].depth;
      }
    }
  std::fprintf(stderr, "    p = (%g %g %g) pixel %d,%d; nearest fragment at pixel %d,%d depth %g\n", p.x, p.y, p.z, x, y, bi, bj, double(bz));
  return {best, id};
}

size_t mismatches(const std::vector<float>& a, const std::vector<float>& b, const std::vector<uint32_t>& ia,
                  const std::vector<uint32_t>& ib, const FragmentBufferData& d, const ViewParams& view,
                  float radius) {
  size_t n = 0;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], 4) != 0 || ia[i] != ib[i]) {
      if (++n <= 3) {
        auto [cd, cid] = cpu_distance(d, view, i, radius);
        std::fprintf(stderr, "    mismatch at pixel %zu: %.9g (id %u) vs %.9g (id %u); CPU brute force %.9g (id %u)\n",
                     i, double(a[i]), ia[i], double(b[i]), ib[i], cd, cid);
      }
    }
  return n;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{"bench_kernels — the paper's Table 1 for the distance kernels on a synthetic dense scene ray cast on "
               "the CPU (no A-buffer cost): kernel ms per resolution; checks grid = naive grid = exact-image bit "
               "for bit; prints Markdown"};
  app.add_option("--res", opt.res, "Resolutions, comma-separated")->delimiter(',')->capture_default_str();
  app.add_option("--samples", opt.samples, "Sample counts of random / halton, comma-separated")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--radius", opt.radius, "Domain radius D (m)")->capture_default_str();
  app.add_option("--objects", opt.objects, "Random shapes in the scene")->capture_default_str();
  app.add_option("--reps", opt.reps, "Timed runs per cell (median; at least 1)")->capture_default_str();
  app.add_flag("--cell-sweep", opt.cell_sweep, "Also time the grid for several cell sizes");
  CLI::Option* cells = app.add_option("--cells", opt.cells, "Cell sizes of --cell-sweep as fractions of D, "
                                                            "comma-separated (implies --cell-sweep)")
                           ->delimiter(',')
                           ->capture_default_str();
  app.add_option("--exact-budget-s", opt.exact_budget_s, "Skip exact-image where its estimated time exceeds this")
      ->capture_default_str();
  app.add_option("--skip", opt.skip, "Row-name prefixes not to run, comma-separated (random,naive,exact,xray,"
                                     "directed,...)")
      ->delimiter(',');
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  opt.reps = std::max(1, opt.reps);
  if (cells->count() > 0) opt.cell_sweep = true;

  GlContext context;
  std::printf("renderer: %s (%s, %s)\n", context.renderer().c_str(), context.version().c_str(),
              context.platform().c_str());
  DistanceKernels kernels(context);
  std::vector<Shape> shapes = dense_scene(opt.objects, 42);

  struct Column {
    int res;
    uint64_t fragments;
    uint32_t max_dc;
    std::map<std::string, std::string> cell;
  };
  std::vector<Column> cols;
  std::vector<std::string> rows;
  auto add_row = [&](const std::string& r) {
    if (std::find(rows.begin(), rows.end(), r) == rows.end()) rows.push_back(r);
  };
  auto fmt = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, v < 10 ? "%.2f" : v < 100 ? "%.1f" : "%.0f", v);
    return std::string(b);
  };

  for (int res : opt.res) {
    Camera cam;
    cam.position = {0, 0, 0};
    cam.target = {0, 0, -1};
    cam.fov_y_deg = 60;
    cam.near = 0.05f;
    cam.far = 100;
    cam.width = cam.height = res;
    ViewParams view = make_view(cam, 0);
    auto t0 = std::chrono::steady_clock::now();
    FragmentBufferData data = raycast(view, shapes);
    FragmentBuffer fb = upload_fragment_buffer(data);
    double cast_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "%d^2: %llu fragments (max %u per pixel), ray cast + upload %.1f s\n", res,
                 (unsigned long long)fb.fragment_count, fb.max_depth_complexity, cast_s);
    Column col{res, fb.fragment_count, fb.max_depth_complexity, {}};
    auto skipped = [&](const std::string& row) {
      for (const std::string& k : opt.skip)
        if (row.rfind(k, 0) == 0 || (k == "naive" && row.find("naive") != std::string::npos)) return true;
      return false;
    };
    auto measure = [&](const std::string& row, KernelParams p, int reps) {
      p.radius_m = opt.radius;
      if (skipped(row)) return Timing{};
      Timing t = time_kernel(kernels, fb, view, p, reps);
      add_row(row);
      col.cell[row] = fmt(t.ms) + (t.build_ms > 0 ? " (build " + fmt(t.build_ms) + ")" : "");
      std::fprintf(stderr, "  %-22s %9.2f ms\n", row.c_str(), t.ms);
      return t;
    };
    KernelParams p;
    for (KernelType k : {KernelType::Random, KernelType::Halton})
      for (int s : opt.samples) {
        p = KernelParams{};
        p.kernel = k;
        p.samples = s;
        measure(std::string(to_string(k)) + " " + std::to_string(s), p, opt.reps);
      }
    p = KernelParams{};
    p.kernel = KernelType::Grid;
    measure("grid", p, opt.reps);
    p.radius_m = opt.radius;
    kernels.run(fb, view, p, false);
    std::vector<float> gd = kernels.read_distance();
    std::vector<uint32_t> gi = kernels.read_nearest_id();
    p.grid_naive = true;
    if (!skipped("grid (naive 27 x D)")) {
      measure("grid (naive 27 x D)", p, 1);
      size_t naive_diff =
          mismatches(gd, kernels.read_distance(), gi, kernels.read_nearest_id(), data, view, opt.radius);
      add_row("grid != naive (pixels)");
      col.cell["grid != naive (pixels)"] = std::to_string(naive_diff);
    }
    // exact-image costs ~res^4 (pixels x bound area): extrapolate from the
    // previous resolution and skip it when over budget.
    double est_s = 0;
    if (!cols.empty() && cols.back().cell.count("exact-image ms raw")) {
      double prev = std::stod(cols.back().cell["exact-image ms raw"]);
      double f = double(res) / cols.back().res;
      est_s = prev * f * f * f * f / 1000.0;
    }
    add_row("exact-image");
    add_row("grid != exact-image (pixels)");
    if (est_s <= opt.exact_budget_s && !skipped("exact-image")) {
      p = KernelParams{};
      p.kernel = KernelType::ExactImage;
      p.radius_m = opt.radius;
      kernels.run(fb, view, p, false);
      double ms = kernels.stats().ms;
      col.cell["exact-image"] = fmt(ms);
      col.cell["exact-image ms raw"] = std::to_string(ms);
      col.cell["grid != exact-image (pixels)"] =
          std::to_string(mismatches(gd, kernels.read_distance(), gi, kernels.read_nearest_id(), data, view, opt.radius));
      std::fprintf(stderr, "  %-22s %9.2f ms\n", "exact-image", ms);
    } else {
      col.cell["exact-image"] = "skipped (est. " + fmt(est_s) + " s)";
      col.cell["grid != exact-image (pixels)"] = "-";
    }
    p = KernelParams{};
    p.kernel = KernelType::XRay;
    measure("xray", p, opt.reps);
    p.kernel = KernelType::XRayBack;
    measure("xray-back", p, opt.reps);
    p.kernel = KernelType::Directed;
    measure("1 vector (directed)", p, opt.reps);
    p.directed_cone = true;
    p.samples = 16;
    measure("directed cone 16", p, 1);
    if (opt.cell_sweep) {
      for (float f : opt.cells) {
        p = KernelParams{};
        p.kernel = KernelType::Grid;
        p.grid_cell_fraction = f;
        char name[48];
        std::snprintf(name, sizeof name, "grid cell D*%.3g", double(f));
        measure(name, p, opt.reps);
      }
    }
    cols.push_back(col);
  }

  std::printf("\nScene: floor + wall + %d random spheres/boxes/quads, depth 3-13 m, fov 60, D = %.2f m; "
              "fragments ray cast on the CPU and uploaded (no A-buffer time). Kernel ms = glFinish-bounded, "
              "median of %d (grid includes its build).\n\n",
              opt.objects, double(opt.radius), opt.reps);
  std::printf("| kernel |");
  for (const Column& c : cols) std::printf(" %d² |", c.res);
  std::printf("\n|---|");
  for (size_t i = 0; i < cols.size(); ++i) std::printf("---|");
  std::printf("\n| fragments (max/pixel) |");
  for (const Column& c : cols) std::printf(" %llu (%u) |", (unsigned long long)c.fragments, c.max_dc);
  std::printf("\n");
  for (const std::string& r : rows) {
    std::printf("| %s |", r.c_str());
    for (const Column& c : cols) {
      auto it = c.cell.find(r);
      std::printf(" %s |", it == c.cell.end() ? "-" : it->second.c_str());
    }
    std::printf("\n");
  }
  return 0;
}
