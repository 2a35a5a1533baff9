// vgr::write_render_files' failure contract (render_files.hpp): a write that
// fails part-way leaves no .part file, takes back the files it published and
// no stale stats.json, so the folder never passes for a whole frame.
#include <vgr/format/render_files.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;

TEST(RenderFiles, AFailedWriteLeavesNoPartialFrame) {
  const fs::path dir = fs::temp_directory_path() / ("render_files_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::vector<float> d(16, 1.0f);
  const std::vector<uint32_t> ids(16, 2u);
  const std::vector<uint8_t> png = {1, 2, 3};
  const vgr::RenderFiles files{.width = 4, .height = 4, .distance = d, .nearest_id = ids, .color_png = png,
                               .stats_json = "{\"ok\":true}"};
  vgr::write_render_files(dir, files);
  ASSERT_TRUE(vgr::render_files_complete(dir));
  // The second file cannot be created (its .part name is taken by a folder
  // with something in it): the call fails naming it.
  fs::create_directories(dir / "nearest_id.npy.part" / "x");
  try {
    vgr::write_render_files(dir, files);
    ADD_FAILURE() << "the write should have failed";
  } catch (const vgr::RenderFilesError& e) {
    EXPECT_NE(std::string(e.what()).find("nearest_id.npy.part"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(vgr::render_files_complete(dir));
  EXPECT_FALSE(fs::exists(dir / "stats.json"));    // the older one went first
  EXPECT_FALSE(fs::exists(dir / "distance.npy"));  // published by the failed call: taken back
  EXPECT_FALSE(fs::exists(dir / "distance.npy.part"));
  fs::remove_all(dir / "nearest_id.npy.part");
  vgr::write_render_files(dir, files);  // and a later write succeeds
  EXPECT_TRUE(vgr::render_files_complete(dir));
  fs::remove_all(dir);
}
