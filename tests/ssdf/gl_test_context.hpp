// gl_test_context.hpp — the one GL context of the test_ssdf binary.
//
// Every tests/ssdf/test_*.cpp is linked into one executable; EGL makes the
// most recently created context current, so two contexts in one process
// would leave GL objects of one test file dangling in the other. All GL
// tests use this context instead (an inline function: one static instance
// across translation units).
#pragma once

#include <ssdf/gl_context.hpp>

namespace ssdf_test {

inline ssdf::GlContext& gl_context() {
  static ssdf::GlContext context;
  return context;
}

}  // namespace ssdf_test
