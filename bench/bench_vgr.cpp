// bench_vgr — the visibility-guided renderer at scale (issue 5, docs/architecture.md §5).
//
//   bench_vgr [--generate] [--scene DIR]... [--size W H] [--all-frames N]
//     Generated factories of 1 M, 4 M, 16 M triangles (--generate makes them
//     once under /tmp/ssdf_bench_vgr_*), the same camera path for each:
//       * cold start: time to the first complete frame of a fresh renderer vs
//         the pure Draco decode time (one thread, Package::load_chunk) of the
//         chunks it needed (its relevant set) and of those it decoded (RAW
//         ratio: on llvmpipe the frame itself costs far more than the decode);
//         then the STREAMING OVERHEAD: a data-cold, GL-warm frame
//         (SceneRenderer::evict_all) minus its warm twin, paired, and the
//         frame's own wait + upload time, each over the serial decode time;
//       * warm frame time and triangles drawn with culling vs drawing all
//         (--no-culling; N frames of the path, after one loading frame);
//       * the 16 M / 1 M ratio of the culled frame time, sequential (lowest
//         of 3 rounds' medians) and interleaved (scenes alternating frame by
//         frame: the same load from other processes on every scene).
//     Then on the first scene: per-frame cost of one moving object (the
//     dynamic car) and one deforming object (the hose) vs a static frame,
//     beside the Embree full build and the refit for the same change, and
//     the query cost of the two-level (refittable) vs single-level BVH.
//   bench_vgr --dynamics-only --scene DIR: just that table.
//   bench_vgr --tile ...
//     The 1 M factory and copies of it tiled 4 and 16 times side by side (the
//     same level of detail; the generator raises the detail with the target,
//     so its own 16 M scene has more triangles in view).
//   bench_vgr --rss DIR --gpu-budget-mb M --cache-budget-mb C
//     The camera path under those budgets (run it under /usr/bin/time -v for
//     the peak RSS); prints the resident high-water marks. --no-culling: the
//     same with every chunk drawn (the old load-everything footprint).
//
// Kernel xray by default (--kernel K: the kernel's cost does not depend on
// the scene size, only on the view; a cheap one keeps the renderer's share
// visible), D = 0.5 m, A-buffer two-pass (the fastest mode on llvmpipe,
// bench_abuffer). Prints tables; asserts nothing (CONTRIBUTING.md).
#include <ssdf/stopwatch.hpp>
#include <data_tools/factory.hpp>
#include <data_tools/package_writer.hpp>
#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <ssdf/camera.hpp>
#include <ssdf/gl_context.hpp>
#include <ssdf/reference/groundtruth.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <numeric>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using ssdf::Clock;  // ssdf/stopwatch.hpp
using ssdf::ms_since;

