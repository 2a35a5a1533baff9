// The "load everything" render path (issue 3); see scene_renderer.hpp.
#include <vgr/scene_renderer.hpp>

#include <ssdf/colormap.hpp>
#include <ssdf/gpu_mesh.hpp>
#include <ssdf/groundtruth.hpp>
#include <ssdf/image_io.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <limits>

namespace vgr {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
}  // namespace

struct SceneRenderer::Impl {
  const Package& package;
  const ssdf::GlContext& context;
  std::vector<ssdf::GpuMesh> meshes;      // one per chunk, chunk order
  std::vector<ssdf::DrawItem> draws;      // deterministic: chunk order
  std::unique_ptr<ssdf::ABuffer> abuffer;
  ssdf::ABufferMode abuffer_mode{};
  std::unique_ptr<ssdf::DistanceKernels> kernels;
  std::unique_ptr<ssdf::GroundTruthScene> truth;  // built on the first groundtruth request
  double truth_build_ms = 0.0;
  double load_ms = 0.0;
  uint64_t gpu_bytes = 0;

  Impl(const Package& p, const ssdf::GlContext& c) : package(p), context(c) {}
};

SceneRenderer::SceneRenderer(const Package& package, const ssdf::GlContext& context,
                             const std::function<void(uint32_t, uint32_t)>& progress)
    : impl_(std::make_unique<Impl>(package, context)) {
  auto t0 = Clock::now();
  const Manifest& m = package.manifest();
  impl_->meshes.reserve(m.chunks.size());
  for (const ChunkInfo& c : m.chunks) {
    ChunkMesh mesh = package.load_chunk(c.index);
    impl_->meshes.emplace_back(mesh.positions, mesh.indices);
    impl_->gpu_bytes += impl_->meshes.back().gpu_bytes();
    if (progress) progress(c.index + 1, uint32_t(m.chunks.size()));
  }
  for (const ChunkInfo& c : m.chunks)
    impl_->draws.push_back({&impl_->meshes[c.index], c.object_id, m.objects[c.object_id - 1].transform});
  impl_->kernels = std::make_unique<ssdf::DistanceKernels>(context);
  impl_->load_ms = ms_since(t0);
}

SceneRenderer::~SceneRenderer() = default;

