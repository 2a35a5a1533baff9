// stats.json of a render without a GL context (vgr/src/render_stats_json.hpp,
// docs/architecture.md §9): which fields it carries, in which units, and the
// image summary.
#include "../../vgr/src/render_stats_json.hpp"

#include <vgr/format/package.hpp>
#include <vgr/scene_renderer.hpp>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>

namespace {

using nlohmann::json;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

vgr::Manifest two_objects() {
  vgr::Manifest m;
  m.triangles = 1234;
  m.objects.resize(2);
  m.objects[0].id = 1;
  m.objects[0].name = "press";
  m.objects[1].id = 2;
  m.objects[1].name = "robot";
  m.chunks.resize(3);
  return m;
}

// A 3 x 2 result (row 0 = top) whose smallest distance, 0.25 m, is at pixel
// (2, 0), visible object 1, nearest other object 2.
vgr::RenderResult small_result() {
  vgr::RenderResult r;
  r.width = 3;
  r.height = 2;
  r.distance = {kNaN, 0.5f, 0.25f, kInf, 0.25f, 2.0f};
  r.visible_id = {0, 1, 1, 2, 2, 2};
  r.nearest_id = {0, 2, 2, 0, 1, 1};
  vgr::FrameStats& fs = r.vgr;
  fs.complete = false;
  fs.missing_relevant = 2;
  fs.chunks_total = 3;
  fs.chunks_in_frustum = 3;
  fs.chunks_visible = 2;
  fs.chunks_relevant = 2;
  fs.chunks_drawn = 1;
  fs.triangles_total = 1234;
  fs.triangles_drawn = 600;
  fs.cpu_resident_bytes = 1000;
  fs.gpu_resident_bytes = 2000;
  fs.cpu_peak_bytes = 3000;
  fs.gpu_peak_bytes = 4000;
  fs.cpu_budget_bytes = 1u << 20;
  fs.gpu_budget_bytes = 2u << 20;
  fs.wait_ms = 1.5;
  fs.upload_ms = 0.25;
  fs.gpu_hits = 3;
  fs.cpu_hits = 1;
  fs.misses = 4;
  fs.cache_hit_rate = 0.5;
  fs.prefetch_requests = 5;
  fs.prefetch_arrived = 2;
  return r;
}

}  // namespace

TEST(VgrStatsJson, SummaryCountsSurfaceClearUnderAndTheFirstMinimum) {
  const vgr::RenderResult r = small_result();
  const vgr::DistanceSummary s = vgr::summarize_distance(r.distance, r.width, r.height, 1.0f);
  EXPECT_EQ(s.surface, 5u);  // every pixel but the NaN
  EXPECT_EQ(s.clear, 1u);    // +inf: no other object within D
  EXPECT_EQ(s.under, 3u);    // 0.5, 0.25, 0.25 < 1 m
  EXPECT_EQ(s.min_d, 0.25f);
  EXPECT_EQ(s.min_x, 2);     // the first of the two minima in row-major order
  EXPECT_EQ(s.min_y, 0);
  EXPECT_EQ(vgr::summarize_distance(r.distance, r.width, r.height, 0.0f).under, 0u);  // no threshold
  const vgr::DistanceSummary none = vgr::summarize_distance({kNaN, kInf}, 2, 1, 1.0f);
  EXPECT_EQ(none.min_x, -1);
  EXPECT_EQ(none.surface, 1u);
}