namespace {


double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

ssdf::Camera read_camera(const fs::path& p) {
  std::vector<uint8_t> b = vgr::read_file_bytes(p);
  return ssdf::camera_from_json(std::string(b.begin(), b.end()));
}

// A walk along the line from the package's default camera: 0.6 m per frame
// along +x, the view swinging slowly (same path for every scale: the
// generator puts the default camera at the same place).
std::vector<ssdf::Camera> camera_path(const fs::path& scene, int w, int h, int frames) {
  ssdf::Camera base = read_camera(scene / "cameras" / "default.json");
  base.width = w;
  base.height = h;
  std::vector<ssdf::Camera> out;
  for (int f = 0; f < frames; ++f) {
    ssdf::Camera c = base;
    const glm::vec3 step(0.6f * f, 0.0f, 0.0f);
    c.position += step;
    const float a = 0.25f * std::sin(0.4f * f);
    glm::vec3 d = base.target - base.position;
    d = glm::vec3(std::cos(a) * d.x - std::sin(a) * d.z, d.y, std::sin(a) * d.x + std::cos(a) * d.z);
    c.target = c.position + d;
    out.push_back(c);
  }
  return out;
}

ssdf::KernelType g_kernel = ssdf::KernelType::XRay;
vgr::CaptureBackend g_capture = vgr::CaptureBackend::Raster;

vgr::RenderRequest request(const ssdf::Camera& c) {
  vgr::RenderRequest r;
  r.camera = c;
  r.params.kernel = g_kernel;
  r.capture = g_capture;
  r.params.radius_m = 0.5f;
  r.abuffer = ssdf::ABufferMode::TwoPass;
  return r;
}

double stat_ms(const vgr::RenderResult& r, const char* key) {
  return nlohmann::json::parse(r.stats_json)["timings_ms"].value(key, 0.0);
}

struct ScaleRow {
  std::string name;
  uint64_t triangles = 0;
  uint32_t chunks = 0;
  double cold_ms = 0, cold_plan_ms = 0, cold_decode_1t_ms = 0, cold_decode_worker_ms = 0, cold_warm_ms = 0;
  uint32_t cold_decoded = 0, cold_relevant = 0;
  double cold_needed_1t_ms = 0, datacold_ms = 0, datacold_warm_ms = 0, datacold_diff_ms = 0, datacold_plan_diff_ms = 0;
  double datacold_wait_ms = 0, datacold_upload_ms = 0;
  uint32_t datacold_decoded = 0, datacold_cold_rounds = 0;
  int datacold_iterations = 0;
  double cull_ms = 0, cull_plan_ms = 0, cull_abuffer_ms = 0, cull_kernel_ms = 0;
  double cull_tris = 0, cull_chunks = 0, cull_relevant = 0, cull_visible = 0, cull_frustum = 0;
  double all_ms = 0, all_abuffer_ms = 0, all_tris = 0, all_load_ms = 0;
  bool all_complete = true, cull_complete = true;
};

ScaleRow run_scale(const fs::path& dir, const ssdf::GlContext& ctx, int w, int h, int all_frames, bool skip_all) {
  vgr::Package pkg = vgr::Package::open(dir);
  ScaleRow row;
  row.name = dir.filename().string();
  row.triangles = pkg.manifest().triangles;
  row.chunks = uint32_t(pkg.manifest().chunks.size());
  const std::vector<ssdf::Camera> path = camera_path(dir, w, h, 12);

  // Cold start: a fresh renderer (nothing resident), the loader records what
  // it decodes.
  std::mutex mu;
  std::vector<uint32_t> decoded;
  vgr::SceneRendererOptions opt;
  opt.loader = [&](uint32_t c) {
    {
      std::lock_guard lock(mu);
      decoded.push_back(c);
    }
    return pkg.load_chunk(c);
  };
  opt.prefetch = false;  // the warm path below measures without prefetch effects on the cold set
  {
    vgr::SceneRenderer r(pkg, ctx, opt);
    auto t0 = Clock::now();
    vgr::RenderResult first = r.render(request(path[0]));
    row.cold_ms = ms_since(t0);
    row.cold_plan_ms = stat_ms(first, "plan");
    row.cold_decoded = first.vgr.chunks_decoded;
    row.cold_relevant = first.vgr.chunks_relevant;
    row.cold_decode_worker_ms = first.vgr.decode_ms;
    std::vector<uint32_t> set;
    {
      std::lock_guard lock(mu);
      set = decoded;
    }
    std::sort(set.begin(), set.end());
    set.erase(std::unique(set.begin(), set.end()), set.end());
    auto td = Clock::now();
    for (uint32_t c : set) {
      vgr::ChunkMesh m = pkg.load_chunk(c);
      (void)m;
    }
    row.cold_decode_1t_ms = ms_since(td);
    // What the frame needed: its relevant chunks, decoded serially.
    {
      auto tn = Clock::now();
      for (uint32_t c : first.vgr.relevant_chunks) (void)pkg.load_chunk(c);
      row.cold_needed_1t_ms = ms_since(tn);
    }
    // The same view again, everything resident: what the frame costs without streaming.
    std::vector<double> again;
    for (int i = 0; i < 5; ++i) {
      auto tw = Clock::now();
      r.render(request(path[0]));
      again.push_back(ms_since(tw));
    }
    row.cold_warm_ms = median(again);
    // Data-cold, GL-warm: evict_all() drops every chunk, the GL objects and
    // buffers stay; the difference to the warm frame is the streaming path.
    std::vector<double> dc, dc_warm, diff, wait, upload, plan_diff;
    for (int i = 0; i < 7; ++i) {
      r.evict_all();
      auto tc = Clock::now();
      vgr::RenderResult c = r.render(request(path[0]));
      dc.push_back(ms_since(tc));
      row.datacold_decoded = c.vgr.chunks_decoded;
      row.datacold_cold_rounds = c.vgr.cold_rounds;
      row.datacold_iterations = c.vgr.iterations;
      wait.push_back(c.vgr.wait_ms);
      upload.push_back(c.vgr.upload_ms);
      auto tw = Clock::now();
      vgr::RenderResult w = r.render(request(path[0]));
      dc_warm.push_back(ms_since(tw));
      diff.push_back(dc.back() - dc_warm.back());  // paired: the same load hits both
      plan_diff.push_back(stat_ms(c, "plan") - stat_ms(w, "plan"));
    }
    row.datacold_ms = median(dc);
    row.datacold_warm_ms = median(dc_warm);
    row.datacold_diff_ms = median(diff);
    row.datacold_plan_diff_ms = median(plan_diff);
    row.datacold_wait_ms = median(wait);
    row.datacold_upload_ms = median(upload);

    // Warm path with culling: the path once to load, then 3 rounds measured;
    // the frame time is the lowest of the rounds' medians (the machine is
    // shared: the minimum filters other people's load), the rest medians
    // over every measured frame.
    for (const ssdf::Camera& c : path) r.render(request(c));
    std::vector<double> t, plan, ab, kern, round_medians;
    double tris = 0, chunks = 0, rel = 0, vis = 0, fr = 0;
    for (int round = 0; round < 3; ++round) {
    std::vector<double> rt;
    for (const ssdf::Camera& c : path) {
      auto tf = Clock::now();
      vgr::RenderResult res = r.render(request(c));
      t.push_back(ms_since(tf));
      plan.push_back(stat_ms(res, "plan"));
      ab.push_back(stat_ms(res, "abuffer"));
      kern.push_back(stat_ms(res, "kernel"));
      tris += double(res.vgr.triangles_drawn);
      chunks += res.vgr.chunks_drawn;
      rel += res.vgr.chunks_relevant;
      vis += res.vgr.chunks_visible;
      fr += res.vgr.chunks_in_frustum;
      row.cull_complete = row.cull_complete && res.complete;
      rt.push_back(t.back());
    }
    round_medians.push_back(median(rt));
    }
    const double n = 3.0 * double(path.size());
    row.cull_ms = *std::min_element(round_medians.begin(), round_medians.end());
    row.cull_plan_ms = median(plan);
    row.cull_abuffer_ms = median(ab);
    row.cull_kernel_ms = median(kern);
    row.cull_tris = tris / n;
    row.cull_chunks = chunks / n;
    row.cull_relevant = rel / n;
    row.cull_visible = vis / n;
    row.cull_frustum = fr / n;
  }
  // Drawing everything: one loading frame, then all_frames of the path.
  if (!skip_all) {
    vgr::SceneRenderer r(pkg, ctx);
    vgr::RenderRequest q = request(path[0]);
    q.culling = false;
    auto tl = Clock::now();
    r.render(q);
    row.all_load_ms = ms_since(tl);
    std::vector<double> t, ab;
    double tris = 0;
    for (int f = 0; f < all_frames; ++f) {
      q.camera = path[size_t(f) % path.size()];
      auto tf = Clock::now();
      vgr::RenderResult res = r.render(q);
      t.push_back(ms_since(tf));
      ab.push_back(stat_ms(res, "abuffer"));
      tris += double(res.vgr.triangles_drawn);
      row.all_complete = row.all_complete && res.complete;
    }
    row.all_ms = median(t);
    row.all_abuffer_ms = median(ab);
    row.all_tris = tris / std::max(1, all_frames);
  }
  return row;
}

// Paired frame times: one warm renderer per scene, the camera path frame by
// frame alternating between the scenes, 5 rounds — every scene's frames see
// the same load from other processes (this machine is shared), so the ratio
// is meaningful even when the absolute times drift.
void interleaved(const std::vector<fs::path>& scenes, const ssdf::GlContext& ctx, int w, int h) {
  std::vector<std::unique_ptr<vgr::Package>> pkgs;
  std::vector<std::unique_ptr<vgr::SceneRenderer>> rs;
  for (const fs::path& d : scenes) {
    pkgs.push_back(std::make_unique<vgr::Package>(vgr::Package::open(d)));
    rs.push_back(std::make_unique<vgr::SceneRenderer>(*pkgs.back(), ctx));
  }
  const std::vector<ssdf::Camera> path = camera_path(scenes.front(), w, h, 12);
  for (size_t k = 0; k < rs.size(); ++k)
    for (const ssdf::Camera& c : path) rs[k]->render(request(c));  // load + warm
  std::vector<std::vector<double>> t(rs.size());
  std::vector<double> tris(rs.size(), 0.0);
  for (int round = 0; round < 5; ++round)
    for (const ssdf::Camera& c : path)
      for (size_t k = 0; k < rs.size(); ++k) {
        auto t0 = Clock::now();
        vgr::RenderResult res = rs[k]->render(request(c));
        t[k].push_back(ms_since(t0));
        tris[k] += double(res.vgr.triangles_drawn);
      }
  std::printf("\n## Interleaved warm frames (culling; 5 rounds x 12 frames, scenes alternating frame by frame)\n\n");
  std::printf("| scene | frame ms median | p10 | p90 | tris drawn | ratio to first |\n|---|---|---|---|---|---|\n");
  auto pct = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[size_t(q * double(v.size() - 1))];
  };
  for (size_t k = 0; k < rs.size(); ++k)
    std::printf("| %s | %.0f | %.0f | %.0f | %.3f M | %.2f |\n", scenes[k].filename().c_str(), median(t[k]),
                pct(t[k], 0.1), pct(t[k], 0.9), tris[k] / double(t[k].size()) / 1e6, median(t[k]) / median(t[0]));
}