RenderResult SceneRenderer::render(const RenderRequest& req) {
  using nlohmann::json;
  Impl& s = *impl_;
  if (req.frames < 1) throw std::invalid_argument("frames must be at least 1");
  if (!(req.params.radius_m > 0.0f) || !std::isfinite(req.params.radius_m))
    throw std::invalid_argument("radius must be a positive number of metres");
  auto t_total = Clock::now();
  const ssdf::ViewParams view = ssdf::make_view(req.camera, req.guard_px);

  RenderResult r;
  r.width = req.camera.width;
  r.height = req.camera.height;
  json frames = json::array();
  json abuffer_json = nullptr;
  double capture_ms = 0.0, kernel_ms = 0.0, read_ms = 0.0, per_pass_ms = 0.0, visible_ms = 0.0, build_ms = 0.0;
  uint64_t accumulated = 0;
  bool exact_capture = true;
  if (req.groundtruth) {
    // Embree over the same decoded chunks, object transforms applied.
    if (!s.truth) {
      auto tb = Clock::now();
      auto scene = std::make_unique<ssdf::GroundTruthScene>();
      const Manifest& m = s.package.manifest();
      for (const ChunkInfo& c : m.chunks) {
        ChunkMesh mesh = s.package.load_chunk(c.index);
        scene->add_mesh(c.object_id, mesh.positions, mesh.indices, m.objects[c.object_id - 1].transform);
      }
      scene->commit();
      s.truth = std::move(scene);
      s.truth_build_ms = ms_since(tb);
    }
    auto tk = Clock::now();
    ssdf::GroundTruthImage g = s.truth->render(view, req.params);
    kernel_ms = ms_since(tk);
    build_ms = s.truth_build_ms;
    r.distance = std::move(g.distance);
    r.nearest_id = std::move(g.nearest_id);
    r.visible_id = std::move(g.visible_id);
    frames.push_back({{"frame", 0}, {"ms", kernel_ms}});
    accumulated = 1;
  } else {
    if (!s.abuffer || s.abuffer_mode != req.abuffer) {
      ssdf::ABufferOptions opt;
      opt.mode = req.abuffer;
      s.abuffer = std::make_unique<ssdf::ABuffer>(s.context, opt);
      s.abuffer_mode = req.abuffer;
    }
    auto t_capture = Clock::now();
    const ssdf::FragmentBuffer& fragments = s.abuffer->capture(view, s.draws);
    capture_ms = ms_since(t_capture);
    const ssdf::ABufferStats& ab = s.abuffer->stats();
    per_pass_ms = ab.ms_per_pass;
    visible_ms = ab.visible_ms;
    exact_capture = ab.dropped_fragments == 0 && ab.overflow_pixels == 0 && ab.misrouted_pixels == 0;
    abuffer_json = {{"mode", ssdf::to_string(ab.mode)},
                    {"passes", ab.passes},
                    {"samples_per_pass", ab.samples_per_pass},
                    {"fragments", ab.fragments},
                    {"max_depth_complexity", ab.max_depth_complexity},
                    {"dropped_fragments", ab.dropped_fragments},
                    {"overflow_pixels", ab.overflow_pixels},
                    {"stencil_exact", ab.stencil_exact},
                    {"misrouted_pixels", ab.misrouted_pixels}};

    auto t_kernel = Clock::now();
    for (int f = 0; f < req.frames; ++f) {
      ssdf::KernelParams p = req.params;
      p.frame = req.params.frame + uint32_t(f);
      auto tf = Clock::now();
      s.kernels->run(fragments, view, p, /*refine=*/f > 0);
      frames.push_back({{"frame", f}, {"ms", ms_since(tf)}, {"kernel_ms", s.kernels->stats().ms}});
    }
    kernel_ms = ms_since(t_kernel);
    build_ms = s.kernels->stats().build_ms;
    accumulated = s.kernels->stats().accumulated_samples;

    auto t_read = Clock::now();
    r.distance = s.kernels->read_distance();
    r.nearest_id = s.kernels->read_nearest_id();
    r.visible_id = ssdf::read_visible_ids(fragments, r.width, r.height, req.guard_px);
    read_ms = ms_since(t_read);
  }
  ssdf::flip_rows(r.distance, r.width, r.height);
  ssdf::flip_rows(r.nearest_id, r.width, r.height);
  ssdf::flip_rows(r.visible_id, r.width, r.height);
  // One colour map for every kernel and the truth (GPU twin in
  // kernel_colormap.comp), plus the legend strip.
  r.color = ssdf::add_legend(ssdf::colorize(r.distance, req.params.radius_m, req.params.threshold_m), r.width,
                             r.height, req.params.radius_m, req.params.threshold_m, r.color_height);

  // Summary over the image (DESIGN §9 stats.json).
  float min_d = std::numeric_limits<float>::infinity();
  int min_x = -1, min_y = -1;
  uint64_t surface = 0, clear = 0, under = 0;
  const float threshold = req.params.threshold_m;
  for (int y = 0; y < r.height; ++y)
    for (int x = 0; x < r.width; ++x) {
      float d = r.distance[size_t(y) * r.width + x];
      if (std::isnan(d)) continue;
      ++surface;
      if (std::isinf(d)) {
        ++clear;
        continue;
      }
      if (threshold > 0.0f && d < threshold) ++under;
      if (d < min_d) {
        min_d = d;
        min_x = x;
        min_y = y;
      }
    }
  json min_json = nullptr;
  if (min_x >= 0) {
    // The pair is (visible object A(x), nearest other object n(x)).
    const uint32_t visible = r.visible_id[size_t(min_y) * r.width + min_x];
    const uint32_t other = r.nearest_id[size_t(min_y) * r.width + min_x];
    auto name = [&](uint32_t id) -> std::string {
      const ObjectInfo* o = s.package.manifest().find_object(id);
      return o ? o->name : std::string();
    };
    min_json = {{"m", min_d}, {"pixel", {min_x, min_y}}, {"objects", {visible, other}},
                {"object_names", {name(visible), name(other)}}};
  }

  const Manifest& m = s.package.manifest();
  json stats = {
      {"renderer", s.context.renderer()},
      {"platform", s.context.platform()},
      {"scene", {{"dir", s.package.dir().string()}, {"objects", m.objects.size()}, {"chunks", m.chunks.size()},
                 {"triangles", m.triangles}}},
      {"camera", json::parse(ssdf::camera_to_json(req.camera))},
      {"kernel", req.groundtruth ? std::string("groundtruth") : std::string(ssdf::to_string(req.params.kernel))},
      {"groundtruth_of", req.groundtruth ? json(ssdf::to_string(req.params.kernel)) : json(nullptr)},
      {"samples", req.params.samples},
      {"radius_m", req.params.radius_m},
      {"frames", req.frames},
      {"guard_px", req.guard_px},
      {"abuffer", abuffer_json},
      {"timings_ms", {{"load_and_upload", s.load_ms},
                      {"visible", visible_ms},
                      {"abuffer", capture_ms},
                      {"abuffer_per_pass", per_pass_ms},
                      {"kernel", kernel_ms},
                      {"build", build_ms},
                      {"readback", read_ms},
                      {"total", ms_since(t_total)}}},
      {"per_frame", frames},
      {"accumulated_samples", accumulated},
      // Every chunk is resident on this path; a capture that dropped or
      // mis-routed fragments is flagged rather than passed off as exact.
      {"complete", true},
      {"exact_capture", exact_capture},
      {"triangles_drawn", m.triangles},
      {"gpu_bytes", s.gpu_bytes},
      {"min_distance", min_json},
      {"threshold_m", threshold},
      {"pixels_under_threshold", under},
      {"pixels_with_surface", surface},
      {"pixels_clear", clear},
  };
  r.stats_json = stats.dump(2);
  return r;
}

}  // namespace vgr
