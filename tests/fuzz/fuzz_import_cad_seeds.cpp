// Writes STEP seeds for fuzz_import_cad: small assemblies written by
// OpenCASCADE (AP214 and AP242, millimetres and metres), each prefixed with
// the entry byte 0 (STEP). The IFC stream seeds come from the helper itself
// (scripts/run-fuzz.sh records them when the virtual environment exists).
// Usage: fuzz_import_cad_seeds DIR
#include "../data_tools/step_author.hpp"

#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_import_cad_seeds DIR\n");
    return 2;
  }
  using namespace step_author;
  const fs::path dir = argv[1];
  fs::create_directories(dir);
  struct Variant { const char* name; const char* unit; int schema; };
  int n = 0;
  for (Variant v : {Variant{"ap214_mm", "MM", 4}, Variant{"ap242_m", "M", 5}, Variant{"ap203_mm", "MM", 3}}) {
    StepAuthor a;
    TDF_Label cell = a.assembly("Cell");
    a.instance(cell, a.part("Box", box(10, 20, 30)), gp_Trsf());
    TDF_Label sub = a.assembly("Sub");
    a.instance(sub, a.part("Cyl", cylinder(0, 0, 5, 10)), translation(0, 40, 0));
    a.instance(cell, sub, translation(50, 0, 0));
    a.instance(cell, sub, translation(0, 0, 50));
    const fs::path step = dir / (std::string(v.name) + ".step");
    a.write(step, v.unit, v.schema);
    std::ifstream in(step, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    in.close();
    fs::remove(step);
    std::ofstream(dir / ("seed_step_" + std::to_string(n++)), std::ios::binary) << '\0' << bytes;
  }
  std::printf("fuzz_import_cad_seeds: %d STEP seeds in %s\n", n, dir.c_str());
  return 0;
}