void dynamics(const fs::path& dir, const ssdf::GlContext& ctx, int w, int h) {
  vgr::Package pkg = vgr::Package::open(dir);
  const vgr::Manifest& m = pkg.manifest();
  const vgr::ObjectInfo *car = nullptr, *hose = nullptr;
  for (const vgr::ObjectInfo& o : m.objects) {
    if (!car && !o.motion.empty() && o.name.find("car_body") != std::string::npos) car = &o;
    if (!hose && !o.deformable.empty()) hose = &o;
  }
  if (!car || !hose) {
    std::printf("dynamics: no dynamic car or deformable hose in %s\n", dir.c_str());
    return;
  }
  std::printf("\n## Dynamic content on %s (%llu triangles), %dx%d, kernel %s, D = 0.5 m, median of 12 alternating pairs\n\n",
              dir.filename().c_str(), (unsigned long long)m.triangles, w, h, ssdf::to_string(g_kernel));
  std::printf("| view | static frame ms | time advancing ms | extra | dynamics ms (pose + deform + upload) | truth BVH builds ms, out of core (of which decode) | truth refits + top level for the same change ms (median of 5) | truth render ms |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const vgr::ObjectInfo* o : {car, hose}) {
    ssdf::Camera cam;
    const glm::vec3 c = o->bounds.center();
    cam.target = c;
    cam.position = c + glm::vec3(2.5f, 1.8f, 3.2f);
    cam.width = w;
    cam.height = h;
    cam.near = 0.05f;
    cam.far = 200.0f;
    cam.fov_y_deg = 55.0f;
    vgr::SceneRenderer r(pkg, ctx);
    vgr::RenderRequest q = request(cam);
    for (int i = 0; i < 3; ++i) r.render(q);  // load + warm at t = 0
    // Alternating pairs (time advanced, then the same time again) so that
    // load from other processes hits both alike.
    std::vector<double> st, dy, dyn_ms;
    for (int i = 0; i < 12; ++i) {
      q.time = 0.05 * (i + 1);  // the car moves ~1 cm, the hose waves
      auto t0 = Clock::now();
      vgr::RenderResult res = r.render(q);
      dy.push_back(ms_since(t0));
      dyn_ms.push_back(res.vgr.dynamics_ms);
      t0 = Clock::now();
      r.render(q);  // nothing changed: a static frame
      st.push_back(ms_since(t0));
    }
    // The truth (out of core, ray_truth.hpp): its BVHs once, then the same change refits or moves instances.
    vgr::RenderRequest g = q;
    g.groundtruth = true;
    g.params.kernel = ssdf::KernelType::ExactImage;
    g.time = 0.0;
    vgr::RenderResult built = r.render(g);
    std::vector<double> refit, truth_render;
    for (int i = 0; i < 5; ++i) {
      g.time = 0.6 + 0.05 * i;
      vgr::RenderResult gr = r.render(g);
      refit.push_back(gr.vgr.truth_refit_ms);
      truth_render.push_back(stat_ms(gr, "kernel"));
    }
    const double s = median(st), d = median(dy);
    std::printf("| %s (%s) | %.1f | %.1f | %+.1f%% | %.2f | %.0f (%.0f) | %.1f | %.0f |\n", o == car ? "moving car" : "deforming hose",
                o->name.c_str(), s, d, 100.0 * (d - s) / s, median(dyn_ms), built.vgr.truth_build_ms,
                built.vgr.truth_decode_ms, median(refit), median(truth_render));
  }
  // What the two-level (refittable) BVH costs the queries: the same triangles
  // in the single-level HIGH-quality scene (static) and the two-level one
  // (dynamic), the same view and kernel.
  {
    ssdf::Camera cam;
    cam.target = car->bounds.center();
    cam.position = cam.target + glm::vec3(2.5f, 1.8f, 3.2f);
    cam.width = w;
    cam.height = h;
    cam.near = 0.05f;
    cam.far = 200.0f;
    cam.fov_y_deg = 55.0f;
    const ssdf::ViewParams view = ssdf::make_view(cam);
    ssdf::KernelParams p;
    p.kernel = ssdf::KernelType::ExactImage;
    p.radius_m = 0.5f;
    std::vector<vgr::ChunkMesh> meshes;
    for (const vgr::ChunkInfo& c : m.chunks) meshes.push_back(pkg.load_chunk(c.index));
    std::printf("\n| Embree scene | build ms | truth render ms (median of 3) |\n|---|---|---|\n");
    for (bool dyn : {false, true}) {
      auto t0 = Clock::now();
      ssdf::GroundTruthScene g(0, dyn);
      for (const vgr::ChunkInfo& c : m.chunks)
        g.add_mesh(c.object_id, meshes[c.index].positions, meshes[c.index].indices, m.objects[c.object_id - 1].transform);
      g.commit();
      const double b = ms_since(t0);
      std::vector<double> rt;
      for (int i = 0; i < 3; ++i) {
        auto tr = Clock::now();
        (void)g.render(view, p);
        rt.push_back(ms_since(tr));
      }
      std::printf("| %s | %.0f | %.0f |\n", dyn ? "dynamic (two-level, LOW top + per-mesh BVHs)" : "static (single-level, HIGH)", b,
                  median(rt));
    }
  }
}

