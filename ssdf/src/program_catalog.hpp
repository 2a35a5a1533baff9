// program_catalog.hpp — every GL program variant ssdf builds, for the
// shader-interface test (tests/ssdf/test_shader_interface.cpp), which checks
// each one's active storage blocks and opaque uniforms against
// ssdf/shader_interface.hpp. The lists come from the objects that own the
// programs (no second list of sources and defines); the variants the
// runtime compiles on first need (a kernel's SSBO pool variant, the
// triangle sub-pixel kernel) are compiled here.
#pragma once

#include <ssdf/abuffer.hpp>
#include <ssdf/kernels.hpp>

#include <vector>

namespace ssdf::detail {

class ProgramCatalog {
 public:
  // Every kernel program of `kernels` in both pool variants, the octree
  // query and the grid's prefix sum (kernel_programs.cpp). Valid while
  // `kernels` lives.
  static std::vector<const gl::Program*> of(DistanceKernels& kernels);
  // The capture programs of `abuffer`'s mode with its triangle option: the
  // visible pass, the mode's passes, the triangle table, the prefix sum
  // (abuffer.cpp). Valid while `abuffer` lives.
  static std::vector<const gl::Program*> of(ABuffer& abuffer);
};

}  // namespace ssdf::detail
