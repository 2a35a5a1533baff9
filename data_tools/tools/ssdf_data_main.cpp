// ssdf-data: import models, generate factory scenes, check and describe
// packages (docs/architecture.md §9). Exit codes: 0 success, 2 bad usage, 1 failed job
// with a one-line reason on stderr.
#include <data_tools/check.hpp>
#include <data_tools/factory.hpp>
#include <data_tools/import.hpp>
#include <data_tools/vdb_bake.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Progress on stderr, at most a few lines per second, so stdout stays clean
// for --json.
struct Progress {
  Clock::time_point start = Clock::now();
  Clock::time_point last{};
  bool quiet = false;
  void line(const std::string& msg, bool force = false) {
    if (quiet) return;
    auto now = Clock::now();
    if (!force && now - last < std::chrono::milliseconds(500)) return;
    last = now;
    std::fprintf(stderr, "[%7.1fs] %s\n", seconds_since(start), msg.c_str());
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ssdf-data — scene packages for the SSDF server: import, generate, check, info, bake-vdb"};
  app.require_subcommand(1);
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "No progress lines on stderr");

  // import
  std::vector<std::string> inputs;
  std::string out_dir;
  uint32_t chunk_triangles = 32768;
  double max_error_mm = 0.1;
  bool force = false;
  bool skip_empty = false;
  std::string step_up = "z";
  std::string ifc_python;
  auto* import_cmd = app.add_subcommand(
      "import", "Import glTF/GLB/OBJ/PLY/STL meshes and STEP/IFC CAD models into a package. STEP (AP203/AP214/AP242, "
                "OpenCASCADE) keeps the assembly tree: one object per solid or shell instance; IFC (IfcOpenShell) "
                "gives one object per product with geometry. CAD geometry is tessellated with a chordal deviation of "
                "--max-error-mm, converted from the file's unit to metres and from +Z up to +Y up; objects keep their "
                "source ids (STEP product path, IFC GlobalId; see `info`)");
  import_cmd->add_option("inputs", inputs, "Input files (.gltf .glb .obj .ply .stl .step .stp .ifc)")
      ->required()->check(CLI::ExistingFile);
  import_cmd->add_option("--out", out_dir, "Package directory to create")->required();
  import_cmd->add_option("--chunk-triangles", chunk_triangles, "Target triangles per chunk")
      ->check(CLI::Range(256u, 1u << 20))->capture_default_str();
  import_cmd->add_option("--max-error-mm", max_error_mm, "Bound on Draco quantisation error (mm)")
      ->check(CLI::Range(1e-4, 1e4))->capture_default_str();
  import_cmd->add_flag("--force", force, "Replace an existing package at --out");
  import_cmd->add_flag("--skip-empty", skip_empty,
                       "STEP/IFC: leave out parts and products whose geometry yields no triangles (noted on stderr) "
                       "instead of failing the import");
  import_cmd->add_option("--step-up-axis", step_up,
                         "STEP: the model's up axis (STEP files do not record one; CAD models are +Z up): z turns "
                         "+Z up into +Y up, y keeps the axes")
      ->check(CLI::IsMember({"z", "y"}))->capture_default_str();
  import_cmd->add_option("--ifc-python", ifc_python,
                         "IFC: Python interpreter with ifcopenshell (default: $SSDF_IFC_PYTHON, else the project's "
                         "virtual environment made by scripts/install-deps.sh)");

  // generate-factory
  uint64_t triangles = 200000;
  uint64_t seed = 1;
  auto* gen_cmd = app.add_subcommand("generate-factory", "Generate a deterministic factory scene");
  gen_cmd->add_option("--out", out_dir, "Package directory to create")->required();
  gen_cmd->add_option("--triangles", triangles, "At least this many triangles")
      ->check(CLI::Range(uint64_t(1000), uint64_t(2000000000)))->capture_default_str();
  gen_cmd->add_option("--seed", seed, "Random seed (same seed => identical package)")->capture_default_str();
  gen_cmd->add_option("--chunk-triangles", chunk_triangles, "Target triangles per chunk")
      ->check(CLI::Range(256u, 1u << 20))->capture_default_str();
  gen_cmd->add_option("--max-error-mm", max_error_mm, "Bound on Draco quantisation error (mm)")
      ->check(CLI::Range(1e-4, 1e4))->capture_default_str();
  gen_cmd->add_flag("--force", force, "Replace an existing package at --out");

  // check
  std::string pkg_dir;
  auto* check_cmd = app.add_subcommand("check", "Validate a package: manifest, every chunk decoded and verified");
  check_cmd->add_option("dir", pkg_dir, "Package directory")->required();

  // info
  bool as_json = false;
  auto* info_cmd = app.add_subcommand("info", "Describe a package");
  info_cmd->add_option("dir", pkg_dir, "Package directory")->required();
  info_cmd->add_flag("--json", as_json, "Print the JSON document (docs/architecture.md §9)");

