// Import mutation loop (docs/architecture.md §6): byte-flipped variants of
// small valid files of every format either import or throw ImportError.
#include "import_test_support.hpp"

using namespace import_test;

namespace {

// ---- [SECTION] mutation ----------------------------------------------------

// Byte-level mutations of small valid files of every format; each variant
// must import or throw ImportError (never crash, never another exception),
// and what a parser hands over must satisfy the writer's contract.
TEST(ImportMutation, VariantsImportOrThrowImportError) {
  using namespace data_tools::import_detail;
  TempDir dir("mutate");
  struct Seed {
    std::string name;
    std::vector<uint8_t> bytes;
  };
  std::vector<Seed> seeds;
  auto text = [](const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); };
  seeds.push_back({"s.obj", text("o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n"
                                 "g b\nf -1 -2 -3\nl 1 2\n")});
  seeds.push_back({"a.ply", read_bytes(model("PLY/cube.ply"))});
  seeds.push_back({"b.ply", read_bytes(model("PLY/cube_binary.ply"))});
  seeds.push_back({"a.stl", read_bytes(model("STL/triangle_with_two_solids.stl"))});
  {
    std::string stl(84, '\0');
    stl[80] = 12;
    for (int t = 0; t < 12; ++t) {
      stl += std::string(12, '\0');
      for (int k = 0; k < 3; ++k) stl.append(reinterpret_cast<const char*>(&kCubePos[3 * kCubeIdx[3 * t + k]]), 12);
      stl += std::string(2, '\0');
    }
    seeds.push_back({"b.stl", text(stl)});
  }
  seeds.push_back({"h.glb", hierarchy_glb()});
  seeds.push_back({"d.glb", draco_glb()});

  std::mt19937 rng(12345);
  int imported = 0, rejected = 0, through_writer = 0;
  for (const Seed& seed : seeds) {
    for (int variant = 0; variant < 60; ++variant) {
      std::vector<uint8_t> b = seed.bytes;
      switch (variant % 5) {
        case 0:  // flip a few bits
          for (int k = 0, n = 1 + int(rng() % 4); k < n; ++k) b[rng() % b.size()] ^= uint8_t(1u << (rng() % 8));
          break;
        case 1:  // truncate
          b.resize(rng() % b.size());
          break;
        case 2: {  // a 32-bit word set to an extreme
          if (b.size() >= 4) {
            const uint32_t vals[] = {0u, 0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u, uint32_t(b.size() * 3)};
            const uint32_t v = vals[rng() % 5];
            std::memcpy(&b[rng() % (b.size() - 3)], &v, 4);
          }
          break;
        }
        case 3: {  // replace a digit by another character
          std::vector<size_t> digits;
          for (size_t i = 0; i < b.size(); ++i)
            if (b[i] >= '0' && b[i] <= '9') digits.push_back(i);
          const char subst[] = "09-.e+ 5\n";
          if (!digits.empty()) b[digits[rng() % digits.size()]] = uint8_t(subst[rng() % (sizeof subst - 1)]);
          break;
        }
        default: {  // duplicate or delete a slice
          const size_t at = rng() % b.size(), n = 1 + rng() % 16;
          if (rng() % 2) {
            std::vector<uint8_t> slice(b.begin() + at, b.begin() + std::min(b.size(), at + n));
            b.insert(b.begin() + at, slice.begin(), slice.end());
          } else {
            b.erase(b.begin() + at, b.begin() + std::min(b.size(), at + n));
          }
        }
      }
      const fs::path p = dir / seed.name;
      write_bytes(p, b);
      const std::string label = seed.name + " variant " + std::to_string(variant);
      ImportSink sink;
      sink.add_object = [&](const std::string&, ParsedMesh& m) {
        ASSERT_EQ(m.positions.size() % 3, 0u) << label;
        ASSERT_EQ(m.indices.size() % 3, 0u) << label;
        for (float f : m.positions) ASSERT_TRUE(std::isfinite(f)) << label;
        for (uint32_t i : m.indices) ASSERT_LT(i, m.vertex_count()) << label;
      };
      try {
        parse_file(p, format_from_extension(p), sink);
        ++imported;
      } catch (const ImportError& e) {
        ++rejected;
        EXPECT_NE(std::string(e.what()).find(seed.name), std::string::npos) << label << ": " << e.what();
      } catch (const std::exception& e) {
        ADD_FAILURE() << label << ": " << typeid(e).name() << ": " << e.what();
      }
      // Every 6th variant all the way through the writer.
      if (variant % 6 == 0) {
        TempDir out("mutate_out");
        ++through_writer;
        try {
          import({p}, out / "pkg");
          EXPECT_NO_THROW(data_tools::check_package(out / "pkg")) << label;
        } catch (const ImportError&) {
          EXPECT_TRUE(out.entries().empty()) << label;
        } catch (const std::exception& e) {
          ADD_FAILURE() << label << " (writer): " << e.what();
        }
      }
    }
  }
  std::printf("[ mutation ] %d variants parsed, %d rejected with ImportError, %d through the writer\n", imported,
              rejected, through_writer);
  EXPECT_GT(rejected, 50);
  EXPECT_GT(imported, 20);
}

}  // namespace
