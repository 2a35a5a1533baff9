// The shader interface declared once (ssdf/shader_interface.hpp,
// docs/architecture.md §3): every program variant ssdf builds — each kernel
// in both pool variants, the octree query, each A-buffer mode with and
// without triangle references, the prefix sums — as the driver linked it,
// against the table by GLSL name (shader_interface_check.hpp); and the
// table's generated GLSL against the table.
#include "../../ssdf/src/program_catalog.hpp"
#include "ssdf/gl_test_context.hpp"
#include "ssdf/shader_interface_check.hpp"

#include <ssdf/abuffer.hpp>
#include <ssdf/kernels.hpp>
#include <ssdf/shader_interface.hpp>

#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <string>
#include <tuple>
#include <vector>

namespace {

using ssdf::ShaderSymbolKind;
using ssdf::detail::ProgramCatalog;

constexpr ssdf::ABufferMode kModes[] = {ssdf::ABufferMode::TwoPass, ssdf::ABufferMode::LinkedList,
                                        ssdf::ABufferMode::StencilRouted};

ssdf::ABufferOptions options_for(ssdf::ABufferMode mode, bool triangle_refs) {
  ssdf::ABufferOptions o;
  o.mode = mode;
  o.triangle_refs = triangle_refs;
  return o;
}

// Every row defined once, with the row's value, and the declared structs.
TEST(ShaderInterface, GeneratedGlslDefinesEveryRowOnce) {
  const std::string glsl = ssdf::shader_interface_glsl();
  for (const ssdf::ShaderSymbol& s : ssdf::kShaderInterface) {
    const std::string key = "#define " + std::string(s.macro) + " ";
    const size_t at = glsl.find(key);
    ASSERT_NE(at, std::string::npos) << s.macro;
    EXPECT_EQ(glsl.find(key, at + 1), std::string::npos) << s.macro << " defined twice";
    const std::string value = glsl.substr(at + key.size(), glsl.find(' ', at + key.size()) - at - key.size());
    EXPECT_EQ(std::stoul(value, nullptr, 0), s.value) << s.macro << " = " << value;
  }
  for (const ssdf::ShaderStruct* st : ssdf::kShaderStructs)
    EXPECT_EQ(glsl.find("struct " + std::string(st->name) + " {") != std::string::npos, st->declare_in_glsl)
        << st->name;
}

TEST(ShaderInterface, KernelProgramsMatchTheTable) {
  ssdf::DistanceKernels kernels(ssdf_test::gl_context());
  const std::vector<const ssdf::gl::Program*> programs = ProgramCatalog::of(kernels);
  // 13 kernels x 2 pool variants, the triangle sub-pixel kernel x 2 (where
  // the driver has 16 compute blocks), the octree query, the prefix sum x 2.
  EXPECT_GE(programs.size(), 29u);
  for (const ssdf::gl::Program* p : programs) ssdf_test::check_program_interface(*p, false);
}

class ShaderInterfaceABuffer : public ::testing::TestWithParam<std::tuple<ssdf::ABufferMode, bool>> {};

TEST_P(ShaderInterfaceABuffer, ProgramsMatchTheTable) {
  const auto [mode, refs] = GetParam();
  ssdf::ABuffer abuffer(ssdf_test::gl_context(), options_for(mode, refs));
  const std::vector<const ssdf::gl::Program*> programs = ProgramCatalog::of(abuffer);
  EXPECT_GE(programs.size(), 5u);  // visible, the mode's passes, the prefix sum x 2
  for (const ssdf::gl::Program* p : programs) ssdf_test::check_program_interface(*p, refs);
}

INSTANTIATE_TEST_SUITE_P(Modes, ShaderInterfaceABuffer,
                         ::testing::Combine(::testing::ValuesIn(kModes), ::testing::Bool()),
                         [](const auto& info) {
                           std::string name = ssdf::to_string(std::get<0>(info.param));
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name + (std::get<1>(info.param) ? "_triangle_refs" : "");
                         });

// No stale rows: every storage block (each of a split buffer's), image and
// texture unit of the table is used by some program ssdf builds.
TEST(ShaderInterface, EveryRowIsUsedBySomeProgram) {
  std::set<std::string> seen;
  ssdf::DistanceKernels kernels(ssdf_test::gl_context());
  for (const ssdf::gl::Program* p : ProgramCatalog::of(kernels)) ssdf_test::check_program_interface(*p, false, &seen);
  for (ssdf::ABufferMode mode : kModes)
    for (bool refs : {false, true}) {
      ssdf::ABuffer abuffer(ssdf_test::gl_context(), options_for(mode, refs));
      for (const ssdf::gl::Program* p : ProgramCatalog::of(abuffer))
        ssdf_test::check_program_interface(*p, refs, &seen);
    }
  // The triangle sub-pixel kernel alone reads the SSBO triangle refs and table.
  const bool tri_kernel = ssdf::triangle_subpixel_supported(ssdf_test::gl_context());
  for (const ssdf::ShaderSymbol& s : ssdf::kShaderInterface) {
    if (s.kind == ShaderSymbolKind::StatusWord || s.kind == ShaderSymbolKind::Constant) continue;
    if (!tri_kernel && (s.value == ssdf::kBindingTriangleRefs0 || s.value == ssdf::kBindingTriangles0) &&
        s.kind == ShaderSymbolKind::StorageBlock && s.glsl_names.starts_with("Triangle"))
      continue;
    for (uint32_t k = 0; k < s.count; ++k)
      EXPECT_TRUE(seen.count(std::string(s.macro) + "+" + std::to_string(k))) << s.macro << " + " << k
                                                                              << ": no program uses it";
  }
}

}  // namespace
