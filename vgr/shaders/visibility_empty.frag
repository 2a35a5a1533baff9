// visibility_empty.frag — no colour output: the visibility pass writes
// depth and stencil only and counts samples (vgr/src/gl/visibility_pass.hpp).
void main() {}