// `copies` copies of a package side by side along +z (hall walls between
// them), copy 0 unchanged (motion, deformable, cameras), the others static:
// N x the triangles at the same level of detail, the camera path in copy 0.
void tile_package(const fs::path& src, const fs::path& dst, int copies) {
  vgr::Package pkg = vgr::Package::open(src);
  const vgr::Manifest& m = pkg.manifest();
  data_tools::WriterOptions wo;
  wo.generator = "bench_vgr tile of " + src.filename().string();
  data_tools::PackageWriter w(dst, wo);
  const float pitch = m.bounds.extent().z + 4.0f;
  for (int k = 0; k < copies; ++k) {
    const glm::mat4 shift = glm::translate(glm::mat4(1.0f), glm::vec3(0.0f, 0.0f, pitch * float(k)));
    for (const vgr::ObjectInfo& o : m.objects) {
      const uint32_t id = w.add_object(k ? o.name + "#" + std::to_string(k) : o.name,
                                       k ? vgr::ObjectKind::Static : o.kind, shift * o.transform);
      for (uint32_t c : o.chunks) {
        vgr::ChunkMesh mesh = pkg.load_chunk(c);
        w.add_mesh(id, mesh.positions, mesh.indices);
      }
      if (k == 0 && !o.deformable.empty()) {
        w.add_file(o.deformable, vgr::read_file_bytes(src / o.deformable));
        w.set_deformable(id, o.deformable);
      }
      if (k == 0 && !o.motion.empty()) {
        w.add_file(o.motion, vgr::read_file_bytes(src / o.motion));
        w.set_motion(id, o.motion);
      }
    }
  }
  for (const char* cam : {"cameras/default.json", "cameras/overview.json"})
    if (fs::exists(src / cam)) w.add_file(cam, vgr::read_file_bytes(src / cam));
  w.commit();
}

