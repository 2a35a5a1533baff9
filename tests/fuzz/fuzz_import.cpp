// libFuzzer entry point for the importers of `ssdf-data import`.
//
// The first input byte picks the format (.glb .gltf .obj .ply .stl), the rest
// is the file. It is written to a temporary file (the parsers read files:
// glTF resolves buffers relative to it) and parsed; the parsed meshes are
// checked against the writer's contract. Anything but ImportError aborts.
// No package is written: the writer's own inputs are exactly what the check
// below verifies, and Draco encoding would cost most of the time.
//
// Built by scripts/run-fuzz.sh (clang, -DSSDF_FUZZ=ON: the importers in
// data_tools::import and the package code in vgr::format carry the fuzzer's
// instrumentation); run by hand:
//   ./fuzz_import -max_len=65536 corpus/
// Seed corpus: a format byte (0..4) followed by small files from
// /usr/share/assimp/models. With g++, -DSSDF_FUZZ_STANDALONE adds a main()
// that replays files given on the command line (crash reproduction).
#include "../../data_tools/src/import_internal.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace {

using namespace data_tools::import_detail;

const char* const kExtensions[] = {".glb", ".gltf", ".obj", ".ply", ".stl"};

const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("ssdf_fuzz_import_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::filesystem::path path = scratch_dir() / (std::string("input") + kExtensions[data[0] % 5]);
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), std::streamsize(size - 1));
  }
  ImportSink sink;
  sink.add_object = [](const std::string&, ParsedMesh& m) {
    if (m.positions.size() % 3 || m.indices.size() % 3) std::abort();
    for (float f : m.positions)
      if (!std::isfinite(f)) std::abort();
    for (uint32_t i : m.indices)
      if (i >= m.vertex_count()) std::abort();
  };
  try {
    parse_file(path, format_from_extension(path), sink);
  } catch (const data_tools::ImportError&) {
    // the expected outcome for bad bytes
  }
  // Any other exception escapes and libFuzzer reports it.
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
