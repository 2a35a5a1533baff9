// common.glsl — the read side of the fragment buffer, shared by every kernel
// shader. Twins on the C++ side: ssdf/fragment_buffer.hpp (layout) and
// ssdf/camera.hpp (ViewParams::view_position). No #version: gl::Program
// emits it, then the shader interface (ssdf/shader_interface.hpp as
// #defines: the SSBO_*, UNIT_*, IMAGE_* bindings, the constants and struct
// Fragment {depth, id_flags} used here).

const uint kFrontFacingBit = FRONT_FACING_BIT;
const uint kObjectIdMask = OBJECT_ID_MASK;

layout(std430, binding = SSBO_FRAGMENT_OFFSETS) readonly buffer FragmentOffsets { uint frag_offsets[]; };
layout(std430, binding = SSBO_FRAGMENTS0) readonly buffer Fragments0 { Fragment frags0[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 1) readonly buffer Fragments1 { Fragment frags1[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 2) readonly buffer Fragments2 { Fragment frags2[]; };
layout(std430, binding = SSBO_FRAGMENTS0 + 3) readonly buffer Fragments3 { Fragment frags3[]; };

// log2 of records per binding (FragmentBuffer::fragments_per_binding).
uniform uint u_frag_binding_shift;

// Reading the pool. FRAG_TEXTURES (the pool in one binding, kernels.cpp
// picks that variant whenever it can): through texture-buffer views of the
// same buffers, UNIT_POOL_OFFSETS (R32UI) and UNIT_POOL_FRAGMENTS (RG32UI). Why:
// llvmpipe compiles an SSBO load with per-invocation addresses into a loop
// over the SIMD lanes with a branch and a bounds check per lane and
// component (gallivm emit_load_mem), and an if/else over the bindings runs
// every branch's loop; a texel fetch is one vector gather. Measured on the
// 400^2 factory view: halton 128 took 1444 ms through the SSBOs, 528 ms
// through the views, with bit-identical results.
// Otherwise the pool may span several SSBOs (one binding is capped at
// GL_MAX_SHADER_STORAGE_BLOCK_SIZE); each branch names one block, which is
// legal for non-uniform indices, unlike an array of blocks.
#ifdef FRAG_TEXTURES
layout(binding = UNIT_POOL_OFFSETS) uniform usamplerBuffer u_pool_offsets;
layout(binding = UNIT_POOL_FRAGMENTS) uniform usamplerBuffer u_pool_fragments;
#endif
// frag_offset(p) .. frag_offset(p + 1): the fragments of buffer pixel p.
uint frag_offset(uint p) {
#ifdef FRAG_TEXTURES
  return texelFetch(u_pool_offsets, int(p)).r;
#else
  return frag_offsets[p];
#endif
}
Fragment load_fragment(uint i) {
#ifdef FRAG_TEXTURES
  uvec2 t = texelFetch(u_pool_fragments, int(i)).rg;
  return Fragment(uintBitsToFloat(t.x), t.y);
#else
  uint b = i >> u_frag_binding_shift;
  uint k = i & ((1u << u_frag_binding_shift) - 1u);
  if (b == 0u) return frags0[k];
  if (b == 1u) return frags1[k];
  if (b == 2u) return frags2[k];
  return frags3[k];
#endif
}

// View reconstruction (ViewParams::view_position).
uniform ivec2 u_size;          // camera pixels (width, height)
uniform int u_guard;           // guard band in pixels
uniform ivec2 u_buffer_size;   // guarded buffer size
uniform float u_tan_half_fov_y;
uniform float u_aspect;

vec3 view_position(vec2 pixel, float z) {
  vec2 ndc = (pixel + 0.5 - float(u_guard)) / vec2(u_size) * 2.0 - 1.0;
  return vec3(ndc.x * z * u_tan_half_fov_y * u_aspect, ndc.y * z * u_tan_half_fov_y, -z);
}

// Pixel (fractional, buffer coordinates) where view-space point v lands.
vec2 project_to_pixel(vec3 v) {
  float z = -v.z;
  vec2 ndc = vec2(v.x / (z * u_tan_half_fov_y * u_aspect), v.y / (z * u_tan_half_fov_y));
  return (ndc + 1.0) * 0.5 * vec2(u_size) - 0.5 + float(u_guard);
}

// Pixels per metre at linear depth z (projected size of 1 m seen face-on).
float pixels_per_metre(float z) { return 0.5 * float(u_size.y) / (z * u_tan_half_fov_y); }

uint pixel_index(ivec2 p) { return uint(p.y * u_buffer_size.x + p.x); }
