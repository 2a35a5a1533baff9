// bench_import_cad: `ssdf-data import` throughput and peak memory on CAD
// models of >= 1 M triangles authored here (docs/architecture.md §6):
//   STEP  an AP214 conveyor cell written by OpenCASCADE: roller parts
//         (cylinders) and ball parts (spheres) instanced along conveyor
//         sub-assemblies (tests/data_tools/step_author.hpp);
//   IFC   a hall of N x N pipe segments written by ifcopenshell.api
//         (tests/data_tools/ifc_author.py --grid N) with the project's venv.
// Each import runs as its own ssdf-data process (its peak RSS from wait4;
// the forked STEP reader's and the IFC helper's from ssdf-data's report).
// Prints a Markdown table; asserts nothing (CONTRIBUTING.md).
//   build/bin/bench_import_cad [--out DIR] [--conveyors N] [--grid N] [--keep]
#include "../tests/data_tools/step_author.hpp"

#include <CLI/CLI.hpp>
#include <BRepPrimAPI_MakeSphere.hxx>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>

namespace {

namespace fs = std::filesystem;
using namespace step_author;

// A conveyor cell: `conveyors` sub-assemblies, each with 40 rollers (one of
// 10 roller parts, r 30..120 mm, 800 mm long) and 20 balls (one of 5 sphere
// parts, r 60..140 mm) on it: 15 parts, tessellated once each. With
// `unique`, every instance is a part of its own (r varies by 0.01 mm per
// instance), so every triangle is tessellated: the worst case.
void author_step(const fs::path& path, int conveyors, bool unique) {
  StepAuthor a;
  TDF_Label cell = a.assembly("ConveyorCell");
  std::vector<TDF_Label> rollers, balls;
  for (int k = 0; k < (unique ? 0 : 10); ++k) {
    gp_Trsf lying;  // roller axis along +y
    lying.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), -M_PI / 2);
    TopoDS_Shape cyl = cylinder(0, 0, 30 + 10 * k, 800).Moved(TopLoc_Location(lying));
    rollers.push_back(a.part("Roller R" + std::to_string(30 + 10 * k), cyl));
  }
  for (int k = 0; k < (unique ? 0 : 5); ++k)
    balls.push_back(a.part("Ball R" + std::to_string(60 + 20 * k), BRepPrimAPI_MakeSphere(60 + 20 * k).Shape()));
  if (unique) {
    gp_Trsf lying;
    lying.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), -M_PI / 2);
    for (int c = 0; c < conveyors; ++c) {
      TDF_Label conveyor = a.assembly("Conveyor " + std::to_string(c + 1));
      for (int i = 0; i < 40; ++i) {
        const double r = 30 + 10 * (i % 10) + 0.01 * (c * 60 + i);
        a.instance(conveyor, a.part("Roller " + std::to_string(i), cylinder(0, 0, r, 800).Moved(TopLoc_Location(lying))),
                   translation(300.0 * i, 0, 0));
      }
      for (int i = 0; i < 20; ++i) {
        const double r = 60 + 20 * (i % 5) + 0.01 * (c * 60 + 40 + i);
        a.instance(conveyor, a.part("Ball " + std::to_string(i), BRepPrimAPI_MakeSphere(r).Shape()),
                   translation(600.0 * i + 150, 400, 400));
      }
      a.instance(cell, conveyor, translation(0, 2000.0 * c, 0));
    }
  } else {
    TDF_Label conveyor = a.assembly("Conveyor");
    for (int i = 0; i < 40; ++i) a.instance(conveyor, rollers[i % 10], translation(300.0 * i, 0, 0));
    for (int i = 0; i < 20; ++i) a.instance(conveyor, balls[i % 5], translation(600.0 * i + 150, 400, 400));
    for (int c = 0; c < conveyors; ++c) a.instance(cell, conveyor, translation(0, 2000.0 * c, 0));
  }
  a.write(path);
}

struct Run {
  double seconds = 0;
  std::string out;  // ssdf-data's summary: counts, peak memory of itself and of its reader process
};

