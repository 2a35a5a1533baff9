// bench_data_tools: factory generation, Draco decode/encode throughput,
// package size per triangle, deformable evaluation, peak memory.
//
//   bench_data_tools [TRIANGLES=15000000] [--out DIR] [--keep] [--seed S]
//
// Prints a Markdown table (CONTRIBUTING.md: figures, never assertions). Decode and
// encode run on one core over bytes already in memory, so the disk is not
// measured; generation is measured end to end (it fsyncs every chunk, see
// PackageWriter), with its CPU time reported beside the wall time.
#include <data_tools/factory.hpp>
#include <vgr/format/dynamics.hpp>
#include <vgr/format/package.hpp>

#include <CLI/CLI.hpp>
#include "bench_cli.hpp"

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;  // Linux: kilobytes
}

}  // namespace

int main(int argc, char** argv) {
  uint64_t triangles = 15000000, seed = 1;
  fs::path out = fs::temp_directory_path() / ("ssdf_bench_factory_" + std::to_string(::getpid()));
  bool keep = false;
  CLI::App app{"bench_data_tools — factory generation, Draco decode/encode throughput, package size per triangle, "
               "deformable evaluation, peak memory; prints a Markdown table"};
  app.add_option("triangles", triangles, "Target triangles of the generated factory")->capture_default_str();
  app.add_option("--out", out, "Package directory, removed first and afterwards unless --keep (default: a "
                               "fresh one under the temporary directory)");
  app.add_flag("--keep", keep, "Keep the generated package");
  app.add_option("--seed", seed, "Generator seed")->capture_default_str();
  if (auto rc = bench::parse_args(app, argc, argv)) return *rc;
  std::error_code ec;
  fs::remove_all(out, ec);

  // 1. Generation.
  data_tools::FactoryOptions opt;
  opt.target_triangles = triangles;
  opt.seed = seed;
  auto t0 = Clock::now();
  const double cpu0 = cpu_seconds();
  data_tools::FactoryReport gen = data_tools::generate_factory(out, opt, [&](const std::string& l) {
    static Clock::time_point last{};
    if (Clock::now() - last > std::chrono::seconds(5)) {
      last = Clock::now();
      std::fprintf(stderr, "[%6.1fs] %s\n", since(t0), l.c_str());
    }
  });
  const double gen_wall = since(t0), gen_cpu = cpu_seconds() - cpu0;
  const double gen_rss = peak_rss_mb();

  vgr::Package pkg = vgr::Package::open(out);
  const vgr::Manifest& m = pkg.manifest();
  uint64_t chunk_bytes = 0, dir_bytes = 0;
  for (const vgr::ChunkInfo& c : m.chunks) chunk_bytes += c.bytes;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.is_regular_file()) dir_bytes += e.file_size();

  // 2. Decode every chunk (bytes read into memory first: decode, not I/O).
  std::vector<std::vector<uint8_t>> bytes;
  bytes.reserve(m.chunks.size());
  for (uint32_t i = 0; i < m.chunks.size(); ++i) bytes.push_back(pkg.read_chunk_bytes(i));
  std::vector<uint32_t> sample;  // every k-th chunk for the encode pass (~2 M triangles)
  const uint32_t stride = std::max<uint32_t>(1, uint32_t(m.triangles / 2000000));
  std::vector<vgr::ChunkMesh> kept;
  uint64_t decoded_tris = 0;
  t0 = Clock::now();
  for (uint32_t i = 0; i < bytes.size(); ++i) {
    vgr::ChunkMesh mesh = vgr::decode_chunk(bytes[i], m.chunks[i].file);
    decoded_tris += mesh.triangle_count();
    if (i % stride == 0) {
      sample.push_back(i);
      kept.push_back(std::move(mesh));
    }
  }
  const double dec_s = since(t0);

  // 3. Re-encode the sample with the package's quantisation.
  uint64_t enc_tris = 0, enc_in = 0, enc_out = 0;
  t0 = Clock::now();
  for (size_t k = 0; k < kept.size(); ++k) {
    std::vector<uint8_t> e = vgr::encode_chunk(kept[k], m.chunks[sample[k]].position_bits);
    enc_tris += kept[k].triangle_count();
    enc_in += kept[k].positions.size() * 4 + kept[k].indices.size() * 4;
    enc_out += e.size();
  }
  const double enc_s = since(t0);
  kept.clear();
  bytes.clear();

  // 4. Deformables: one frame of every deformable object.
  uint64_t def_vertices = 0;
  int def_objects = 0;
  double def_s = 0.0;
  for (const vgr::ObjectInfo& o : m.objects) {
    if (o.kind != vgr::ObjectKind::Deformable) continue;
    std::vector<uint8_t> text = vgr::read_file_bytes(out / o.deformable);
    vgr::DeformableModel model(vgr::parse_deformable(std::string(text.begin(), text.end()), o.deformable));
    std::vector<float> pos;
    const int frames = 50;
    auto f0 = Clock::now();
    for (int f = 0; f < frames; ++f) model.evaluate(0.033 * f, pos);
    def_s += since(f0) / frames;
    def_vertices += model.vertex_count();
    ++def_objects;
  }

  int dynamic = 0;
  for (const vgr::ObjectInfo& o : m.objects) dynamic += o.kind == vgr::ObjectKind::Dynamic;
  char host[256] = "?";
  gethostname(host, sizeof host);

  std::printf("## bench_data_tools: factory --triangles %llu --seed %llu (%ld cores online)\n\n",
              (unsigned long long)triangles, (unsigned long long)seed, sysconf(_SC_NPROCESSORS_ONLN));
  std::printf("| measure | value |\n|---|---|\n");
  std::printf("| package | %u objects (%d dynamic, %d deformable), %u chunks, %llu triangles |\n", gen.objects, dynamic,
              def_objects, gen.chunks, (unsigned long long)gen.triangles);
  std::printf("| generation wall time | %.2f s (%.0f triangles/s) |\n", gen_wall, double(gen.triangles) / gen_wall);
  std::printf("| generation CPU time | %.2f s (%.0f triangles/s per core; the rest is fsync) |\n", gen_cpu,
              double(gen.triangles) / gen_cpu);
  std::printf("| peak RSS after generation | %.1f MB |\n", gen_rss);
  std::printf("| Draco decode, 1 core, all chunks | %.3f s: %.2f M triangles/s, %.1f MB/s compressed |\n", dec_s,
              double(decoded_tris) / dec_s / 1e6, double(chunk_bytes) / dec_s / 1e6);
  std::printf("| Draco encode, 1 core, %zu sampled chunks (%.2f M tris) | %.3f s: %.2f M triangles/s, %.1f MB/s raw in, "
              "%.1f MB/s out |\n",
              sample.size(), double(enc_tris) / 1e6, enc_s, double(enc_tris) / enc_s / 1e6, double(enc_in) / enc_s / 1e6,
              double(enc_out) / enc_s / 1e6);
  std::printf("| chunk bytes per triangle | %.3f B (%.2f MB of chunks) |\n", double(chunk_bytes) / double(m.triangles),
              double(chunk_bytes) / 1e6);
  std::printf("| package bytes per triangle (all files) | %.3f B (%.2f MB) |\n", double(dir_bytes) / double(m.triangles),
              double(dir_bytes) / 1e6);
  std::printf("| max quantisation error | %.3f mm |\n", m.max_error_m * 1e3);
  if (def_objects)
    std::printf("| deformable evaluation (StencilTable), per frame | %.3f ms for %d objects, %llu refined vertices |\n",
                def_s * 1e3, def_objects, (unsigned long long)def_vertices);
  std::printf("| peak RSS (whole run) | %.1f MB |\n", peak_rss_mb());

  if (!keep) fs::remove_all(out, ec);
  else std::printf("\npackage kept at %s\n", out.c_str());
  return 0;
}
