// vgr/format/render_options.hpp — the render options of the command-line tools
// (docs/architecture.md §9), bound to CLI11 in one place for every front end
// that renders: ssdf-render (in process) and each ssdf-client subcommand
// (render, flythrough, move, animate, viewer). Names, defaults, help texts and
// checks therefore cannot drift apart.
//
// Ranges: the binder checks what every renderer requires (samples >= 1,
// radius > 0, ...). Upper limits belong to whoever renders: ssdf-render passes
// kInProcessRenderLimits; the client passes none, because the server enforces
// its own (`ssdfd --max-...` flags) and answers InvalidValue naming the limit.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace vgr {

struct RenderOptions {
  std::string camera_path;             // camera JSON (§2); empty: the scene's cameras/default.json
  std::string kernel = "grid";         // random halton exact-image grid directed xray xray-back groundtruth
  int samples = 128;                   // per pixel per frame (random, halton; directed cone directions)
  float radius_m = 1.0f;               // domain radius D, metres
  std::string abuffer = "auto";        // auto | stencil | list | two-pass
  std::string capture;                 // raster | rays | auto (vgr::CaptureBackend); "" = the front end's default
  int frames = 1;                      // refinement frames, min-combined
  std::string out = "out";             // output folder (vgr/format/render_files.hpp)
  int guard_px = 0;                    // guard band, pixels on each side
  float threshold_mm = 0.0f;           // safety threshold, millimetres (0 = none)
  std::vector<uint32_t> query, environment;  // object id sets (empty = all)
  float cone_deg = 0.0f;               // directed: cone half-angle, degrees (0 = along the normal)
  int width = 0, height = 0;           // override the camera's size (0 = keep)
  bool progressive = false;            // accept an incomplete frame instead of waiting
  double deadline_ms = 0.0;            // time budget, ms (0 = none)
  bool no_subpixel = false;            // exact-image / grid: no sub-pixel refinement
};

// Upper limits checked at parse time; 0 = not checked here.
struct RenderOptionLimits {
  int max_samples = 0;
  int max_frames = 0;
  int max_guard_px = 0;
  int max_size = 0;  // width and height, pixels
};

// The in-process renderer's own limits: what one process can hold and finish
// (a frame beyond 8192 px or 4096 samples is a mistake, not a request).
inline constexpr RenderOptionLimits kInProcessRenderLimits{4096, 10000, 1024, 8192};

// What differs between front ends in the help texts.
struct RenderOptionHelp {
  std::string camera_default;  // where the camera comes from without --camera
  std::string abuffer_auto;    // what --abuffer auto means (driver default / the server's choice)
  std::string threshold_also;  // what else --threshold does ("" = nothing)
  std::string capture_default = "raster";  // what no --capture means
};

// Adds --camera (if with_camera), --kernel, --samples, --radius, --abuffer, --capture,
// --frames, --out, --guard-band, --threshold, --query, --environment, --cone,
// --width, --height, --progressive, --deadline-ms and --no-subpixel to APP,
// bound to OPTIONS.
void add_render_options(CLI::App& app, RenderOptions& options, const RenderOptionLimits& limits,
                        bool with_camera, const RenderOptionHelp& help);

}  // namespace vgr