Run run_import(const std::string& args) {
  const std::string exe = std::string(SSDF_BIN_DIR) + "/ssdf-data";
  const fs::path log = fs::temp_directory_path() / ("bench_import_cad_" + std::to_string(::getpid()) + ".log");
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid == 0) {
    const std::string cmd = exe + " -q import " + args + " --force > " + log.string();
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  Run r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.out = ss.str();
  fs::remove(log);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "bench_import_cad: import failed: %s\n", r.out.c_str());
    std::exit(1);
  }
  return r;
}

double number_after(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (std::regex_search(text, m, std::regex(pattern))) return std::stod(m[1]);
  return 0;
}

void row(const char* model, const fs::path& file, const Run& r) {
  const double tris = number_after(r.out, R"(, (\d+) triangles \()");
  const double objects = number_after(r.out, R"(imported (\d+) objects)");
  const double faces = number_after(r.out, R"((\d+) source faces/products)");
  const double helper = number_after(r.out, R"(reader process ([0-9.]+) MB)");
  const double self = number_after(r.out, R"(peak memory ([0-9.]+) MB)");
  std::printf("| %s | %.1f | %.0f | %.0f | %.0f | %.1f | %.0f | %.0f | %.0f | %.0f |\n", model,
              double(fs::file_size(file)) / 1e6, objects, tris, faces, r.seconds, tris / r.seconds, faces / r.seconds,
              self, helper);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_import_cad: STEP and IFC import throughput and peak memory at >= 1 M triangles"};
  fs::path out = fs::temp_directory_path() / "bench_import_cad";
  int conveyors = 12, grid = 60;
  bool keep = false;
  std::string python = std::string(SSDF_SOURCE_DIR) + "/.venv/bin/python3";
  app.add_option("--out", out, "Working directory (models and packages)")->capture_default_str();
  app.add_option("--conveyors", conveyors, "STEP: conveyors in the cell (60 part instances each)")->capture_default_str();
  app.add_option("--grid", grid, "IFC: pipe segments per side of the hall")->capture_default_str();
  app.add_option("--python", python, "The venv interpreter with ifcopenshell")->capture_default_str();
  app.add_flag("--keep", keep, "Keep the models and packages");
  CLI11_PARSE(app, argc, argv);
  fs::create_directories(out);

  const fs::path step = out / "cell.step", unique = out / "cell_unique.step", ifc = out / "hall.ifc";
  auto t0 = std::chrono::steady_clock::now();
  author_step(step, conveyors, false);
  author_step(unique, conveyors, true);
  const double step_author_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t0 = std::chrono::steady_clock::now();
  const std::string cmd = python + " " + SSDF_SOURCE_DIR + "/tests/data_tools/ifc_author.py " + ifc.string() +
                          " --grid " + std::to_string(grid);
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench_import_cad: %s failed (scripts/install-deps.sh makes the venv)\n", cmd.c_str());
    return 1;
  }
  const double ifc_author_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const Run s = run_import(step.string() + " --out " + (out / "cell").string());
  const Run u = run_import(unique.string() + " --out " + (out / "cell_unique").string());
  const Run i = run_import(ifc.string() + " --out " + (out / "hall").string());
  std::printf("authoring: STEP %.1f s (%d conveyors), IFC %.1f s (%d x %d pipes); --max-error-mm 0.1 (default)\n\n",
              step_author_s, conveyors, ifc_author_s, grid, grid);
  std::printf("| model | file MB | objects | triangles | faces / products | import s | triangles/s | faces or "
              "products/s | peak RSS ssdf-data MB | peak RSS reader MB |\n|---|---|---|---|---|---|---|---|---|---|\n");
  row("STEP AP214, 15 parts instanced (OCCT, forked reader)", step, s);
  row("STEP AP214, every instance its own part", unique, u);
  row("IFC4 (IfcOpenShell helper)", ifc, i);
  if (!keep) fs::remove_all(out);
  return 0;
}