TEST(VgrStatsJson, GroundTruthFieldsAndUnits) {
  const vgr::Manifest m = two_objects();
  vgr::RenderRequest req;
  req.groundtruth = true;
  req.params.kernel = ssdf::KernelType::XRay;
  req.params.radius_m = 1.5f;
  req.params.threshold_m = 1.0f;
  req.time = 2.5;
  req.camera.width = 3;
  req.camera.height = 2;
  const vgr::RenderResult r = small_result();
  vgr::RenderStatsInputs in;
  in.renderer = "llvmpipe";
  in.platform = "egl-surfaceless";
  in.scene_dir = "/scenes/factory";
  in.manifest = &m;
  in.frames = {{0, 12.5, std::nullopt}};
  in.accumulated_samples = 1;
  in.plan_ms = 0.5;
  in.kernel_ms = 12.5;
  in.build_ms = 40.0;
  in.truth_build_ms = 40.0;
  in.truth_decode_ms = 7.0;
  in.started = vgr::Clock::now();
  const json j = json::parse(vgr::render_stats_json(req, r, in));

  EXPECT_EQ(j["renderer"], "llvmpipe");
  EXPECT_EQ(j["platform"], "egl-surfaceless");
  EXPECT_EQ(j["scene"]["dir"], "/scenes/factory");
  EXPECT_EQ(j["scene"]["objects"], 2);
  EXPECT_EQ(j["scene"]["chunks"], 3);
  EXPECT_EQ(j["scene"]["triangles"], 1234);
  EXPECT_EQ(j["camera"]["width"], 3);
  EXPECT_EQ(j["kernel"], "groundtruth");
  EXPECT_EQ(j["groundtruth_of"], "xray");
  EXPECT_EQ(j["radius_m"], 1.5);
  EXPECT_EQ(j["threshold_m"], 1.0);
  EXPECT_TRUE(j["abuffer"].is_null());
  EXPECT_TRUE(j["subpixel"].is_null());
  EXPECT_EQ(j["per_frame"], json::parse(R"([{"frame": 0, "ms": 12.5}])"));
  EXPECT_EQ(j["accumulated_samples"], 1);
  // Milliseconds; load_and_upload = waiting for decodes + uploads.
  const json& t = j["timings_ms"];
  EXPECT_EQ(t["load_and_upload"], 1.75);
  EXPECT_EQ(t["plan"], 0.5);
  EXPECT_EQ(t["kernel"], 12.5);
  EXPECT_EQ(t["build"], 40.0);
  EXPECT_GE(t["total"].get<double>(), 0.0);
  for (const char* k : {"visible", "abuffer", "abuffer_per_pass", "readback"}) EXPECT_EQ(t[k], 0.0) << k;
  // The image summary, pixel (x, y) with row 0 at the top, distances in metres.
  EXPECT_EQ(j["min_distance"], json::parse(R"({"m": 0.25, "pixel": [2, 0], "objects": [1, 2],
                                               "object_names": ["press", "robot"]})"));
  EXPECT_EQ(j["pixels_with_surface"], 5);
  EXPECT_EQ(j["pixels_clear"], 1);
  EXPECT_EQ(j["pixels_under_threshold"], 3);
  // Completeness is never hidden.
  EXPECT_EQ(j["complete"], false);
  EXPECT_EQ(j["missing_relevant_chunks"], 2);
  EXPECT_EQ(j["exact_capture"], true);
  EXPECT_EQ(j["triangles_drawn"], 600);
  EXPECT_EQ(j["gpu_bytes"], 2000);

  const json& v = j["vgr"];
  EXPECT_EQ(v["time"], 2.5);
  EXPECT_EQ(v["complete"], false);
  EXPECT_EQ(v["missing_relevant"], 2);
  EXPECT_EQ(v["chunks"], json::parse(R"({"total": 3, "in_frustum": 3, "visible": 2, "relevant": 2, "drawn": 1,
                                         "deformables_drawn": 0})"));
  EXPECT_EQ(v["triangles"], json::parse(R"({"total": 1234, "drawn": 600})"));
  // Bytes.
  EXPECT_EQ(v["resident_bytes"], json::parse(R"({"cpu": 1000, "gpu": 2000, "cpu_peak": 3000, "gpu_peak": 4000,
                                                 "cpu_budget": 1048576, "gpu_budget": 2097152})"));
  EXPECT_EQ(v["cache"], json::parse(R"({"gpu_hits": 3, "cpu_hits": 1, "misses": 4, "hit_rate": 0.5})"));
  EXPECT_EQ(v["prefetch_requests"], 5);
  EXPECT_EQ(v["prefetch"], json::parse(R"({"requests": 5, "cancelled": 0, "arrived": 2, "dropped": 0})"));
  for (const char* k : {"plan", "visibility", "relevance", "wait", "upload", "dynamics", "truth_build", "truth_refit"})
    EXPECT_TRUE(v["timings_ms"].contains(k)) << k;
  EXPECT_EQ(v["timings_ms"]["wait"], 1.5);
  EXPECT_EQ(v["groundtruth"], json::parse(R"({"build_ms": 40.0, "decode_ms": 7.0, "rebuilt": false,
                                              "refit_ms": 0.0, "refitted": false})"));
  for (const char* k : {"culling", "relevance_test", "progressive", "deadline_ms", "budget_exceeded", "deadline_hit",
                        "pending_requests", "cancelled_requests", "cold_rounds", "decode", "iterations", "queries",
                        "objects_moved"})
    EXPECT_TRUE(v.contains(k)) << k;
}

