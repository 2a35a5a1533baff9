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

// The record stream itself (parse_cad_stream), as the IFC helper and the
// forked STEP reader write it: fields of the wrong type, counts past the
// payload, indices out of range, no end record — each an ImportError.
TEST(ImportCadMutation, StreamDefectsAreImportErrors) {
  using namespace data_tools::import_detail;
  auto record = [](std::string& out, const json& header, const std::vector<float>& v = {},
                   const std::vector<uint32_t>& t = {}) {
    const std::string text = header.dump();
    const uint32_t n = uint32_t(text.size());
    out.append(reinterpret_cast<const char*>(&n), 4);
    out += text;
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * 4);
    out.append(reinterpret_cast<const char*>(t.data()), t.size() * 4);
  };
  const std::vector<float> tri = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  auto run = [&](const std::string& bytes) {
    ImportOptions options;
    ImportSink sink;
    sink.options = &options;
    uint32_t n = 0;
    sink.declare_object = [&](const std::string&, const vgr::ObjectSource&) { return ++n; };
    sink.add_mesh = [](uint32_t, ParsedMesh&) {};
    sink.set_source_model = [](const std::string&, const std::string&, vgr::UpAxisConversion, float) {};
    size_t pos = 0;
    return parse_cad_stream("s.ifc", [&](uint8_t* buf, size_t k) {
      k = std::min(k, bytes.size() - pos);
      std::memcpy(buf, bytes.data() + pos, k);
      pos += k;
      return k;
    }, sink);
  };
  std::string head;
  record(head, {{"type", "header"}, {"schema", "IFC4"}, {"products", 1}});
  record(head, {{"type", "declare"}, {"step_id", 7}, {"guid", "g"}, {"name", "W"}, {"class", "IfcWall"}});
  std::string good = head;
  record(good, {{"type", "product"}, {"step_id", 7}, {"verts", 3}, {"tris", 1}}, tri, {0, 1, 2});
  record(good, {{"type", "end"}});
  EXPECT_EQ(run(good), 1u);

  auto expect_defect = [&](const std::string& bytes, const std::string& what) {
    try {
      run(bytes);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const ImportError& e) {
      EXPECT_NE(std::string(e.what()).find("s.ifc"), std::string::npos) << e.what();
    }
  };
  std::string s = head;
  record(s, {{"type", "product"}, {"step_id", "7"}, {"verts", "3"}, {"tris", 1}}, tri, {0, 1, 2});
  expect_defect(s, "string-typed ids and counts");
  s = head;
  record(s, {{"type", "product"}, {"step_id", 7}, {"verts", 3}, {"tris", 1}}, tri, {0, 1, 3});
  record(s, {{"type", "end"}});
  expect_defect(s, "an index out of range");
  s = head;
  record(s, {{"type", "product"}, {"step_id", 7}, {"verts", 300}, {"tris", 1}}, tri, {0, 1, 2});
  expect_defect(s, "a count past the payload");
  expect_defect(good.substr(0, good.size() - 10), "no end record");
  s = head;
  record(s, {{"type", "end"}});
  expect_defect(s, "a declared product without geometry");
  s = head;
  record(s, {{"type", "error"}, {"message", "boom"}});
  expect_defect(s, "the reader's error");
  expect_defect(std::string("\xff\xff\xff\x7f"), "a huge header length");
}

}  // namespace