int rss_run(const fs::path& dir, double gpu_mb, double cache_mb, int w, int h, bool culling) {
  vgr::Package pkg = vgr::Package::open(dir);
  ssdf::GlContext ctx;
  vgr::SceneRendererOptions opt;
  opt.gpu_budget_bytes = uint64_t(gpu_mb * 1048576.0);
  opt.cache_budget_bytes = uint64_t(cache_mb * 1048576.0);
  vgr::SceneRenderer r(pkg, ctx, opt);
  uint64_t gpu_peak = 0, cpu_peak = 0;
  bool complete = true;
  int frames = 0;
  for (const ssdf::Camera& c : camera_path(dir, w, h, 12)) {
    vgr::RenderRequest q = request(c);
    q.culling = culling;
    vgr::RenderResult res = r.render(q);
    gpu_peak = std::max(gpu_peak, res.vgr.gpu_peak_bytes);
    cpu_peak = std::max(cpu_peak, res.vgr.cpu_peak_bytes);
    complete = complete && res.complete;
    ++frames;
  }
  std::printf("rss run %s%s: %d frames, all complete %s, gpu peak %.1f MiB (budget %.0f), cpu peak %.1f MiB (budget %.0f)\n",
              dir.filename().c_str(), culling ? "" : " (no culling)", frames, complete ? "yes" : "NO", gpu_peak / 1048576.0, gpu_mb,
              cpu_peak / 1048576.0, cache_mb);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_vgr — the visibility-guided renderer at scale: cold start and streaming overhead, culling "
               "vs drawing all, the 16 M / 1 M frame-time ratio, dynamic and deforming objects (the modes are "
               "described at the top of bench/bench_vgr.cpp); prints tables"};
  bool dynamics_only = false;
  std::vector<fs::path> scenes;
  bool generate = false, tile = false, rss_all = false, skip_all = false;
  std::pair<int, int> size{320, 240};
  int all_frames = 3;
  std::string kernel = ssdf::to_string(g_kernel);
  fs::path rss_dir;
  double gpu_mb = 0, cache_mb = 0;
  app.add_flag("--generate", generate, "Generate the missing 1 M, 4 M, 16 M factories under the temporary directory");
  app.add_option("--scene", scenes, "Scene package directory (repeatable; default: the generated factories)");
  app.add_option("--size", size, "Image width and height")->capture_default_str();
  app.add_option("--all-frames", all_frames, "Frames of the path drawn without culling")->capture_default_str();
  app.add_option("--kernel", kernel, "Kernel of every frame")
      ->check(CLI::IsMember({"random", "halton", "exact-image", "grid", "directed", "xray", "xray-back"}))
      ->capture_default_str();
  std::string capture = vgr::to_string(g_capture);
  app.add_option("--capture", capture, "How every frame captures its fragments: raster (the GL A-buffer) | rays (Embree)")
      ->check(CLI::IsMember({"raster", "rays"}))
      ->capture_default_str();
  app.add_flag("--tile", tile, "The 1 M factory and copies of it tiled 4 and 16 times (same level of detail)");
  app.add_flag("--skip-all", skip_all, "Leave out the frames drawn without culling");
  app.add_flag("--dynamics-only", dynamics_only, "Only the dynamic / deforming object table, on the first scene");
  app.add_flag("--no-culling", rss_all, "--rss: draw every chunk (the load-everything footprint)");
  app.add_option("--rss", rss_dir, "Walk the camera path of this package under the budgets below and print the "
                                   "resident high-water marks (run under /usr/bin/time -v for the peak RSS)");
  app.add_option("--gpu-budget-mb", gpu_mb, "--rss: GPU budget in MB (default 2048)");
  app.add_option("--cache-budget-mb", cache_mb, "--rss: chunk cache budget in MB (default 1024)");
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  g_kernel = ssdf::kernel_from_string(kernel);
  g_capture = vgr::capture_backend_from_string(capture);
  const int w = size.first, h = size.second;
  try {
    if (!rss_dir.empty())
      return rss_run(rss_dir, gpu_mb > 0 ? gpu_mb : 2048, cache_mb > 0 ? cache_mb : 1024, w, h, !rss_all);
    if (tile) {
      // Same level of detail at every size: the 1 M factory tiled 4 and 16 times.
      const fs::path base = fs::temp_directory_path() / "ssdf_bench_vgr_1M";
      scenes = {base};
      for (int n : {4, 16}) {
        fs::path d = fs::temp_directory_path() / ("ssdf_bench_vgr_1Mx" + std::to_string(n));
        if (!fs::exists(d / "scene.json")) {
          auto t0 = Clock::now();
          tile_package(base, d, n);
          std::fprintf(stderr, "tiled %s in %.1f s\n", d.c_str(), ms_since(t0) / 1000.0);
        }
        scenes.push_back(d);
      }
    }
    if (scenes.empty()) {
      for (uint64_t n : {1000000ull, 4000000ull, 16000000ull}) {
        fs::path d = fs::temp_directory_path() / ("ssdf_bench_vgr_" + std::to_string(n / 1000000) + "M");
        if (!fs::exists(d / "scene.json")) {
          if (!generate) {
            std::fprintf(stderr, "bench_vgr: %s missing (pass --generate or --scene DIR)\n", d.c_str());
            return 2;
          }
          auto t0 = Clock::now();
          data_tools::FactoryOptions opt;
          opt.target_triangles = n;
          data_tools::generate_factory(d, opt);
          std::fprintf(stderr, "generated %s in %.1f s\n", d.c_str(), ms_since(t0) / 1000.0);
        }
        scenes.push_back(d);
      }
    }
    ssdf::GlContext ctx;
    if (dynamics_only) {
      dynamics(scenes.front(), ctx, w, h);
      return 0;
    }
    std::printf("# bench_vgr on %s (%s), %dx%d, kernel %s, D = 0.5 m, %s capture, 12-frame camera path\n\n",
                ctx.renderer().c_str(), ctx.platform().c_str(), w, h, ssdf::to_string(g_kernel),
                g_capture == vgr::CaptureBackend::Rays ? "ray-cast (Embree)" : "two-pass A-buffer");
    std::vector<ScaleRow> rows;
    for (const fs::path& d : scenes) {
      std::fprintf(stderr, "bench_vgr: %s ...\n", d.c_str());
      rows.push_back(run_scale(d, ctx, w, h, all_frames, skip_all));
    }
    std::printf("## Culling vs drawing all (warm frames, medians)\n\n");
    std::printf("| scene | triangles | chunks | in frustum | visible | relevant | drawn | tris drawn (cull) | frame ms (cull) | plan / A-buffer / kernel ms | tris drawn (all) | frame ms (all) | A-buffer ms (all) |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const ScaleRow& r : rows)
      std::printf("| %s | %.2f M | %u | %.0f | %.0f | %.0f | %.0f | %.3f M | %.0f%s | %.0f / %.0f / %.0f | %.2f M | %.0f%s | %.0f |\n",
                  r.name.c_str(), r.triangles / 1e6, r.chunks, r.cull_frustum, r.cull_visible, r.cull_relevant,
                  r.cull_chunks, r.cull_tris / 1e6, r.cull_ms, r.cull_complete ? "" : " (INCOMPLETE)", r.cull_plan_ms,
                  r.cull_abuffer_ms, r.cull_kernel_ms, r.all_tris / 1e6, r.all_ms,
                  r.all_complete ? "" : " (INCOMPLETE)", r.all_abuffer_ms);
    if (rows.size() >= 2)
      std::printf("\nframe-time ratio (culling) %s / %s = %.2f (target <= 1.5); drawing all: %.2f\n",
                  rows.back().name.c_str(), rows.front().name.c_str(), rows.back().cull_ms / rows.front().cull_ms,
                  rows.back().all_ms / rows.front().all_ms);
    std::printf("\n## Cold start (fresh renderer, first complete frame at the path's first camera)\n\n");
    std::printf("| scene | first frame ms (fresh renderer) | of which plan ms | warm same view ms | chunks decoded | relevant (needed) | Draco decode, 1 thread: decoded / needed ms | worker decode ms | RAW first / decode(needed) | data-cold frame ms (evict_all, GL warm) | its warm twin ms | paired diff ms (plan diff) | wait + upload ms | STREAMING OVERHEAD paired diff / decode(decoded) | (wait + upload) / decode(decoded) | rounds (CPU cold rounds) |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const ScaleRow& r : rows) {
      const double dec = std::max(1e-3, r.cold_decode_1t_ms);
      std::printf("| %s | %.0f | %.0f | %.0f | %u | %u | %.1f / %.1f | %.1f | %.1f | %.0f | %.0f | %.1f (%.1f) | %.1f + %.1f | %.2f | %.2f | %d (%u) |\n",
                  r.name.c_str(), r.cold_ms, r.cold_plan_ms, r.cold_warm_ms, r.cold_decoded, r.cold_relevant,
                  r.cold_decode_1t_ms, r.cold_needed_1t_ms, r.cold_decode_worker_ms,
                  r.cold_ms / std::max(1e-3, r.cold_needed_1t_ms), r.datacold_ms, r.datacold_warm_ms, r.datacold_diff_ms,
                  r.datacold_plan_diff_ms, r.datacold_wait_ms, r.datacold_upload_ms, r.datacold_diff_ms / dec,
                  (r.datacold_wait_ms + r.datacold_upload_ms) / dec, r.datacold_iterations, r.datacold_cold_rounds);
    }
    std::printf("\n(no-culling loading frame: ");
    for (const ScaleRow& r : rows) std::printf("%s %.0f ms; ", r.name.c_str(), r.all_load_ms);
    std::printf(")\n");
    if (scenes.size() >= 2) interleaved(scenes, ctx, w, h);
    dynamics(scenes.front(), ctx, w, h);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_vgr: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
