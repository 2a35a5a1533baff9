#include <vgr/format/render_options.hpp>

#include <CLI/CLI.hpp>


namespace vgr {

namespace {

// [lo, limit] where a limit is given, else only the lower bound (1 or 0): the
// renderer behind the front end checks its own upper limit.
CLI::Validator up_to(int lo, int limit) {
  if (limit > 0) return CLI::Range(lo, limit);
  return lo >= 1 ? CLI::PositiveNumber : CLI::NonNegativeNumber;
}

}  // namespace

void add_render_options(CLI::App& app, RenderOptions& o, const RenderOptionLimits& limits, bool with_camera,
                        const RenderOptionHelp& help) {
  if (with_camera)
    app.add_option("--camera", o.camera_path, "Camera JSON (docs/architecture.md §2); default: " + help.camera_default);
  app.add_option("--kernel", o.kernel,
                 "random | halton | exact-image | grid | directed | xray | xray-back | groundtruth (Embree, "
                 "geometric exact)")
      ->capture_default_str()
      ->check(CLI::IsMember({"random", "halton", "exact-image", "grid", "directed", "xray", "xray-back", "groundtruth"}));
  app.add_option("--samples", o.samples, "Samples per pixel per frame (random, halton; directed cone directions)")
      ->check(up_to(1, limits.max_samples))
      ->capture_default_str();
  app.add_option("--radius", o.radius_m, "Domain radius D in metres: distances >= D are clear")
      ->check(CLI::Range(1e-4f, 1e4f))
      ->capture_default_str();
  app.add_option("--abuffer", o.abuffer, "A-buffer mode: auto (" + help.abuffer_auto + ") | stencil | list | two-pass")
      ->check(CLI::IsMember({"auto", "stencil", "list", "two-pass"}))
      ->capture_default_str();
  app.add_option("--capture", o.capture,
                 "How fragments are captured: raster (the GL A-buffer) | rays (Embree rays through the pixel "
                 "centres: cost follows the pixels, not the triangles) | auto (measures both on the first frame, "
                 "keeps the faster); default: " + help.capture_default)
      ->check(CLI::IsMember({"raster", "rays", "auto"}));
  app.add_option("--frames", o.frames, "Refinement frames (min-combined)")
      ->check(up_to(1, limits.max_frames))
      ->capture_default_str();
  app.add_option("--out", o.out, "Output directory")->capture_default_str();
  app.add_option("--guard-band", o.guard_px, "Extra pixels captured around the view (viewport-edge fix)")
      ->check(up_to(0, limits.max_guard_px))
      ->capture_default_str();
  app.add_option("--threshold", o.threshold_mm,
                 "Safety threshold in mm: pixels below it are painted and counted" +
                     (help.threshold_also.empty() ? std::string() : "; " + help.threshold_also))
      ->check(CLI::Range(0.0f, 1e7f));
  app.add_option("--query", o.query, "Query set: only these visible objects get distances");
  app.add_option("--environment", o.environment, "Environment set: distances only to these objects");
  app.add_option("--cone", o.cone_deg, "directed: cone half-angle in degrees (0 = along the normal)")
      ->check(CLI::Range(0.0f, 89.0f));
  app.add_option("--width", o.width, "Override the camera's width")->check(up_to(1, limits.max_size));
  app.add_option("--height", o.height, "Override the camera's height")->check(up_to(1, limits.max_size));
  app.add_flag("--progressive", o.progressive, "Accept an incomplete frame (flagged in stats.json) instead of waiting");
  app.add_option("--deadline-ms", o.deadline_ms,
                 "Time budget in ms: the render must start within it, and when it runs out the frame is drawn with "
                 "the chunks resident (flagged incomplete); 0 = none")
      ->check(CLI::Range(0.0, 1e9))
      ->capture_default_str();
  app.add_flag("--no-subpixel", o.no_subpixel,
               "exact-image, grid: no sub-pixel refinement (the pure image-space minimum of the A-buffer samples)");
}

}  // namespace vgr