  // bake-vdb
  double voxel_mm = 50.0;
  double band_m = 0.25;
  std::vector<uint32_t> exclude;
  uint64_t max_voxels = data_tools::VdbBakeOptions{}.max_voxels;
  auto* bake_cmd = app.add_subcommand("bake-vdb", "Bake an OpenVDB unsigned distance grid of the static geometry "
                                                  "into the package (distance.vdb)");
  bake_cmd->add_option("dir", pkg_dir, "Package directory")->required();
  bake_cmd->add_option("--voxel-mm", voxel_mm, "Voxel edge (mm)")->check(CLI::Range(0.01, 1e5))->capture_default_str();
  bake_cmd->add_option("--band-m", band_m, "Narrow band (m): distances below it are stored; use >= the query radius D")
      ->check(CLI::Range(1e-4, 1e4))->capture_default_str();
  bake_cmd->add_option("--exclude", exclude, "Object ids to leave out (the moving query object)");
  bake_cmd->add_option("--max-voxels", max_voxels, "Refuse bakes estimated above this many voxels (0 = no limit)")
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);  // prints help, 0
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  Progress progress;
  progress.quiet = quiet;
  data_tools::WriterOptions writer;
  writer.chunk_triangles = chunk_triangles;
  writer.max_error_m = float(max_error_mm * 1e-3);
  writer.overwrite = force;

  try {
    if (*import_cmd) {
      data_tools::ImportOptions opt;
      opt.writer = writer;
      opt.skip_empty = skip_empty;
      opt.step_up = step_up == "y" ? data_tools::StepUpAxis::Y : data_tools::StepUpAxis::Z;
      opt.ifc_python = ifc_python;
      std::vector<std::filesystem::path> paths(inputs.begin(), inputs.end());
      auto t0 = Clock::now();
      data_tools::ImportReport r =
          data_tools::import_files(paths, out_dir, opt, [&](const std::string& m) { progress.line(m); });
      double s = seconds_since(t0);
      if (!quiet)
        for (const std::string& note : r.notes) std::fprintf(stderr, "ssdf-data: note: %s\n", note.c_str());
      // Throughput counts the triangles read (the work done), before the
      // degenerate ones are dropped.
      std::printf("imported %u objects, %llu triangles (%llu degenerate dropped, %llu point/line primitives "
                  "skipped) into %u chunks in %.2f s (%.0f input triangles/s) -> %s\n",
                  r.objects, (unsigned long long)r.triangles_written, (unsigned long long)r.dropped_degenerate,
                  (unsigned long long)r.skipped_primitives, r.chunks, s, s > 0 ? double(r.triangles_in) / s : 0.0,
                  out_dir.c_str());
      // Memory of the import (bounded by the largest part / product, not
      // the model: docs/architecture.md §6), and the CAD work rate.
      std::printf("peak memory %.1f MB", double(r.peak_rss_bytes) / 1e6);
      // The CAD readers run in their own process (STEP: forked OCCT reader;
      // IFC: the IfcOpenShell helper).
      if (r.helper_peak_rss_bytes) std::printf(" (reader process %.1f MB)", double(r.helper_peak_rss_bytes) / 1e6);
      if (r.source_faces) std::printf(", %llu source faces/products (%.0f per second)", (unsigned long long)r.source_faces,
                                      s > 0 ? double(r.source_faces) / s : 0.0);
      std::printf("\n");
    } else if (*gen_cmd) {
      data_tools::FactoryOptions opt;
      opt.target_triangles = triangles;
      opt.seed = seed;
      opt.writer = writer;
      opt.writer.generator = "ssdf-data generate-factory --seed " + std::to_string(seed);
      auto t0 = Clock::now();
      data_tools::FactoryReport r =
          data_tools::generate_factory(out_dir, opt, [&](const std::string& m) { progress.line(m); });
      double s = seconds_since(t0);
      std::printf("generated %u objects, %llu triangles in %u chunks in %.2f s (%.0f triangles/s) -> %s\n", r.objects,
                  (unsigned long long)r.triangles, r.chunks, s, s > 0 ? double(r.triangles) / s : 0.0,
                  out_dir.c_str());
    } else if (*check_cmd) {
      auto t0 = Clock::now();
      data_tools::CheckReport r = data_tools::check_package(pkg_dir, [&](uint32_t done, uint32_t total) {
        progress.line("checked " + std::to_string(done) + "/" + std::to_string(total) + " chunks", done == total);
      });
      std::printf("ok: %llu chunks, %llu triangles, %.2f MB of chunks, %llu extra files, decoded in %.2f s\n",
                  (unsigned long long)r.chunks, (unsigned long long)r.triangles, double(r.bytes) / 1e6,
                  (unsigned long long)r.extra_files, seconds_since(t0));
    } else if (*info_cmd) {
      vgr::Package pkg = vgr::Package::open(pkg_dir);
      const vgr::Manifest& m = pkg.manifest();
      if (as_json) {
        std::cout << data_tools::info_json(m) << "\n";
      } else {
        std::fputs(data_tools::info_text(pkg_dir, m).c_str(), stdout);
      }
    } else if (*bake_cmd) {
      data_tools::VdbBakeOptions opt;
      opt.voxel_m = float(voxel_mm * 1e-3);
      opt.band_m = float(band_m);
      opt.exclude = exclude;
      opt.max_voxels = max_voxels;
      data_tools::VdbBakeReport r =
          data_tools::bake_vdb(pkg_dir, opt, [&](const std::string& m) { progress.line(m); });
      std::printf("baked %u objects (%u excluded, %u non-static skipped), %llu triangles: %llu active voxels of "
                  "%.1f mm, band %.3f m, %.1f MB in memory, %.1f MB on disk -> %s\n"
                  "bake time %.2f s (decode %.2f s, voxelise %.2f s, write %.2f s), peak memory %.1f MB\n",
                  r.objects_baked, r.objects_excluded, r.objects_skipped, (unsigned long long)r.triangles,
                  (unsigned long long)r.active_voxels, voxel_mm, band_m, double(r.grid_bytes) / 1e6,
                  double(r.file_bytes) / 1e6, r.file.c_str(), r.total_s, r.decode_s, r.convert_s, r.write_s,
                  double(r.peak_rss_bytes) / 1e6);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ssdf-data: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
