// Writes the seed corpus of fuzz_frame: one valid frame of every message
// type (the encoders' own output), each prefixed with the feed-chunk byte
// fuzz_frame reads first (0 = 1-byte feeds, 63 = 64-byte feeds), so that
// libFuzzer starts from frames that pass the header checks and the
// verifier instead of spending its budget rediscovering the magic.
// Usage: fuzz_frame_seeds DIR
#include <protocol/messages.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>

using namespace protocol;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_frame_seeds DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  RenderRequest render;
  render.query_set = {1, 2};
  render.environment_set = {3};
  render.camera.width = render.camera.height = 8;
  RenderResult result;
  result.width = 2;
  result.height = 2;
  result.color_height = 2;
  result.outputs = kOutAll;
  result.distance = {0.5f, 1.0f, INFINITY, NAN};
  result.nearest_id = {1, 2, 0, 0};
  result.color_png = {0x89, 'P', 'N', 'G'};
  result.stats_json = "{\"complete\":true}";
  SceneInfo info;
  info.objects.push_back(ObjectEntry{1, "car_body", "dynamic", 12, {0, 0, 0}, {1, 1, 1}});
  SetObjectTransform reset;
  reset.object_id = 1;
  reset.reset = true;
  Stats stats;
  stats.json = "{}";
  stats.budgets = {{"gpu", 1 << 20, 4096, "--gpu-budget-mb"}};  // reaches the appended MemoryBudget vector
  stats.memory_limit_source = "physical memory";
  const std::vector<std::vector<uint8_t>> frames = {
      encode(1, Hello{1, 1, "token", "seed"}),
      encode(2, Welcome{}),
      encode(3, ProtocolError{ErrorCode::InvalidValue, "bad"}),
      encode(4, SceneInfoRequest{}),
      encode(5, info),
      encode(6, render),
      encode(7, result),
      encode(8, SetObjectTransform{1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 2, 3, 1}}),
      encode(9, reset),
      encode(10, SetAnimationTime{2.5}),
      encode(11, Ack{}),
      encode(12, PointQuery{{{0, 0, 0}, {1, 2, 3}}, 2.0f, 1, {2}}),
      encode(13, PointQueryResult{{0.5f}, {1}, {{0, 0, 0}}}),
      encode(14, Cancel{6}),
      encode(15, CancelResult{6, true}),
      encode(16, StatsRequest{}),
      encode(17, stats),
      encode(18, ClearanceRequest{0.05f, 0.001f, {1}, {2, 3}, true, 1000}),
      encode(19, ClearanceProgress{3, 10, 4, 1, 12.5}),
      encode(20, ClearanceResult{0.05f, 0.0f, {{1, 2, 0.01f, {0, 0, 0}, {0.01f, 0, 0}, ClearanceKind::Clearance}},
                                 true, false, 1e-4f, "{}"}),
  };
  int n = 0;
  for (const auto& f : frames)
    for (uint8_t chunk : {uint8_t(63), uint8_t(6)}) {
      std::ofstream out(dir / ("seed_" + std::to_string(n++)), std::ios::binary);
      out.put(char(chunk));
      out.write(reinterpret_cast<const char*>(f.data()), std::streamsize(f.size()));
    }
  std::printf("fuzz_frame_seeds: %d seeds in %s\n", n, dir.c_str());
  return 0;
}
