// Bounded mutation runs over the CAD entry points (docs/architecture.md §6):
// truncated and mutated STEP and IFC files, authored here, either import or
// throw ImportError naming the file, and leave nothing behind. The
// libFuzzer target tests/fuzz/fuzz_import_cad.cpp explores further
// (scripts/run-fuzz.sh); this loop runs in every CTest run, through the whole
// importer (OCCT, and the Python helper for IFC).
#include "cad_test_support.hpp"

using namespace cad_test;

namespace {

// Applies mutation `kind` to a STEP physical file's text: the header and
// the DATA section are kept recognisable so that most variants reach the
// library's parser rather than our header check.
std::string mutate_p21(const std::string& text, int kind, std::mt19937& rng) {
  const size_t data = text.find("DATA;") + 5;
  const size_t end = text.rfind("ENDSEC;");
  const size_t span = end > data ? end - data : 1;
  auto random_line = [&](size_t& a, size_t& b) {
    a = text.rfind('\n', data + rng() % span);
    b = text.find('\n', a + 1);
  };
  static const char* kTail = "\nENDSEC;\nEND-ISO-10303-21;\n";
  std::string s = text;
  switch (kind % 6) {
    case 0:  // plain truncation (our header check)
      s.resize(rng() % s.size());
      break;
    case 1:  // truncated inside DATA but properly terminated (the library's parser)
      s = s.substr(0, data + rng() % span) + kTail;
      break;
    case 2:  // bytes flipped inside DATA
      for (int k = 0, n = 1 + int(rng() % 6); k < n; ++k) s[data + rng() % span] ^= char(1u << (rng() % 7));
      break;
    case 3: {  // a line deleted: dangling references
      size_t a, b;
      random_line(a, b);
      if (a != std::string::npos && b != std::string::npos) s.erase(a, b - a);
      break;
    }
    case 4: {  // a number replaced by an extreme one
      static const char* kNumbers[] = {"1.E308", "-1.E308", "0.", "1.E-308", "123456789012.", "-0."};
      size_t p = s.find_first_of("0123456789", data + rng() % span);
      if (p < end) {
        size_t q = s.find_first_not_of("0123456789.E-", p);
        if (p > 0 && s[p - 1] != '#') s.replace(p, q - p, kNumbers[rng() % 6]);
      }
      break;
    }
    case 5: {  // a line duplicated: the same entity id twice
      size_t a, b;
      random_line(a, b);
      if (a != std::string::npos && b != std::string::npos) s.insert(b, s.substr(a, b - a));
      break;
    }
  }
  return s;
}

struct Outcome {
  int imported = 0, rejected = 0;
};

void import_variant(const fs::path& file, Outcome& outcome) {
  TempDir out("cad_mutation_out");
  try {
    ImportReport r = import({file}, out / "pkg");
    EXPECT_GT(r.objects, 0u);
    EXPECT_NO_THROW(data_tools::check_package(out / "pkg")) << file;
    ++outcome.imported;
  } catch (const ImportError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(file.filename().string()), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    EXPECT_TRUE(out.entries().empty()) << file << ": left " << out.entries().size() << " entries behind";
    ++outcome.rejected;
  } catch (const std::exception& e) {
    ADD_FAILURE() << file << ": threw a non-ImportError: " << e.what();
  }
}

TEST(ImportCadMutation, StepVariantsImportOrThrowImportError) {
  TempDir dir("step_mutation");
  StepAuthor a;
  TDF_Label cell = a.assembly("Cell");
  a.instance(cell, a.part("Box", box(100, 200, 300)), gp_Trsf());
  TDF_Label sub = a.assembly("Sub");
  a.instance(sub, a.part("Cyl", cylinder(0, 0, 50, 100)), translation(0, 400, 0));
  a.instance(cell, sub, translation(500, 0, 0));
  a.write(dir / "seed.step");
  const std::vector<uint8_t> seed = read_bytes(dir / "seed.step");
  const std::string text(seed.begin(), seed.end());
  std::mt19937 rng(2024);
  Outcome outcome;
  for (int variant = 0; variant < 60; ++variant) {
    const fs::path file = dir / ("variant" + std::to_string(variant) + ".step");
    write_text(file, mutate_p21(text, variant, rng));
    import_variant(file, outcome);
  }
  EXPECT_EQ(outcome.imported + outcome.rejected, 60);
  EXPECT_GT(outcome.rejected, 10);  // the mutations do reach the error paths
}

// Few variants: each starts the Python helper (about half a second).
TEST(ImportCadMutation, IfcVariantsImportOrThrowImportError) {
  TempDir dir("ifc_mutation");
  const std::string python = venv_python();
  ASSERT_TRUE(fs::exists(python)) << python << " missing: run scripts/install-deps.sh";
  const std::string cmd = python + " " + SSDF_SOURCE_DIR + "/tests/data_tools/ifc_author.py " +
                          (dir / "seed.ifc").string() + " </dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::vector<uint8_t> seed = read_bytes(dir / "seed.ifc");
  const std::string text(seed.begin(), seed.end());
  std::mt19937 rng(7);
  Outcome outcome;
  for (int variant = 0; variant < 12; ++variant) {
    const fs::path file = dir / ("variant" + std::to_string(variant) + ".ifc");
    write_text(file, mutate_p21(text, variant, rng));
    import_variant(file, outcome);
  }
  EXPECT_EQ(outcome.imported + outcome.rejected, 12);
  EXPECT_GT(outcome.rejected, 2);
}

}  // namespace
