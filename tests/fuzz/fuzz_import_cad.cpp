// libFuzzer entry point for the CAD importers of `ssdf-data import`
// (docs/architecture.md §6): the STEP path (our ISO 10303-21 header check,
// OpenCASCADE's STEPCAF reader, the assembly walk, BRepMesh, placement) and
// the IFC helper's record stream as this process reads it
// (parse_cad_stream; the helper itself is Python and is exercised by the
// CTest mutation loop, test_import_cad_mutation.cpp).
//
// The first input byte picks the entry: even = STEP (the rest is the file,
// written to a temporary .step), odd = IFC stream (the rest is the stream).
// Anything but ImportError aborts; what reaches the sink is checked against
// the writer's contract. OpenCASCADE itself is not instrumented (Debian's
// build): coverage guides the fuzzer through our code, and mutations reach
// OCCT's parser unguided. Seeds: fuzz_import_cad_seeds (STEP files written
// by OCCT, a stream recorded from the helper when the venv exists).
//   ./fuzz_import_cad -max_len=65536 corpus/
// With g++, -DSSDF_FUZZ_STANDALONE adds a main() that replays files.
#include "../../data_tools/src/import_internal.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace {

using namespace data_tools::import_detail;

const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("ssdf_fuzz_import_cad_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

void check_mesh(const ParsedMesh& m) {
  if (m.positions.size() % 3 || m.indices.size() % 3) std::abort();
  for (float f : m.positions)
    if (!std::isfinite(f)) std::abort();
  for (uint32_t i : m.indices)
    if (i >= m.vertex_count()) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const data_tools::ImportOptions options = [] {
    data_tools::ImportOptions o;
    o.writer.max_error_m = 1e-3f;  // coarse: the fuzzer's time goes to parsing, not to fine meshes
    return o;
  }();
  uint32_t objects = 0;
  ImportSink sink;
  sink.options = &options;
  sink.declare_object = [&](const std::string&, const vgr::ObjectSource&) { return ++objects; };
  sink.add_mesh = [&](uint32_t handle, ParsedMesh& m) {
    if (handle == 0 || handle > objects) std::abort();
    check_mesh(m);
  };
  sink.add_object = [&](const std::string&, ParsedMesh& m) { check_mesh(m); };
  sink.set_source_model = [](const std::string&, const std::string&, vgr::UpAxisConversion, float t) {
    if (!(t >= 0)) std::abort();
  };
  try {
    if (data[0] % 2 == 0) {
      const std::filesystem::path path = scratch_dir() / "input.step";
      {
        std::ofstream out(path, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data + 1), std::streamsize(size - 1));
      }
      parse_file(path, Format::Step, sink);
    } else {
      size_t pos = 1;
      parse_cad_stream("stream", [&](uint8_t* buf, size_t n) {
        n = std::min(n, size - pos);
        std::memcpy(buf, data + pos, n);
        pos += n;
        return n;
      }, sink);
    }
  } catch (const data_tools::ImportError&) {
    // the expected outcome for bad bytes
  }
  return 0;
}

#ifdef SSDF_FUZZ_STANDALONE
int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::ifstream in(argv[i], std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
    LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
    std::printf("%s: ok\n", argv[i]);
  }
  return 0;
}
#endif
