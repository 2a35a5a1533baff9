// client/outputs.hpp — what a render leaves on disk (docs/architecture.md §9, the same
// files as ssdf-render) and the clearance report.
#pragma once

#include <client/client.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace client {

// Writes DIR/distance.npy (float32 H x W), DIR/nearest_id.npy (uint32),
// DIR/color.png (the server's PNG, legend included) and DIR/stats.json,
// creating DIR. Written by the one render-folder writer (vgr/format/render_files.hpp).
// Files are written to temporaries and renamed, stats.json last, so a
// directory with a stats.json holds a whole frame (flythrough --resume relies
// on it). Throws Error(Io) naming the file.
void write_render_files(const std::filesystem::path& dir, const RenderOutput& output);

// True if DIR holds a whole frame written by write_render_files (all four
// files, stats.json parses).
bool render_files_complete(const std::filesystem::path& dir);

// Clearance report of one view: every unordered pair {A, B} of objects with a
// pixel x whose visible object A(x) and nearest other object n(x) are A and
// B (either way round) and d(x) < threshold, with the pair's minimum
// distance, the witness pixel attaining it and both witness points — the
// fields of the model-wide report (docs/architecture.md §10).
//
// With the per-pixel truth in the output (protocol version 2: visible id,
// depth and witness images; render with protocol::kOutTruth) this is one
// pass over the images: p(x) is the pixel's ray at the visible depth, the
// witness on n(x) is the kernel's. Without it (a version-1 server), A(x) and
// p(x) are recovered with the server's exact point queries by sphere tracing
// the pixel's ray (Hart 1996: stepping by the unsigned distance to the
// nearest surface never passes the first surface): the hit is where the
// distance falls below `hit_epsilon_m`; A(x) is then the nearest object to
// the hit *excluding n(x)* (A(x) != n(x) by definition), which keeps the
// answer right where A and B nearly touch, and the witness on n(x) is the
// closest point of n(x) to the hit. Pixels whose trace does not converge
// (grazing rays at silhouettes) are counted as unresolved.
struct ClearancePair {
  uint32_t a = 0, b = 0;              // the pair's objects, a < b
  std::string name_a, name_b;
  float min_m = 0.0f;                 // metres
  int pixel_x = -1, pixel_y = -1;     // witness pixel, row 0 = top
  protocol::Vec3 world{};             // p(x) at the witness pixel (on the visible object), world metres
  protocol::Vec3 witness_a{}, witness_b{};  // the closest points on a and on b at that pixel
  uint64_t pixels = 0;                // pixels of this pair under the threshold
};

struct ClearanceReport {
  float threshold_m = 0.0f;
  uint64_t pixels_under = 0;          // pixels with d(x) < threshold
  uint64_t pixels_unresolved = 0;     // their trace did not converge (not in any pair)
  std::vector<ClearancePair> pairs;   // ascending min_m
};

struct ClearanceOptions {
  float hit_epsilon_m = 2e-4f;
  int max_steps = 256;
  size_t max_pixels = 1u << 18;       // nearest first; the rest counted as unresolved
};

ClearanceReport clearance_report(Client& client, const protocol::CameraMsg& camera, const RenderOutput& output,
                                 float threshold_m, const protocol::SceneInfo* scene = nullptr,
                                 const ClearanceOptions& options = {});

std::string clearance_json(const ClearanceReport& report);
std::string clearance_csv(const ClearanceReport& report);
// DIR/clearance.json and DIR/clearance.csv.
void write_clearance(const std::filesystem::path& dir, const ClearanceReport& report);

}  // namespace client
