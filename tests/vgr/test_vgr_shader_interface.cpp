// vgr's visibility-pass programs (vgr/shaders/, vgr/src/gl/visibility_pass.hpp)
// against the shader interface table (ssdf/shader_interface.hpp), as the
// driver linked them: the same checks as ssdf's programs
// (tests/ssdf/shader_interface_check.hpp).
#include "../../vgr/src/gl/visibility_pass.hpp"
#include "ssdf/gl_test_context.hpp"
#include "ssdf/shader_interface_check.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace {

TEST(VgrShaderInterface, VisibilityProgramsMatchTheTable) {
  ssdf_test::gl_context();  // current before any GL object
  vgr::glseam::VisibilityPass pass;
  std::set<std::string> seen;
  for (const ssdf::gl::Program* p : pass.programs()) ssdf_test::check_program_interface(*p, false, &seen);
  // The mesh draws pull their vertices from the A-buffer's bindings.
  EXPECT_TRUE(seen.count("SSBO_MESH_POSITIONS+0"));
  EXPECT_TRUE(seen.count("SSBO_MESH_INDICES+0"));
}

}  // namespace
