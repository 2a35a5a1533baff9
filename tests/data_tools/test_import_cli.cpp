// `ssdf-data import` as a program (docs/architecture.md §9): exit codes and
// the one-line error message.
#include "cad_test_support.hpp"

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

using namespace cad_test;

namespace {

// ---- [SECTION] cli ---------------------------------------------------------

struct CliResult {
  int code;
  std::string out, err;
};
CliResult run_cli(const std::string& args) {
  TempDir tmp("cli_io");
  const std::string cmd = std::string(SSDF_BIN_DIR) + "/ssdf-data " + args + " >" + (tmp / "out").string() + " 2>" +
                          (tmp / "err").string() + " </dev/null";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream o(tmp / "out"), e(tmp / "err");
  std::stringstream so, se;
  so << o.rdbuf();
  se << e.rdbuf();
  r.out = so.str();
  r.err = se.str();
  return r;
}

TEST(ImportCli, ExitCodesAndOneLineError) {
  TempDir dir("cli");
  const std::string bad = model("glTF2/IndexOutOfRange/IndexOutOfRange.gltf");
  CliResult r = run_cli("-q import " + bad + " --out " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("ssdf-data: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("IndexOutOfRange.gltf"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(dir.entries().empty());

  // Without -q the progress lines come first; the last line is the reason.
  r = run_cli("import " + bad + " --out " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 1);
  std::string last = r.err.substr(0, r.err.size() - 1);
  last = last.substr(last.rfind('\n') == std::string::npos ? 0 : last.rfind('\n') + 1);
  EXPECT_EQ(last.rfind("ssdf-data: error: ", 0), 0u) << r.err;

  EXPECT_EQ(run_cli("import").code, 2);
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj")).code, 2);  // no --out
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj") + " --out x --no-such-flag").code, 2);
  EXPECT_EQ(run_cli("import " + model("OBJ/box.obj") + " --out x --max-error-mm -3").code, 2);

  r = run_cli("-q import " + model("OBJ/box.obj") + " --out " + (dir / "box").string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("imported 1 objects, 12 triangles"), std::string::npos) << r.out;
  EXPECT_EQ(run_cli("check " + (dir / "box").string()).code, 0);
  // An existing destination is a failed job, not a crash, and untouched.
  r = run_cli("-q import " + model("OBJ/box.obj") + " --out " + (dir / "box").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("already exists"), std::string::npos) << r.err;
}

// STEP through the program: the summary reports memory, `info` the source
// ids and the axis turn; a truncated file is a failed job with one line.
TEST(ImportCli, StepSummaryInfoAndFailure) {
  TempDir dir("cli_step");
  StepAuthor a;
  TDF_Label cell = a.assembly("Cell");
  a.instance(cell, a.part("Box", box(100, 100, 100)), gp_Trsf());
  a.write(dir / "cell.step");
  CliResult r = run_cli("-q import " + (dir / "cell.step").string() + " --out " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("imported 1 objects, 12 triangles"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("peak memory"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("reader process"), std::string::npos) << r.out;
  r = run_cli("info " + (dir / "pkg").string());
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("source: STEP AP214, units millimetre"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("+Z up turned to +Y up"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[STEP solid Cell/Box in Cell]"), std::string::npos) << r.out;
  r = run_cli("info --json " + (dir / "pkg").string());
  EXPECT_EQ(json::parse(r.out)["objects"][0]["source_id"], "Cell/Box") << r.out;

  const std::vector<uint8_t> bytes = read_bytes(dir / "cell.step");
  write_bytes(dir / "cut.step", std::span(bytes).first(bytes.size() / 3));
  r = run_cli("-q import " + (dir / "cut.step").string() + " --out " + (dir / "cut").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("cut.step: truncated"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "cut"));
  EXPECT_EQ(run_cli("import " + (dir / "cell.step").string() + " --out x --step-up-axis w").code, 2);
}

}  // namespace