TEST(VgrStatsJson, GlRenderCarriesTheABufferAndSubpixelSections) {
  const vgr::Manifest m = two_objects();
  vgr::RenderRequest req;
  req.params.kernel = ssdf::KernelType::Grid;
  req.frames = 2;
  vgr::RenderResult r = small_result();
  r.distance.assign(6, kNaN);  // nothing visible: no minimum
  ssdf::ABufferStats ab;
  ab.mode = ssdf::ABufferMode::TwoPass;
  ab.passes = 1;
  ab.fragments = 99;
  ssdf::KernelStats ks;
  ks.subpixel = true;
  ks.subpixel_ms = 0.5;
  ks.subpixel_refined = 4;
  vgr::RenderStatsInputs in;
  in.manifest = &m;
  in.abuffer = &ab;
  in.kernel = &ks;
  in.frames = {{0, 3.0, 2.5}, {1, 2.0, 1.5}};
  in.exact_capture = false;
  in.accumulated_samples = 2;
  in.started = vgr::Clock::now();
  const json j = json::parse(vgr::render_stats_json(req, r, in));
  EXPECT_EQ(j["kernel"], "grid");
  EXPECT_TRUE(j["groundtruth_of"].is_null());
  EXPECT_EQ(j["frames"], 2);
  EXPECT_EQ(j["abuffer"]["mode"], ssdf::to_string(ssdf::ABufferMode::TwoPass));
  EXPECT_EQ(j["abuffer"]["passes"], 1);
  EXPECT_EQ(j["abuffer"]["fragments"], 99);
  for (const char* k : {"samples_per_pass", "max_depth_complexity", "dropped_fragments", "overflow_pixels",
                        "stencil_exact", "misrouted_pixels", "triangle_refs", "triangles", "triangle_table_bytes",
                        "triangle_ref_bytes", "ref_bytes_per_fragment", "node_bytes", "triangle_table_ms"})
    EXPECT_TRUE(j["abuffer"].contains(k)) << k;
  EXPECT_EQ(j["subpixel"], json::parse(R"({"enabled": true, "ms": 0.5, "examined_pixels": 0, "refined_pixels": 4,
                                           "over_budget_pixels": 0, "triangles": false, "triangle_tests": 0,
                                           "fallback": null})"));
  EXPECT_TRUE(j["capture"].is_null());  // no CaptureReport given
  in.subpixel_fallback = "the frame draws too many triangles";
  vgr::CaptureReport cap;
  cap.requested = "auto";
  cap.backend = "rays";
  cap.rays = true;
  cap.fragments = 99;
  in.capture = &cap;
  const json k = json::parse(vgr::render_stats_json(req, r, in));
  EXPECT_EQ(k["subpixel"]["fallback"], "the frame draws too many triangles");
  EXPECT_EQ(k["capture"]["backend"], "rays");
  EXPECT_EQ(k["capture"]["rays"]["fragments"], 99);
  EXPECT_TRUE(k["capture"]["auto"].contains("raster_ms"));
  EXPECT_EQ(j["per_frame"], json::parse(R"([{"frame": 0, "ms": 3.0, "kernel_ms": 2.5},
                                            {"frame": 1, "ms": 2.0, "kernel_ms": 1.5}])"));
  EXPECT_EQ(j["exact_capture"], false);
  EXPECT_TRUE(j["min_distance"].is_null());
  EXPECT_EQ(j["pixels_with_surface"], 0);
  EXPECT_FALSE(j["vgr"].contains("groundtruth"));
}
