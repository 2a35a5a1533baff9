// ssdf/fragment_buffer.hpp — what every A-buffer mode produces and every
// kernel reads (docs/architecture.md §3-4): one contiguous layout, whatever the capture mode.
//
// For a buffer of W x H pixels (the guarded size, ViewParams::buffer_*):
//  * offsets: SSBO of W*H + 1 uint32; the fragments of pixel p = j*W + i
//    (GL row order, j = 0 bottom) are fragments[offsets[p] .. offsets[p+1]).
//  * fragments: Fragment records, unsorted (no kernel needs order), spread
//    over up to kMaxFragmentBindings SSBOs of at most
//    GL_MAX_SHADER_STORAGE_BLOCK_SIZE bytes each (llvmpipe: 128 MiB), each
//    holding `fragments_per_binding` records (the last one fewer). GLSL twin:
//    load_fragment() in shaders/common.glsl.
//  * visible surface (the nearest fragment per pixel, from a depth-tested
//    pass with the same vertex transform): depth R32F (linear view depth,
//    +inf where no surface), id R32UI (0 = no surface), normal RGBA32F
//    (view-space unit face normal facing the camera, w unused).
//  * optional (ABufferOptions::triangle_refs): the true triangle of every
//    fragment. triangle_refs: one uint32 per fragment, split exactly like the
//    fragments (binding b holds the refs of fragments binding b, same
//    fragments_per_binding), = index into `triangles`, the per-frame table of
//    every drawn triangle: 9 floats (corners a, b, c in view space, model and
//    view transforms applied, the A-buffer's own draw order), split over up
//    to kMaxFragmentBindings SSBOs of triangles_per_binding records. Without
//    the option both are empty (triangle_ref_bindings == 0). GLSL twins:
//    load_triangle_ref() / load_triangle() in shaders/kernel_subpixel.comp.
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/shader_interface.hpp>

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace ssdf {

// The record (ssdf::Fragment), its id_flags bits (kFrontFacingBit,
// kObjectIdMask), the binding points (kBindingOffsets, kBindingFragments0,
// kBindingTriangleRefs0, kBindingTriangles0) and kTriangleFloats are the
// shaders' too: ssdf/shader_interface.hpp.
inline constexpr int kMaxFragmentBindings = kSplitBlocks;
inline constexpr uint32_t kTriangleRefBytes = sizeof(uint32_t);  // extra bytes per fragment with triangle refs

struct FragmentBuffer {
  int width = 0, height = 0;              // guarded buffer size
  gl::Buffer offsets;                     // W*H+1 uint32
  gl::Buffer fragments[kMaxFragmentBindings];
  int fragment_bindings = 0;              // how many of fragments[] are used
  uint32_t fragments_per_binding = 0;     // records per SSBO (power of two)
  uint64_t fragment_count = 0;
  uint32_t max_depth_complexity = 0;      // most fragments on one pixel
  gl::Texture visible_depth;              // R32F
  gl::Texture visible_id;                 // R32UI
  gl::Texture visible_normal;             // RGBA32F
  // Optional triangle references (see above); empty unless captured with them.
  gl::Buffer triangle_refs[kMaxFragmentBindings];  // uint32 per fragment, same split as fragments
  int triangle_ref_bindings = 0;                   // 0 = no references captured
  gl::Buffer triangles[kMaxFragmentBindings];      // kTriangleFloats floats per triangle
  int triangle_bindings = 0;
  uint32_t triangles_per_binding = 0;              // records per SSBO (power of two)
  uint64_t triangle_count = 0;                     // drawn triangles this frame (table entries)
  bool has_triangle_refs() const { return triangle_ref_bindings > 0 && triangle_bindings > 0; }

  // Binds offsets + fragment SSBOs at their binding points (unused fragment
  // bindings get the first buffer so every declared block is backed).
  void bind() const;
};

// CPU copy, for tests and for building a buffer from known fragments.
struct FragmentBufferData {
  int width = 0, height = 0;
  std::vector<uint32_t> offsets;          // W*H+1
  std::vector<Fragment> fragments;
  std::vector<float> visible_depth;       // W*H, +inf = none
  std::vector<uint32_t> visible_id;       // W*H, 0 = none
  std::vector<glm::vec4> visible_normal;  // W*H
  // Optional true triangles (both empty, or: one ref per fragment, indexing
  // `triangles`, kTriangleFloats view-space floats per entry). The ray-cast
  // capture (vgr) fills them with the triangles its rays hit.
  std::vector<uint32_t> triangle_refs;
  std::vector<float> triangles;
};

// Uploads a CPU description (tests build analytic buffers this way).
// max_binding_bytes: split point between SSBOs (0 = the driver's limit).
FragmentBuffer upload_fragment_buffer(const FragmentBufferData& data, long long max_binding_bytes = 0);
FragmentBufferData download_fragment_buffer(const FragmentBuffer& buffer);

// Read-backs of the optional triangle references (abuffer_triangles.cpp):
// one uint32 per fragment (fragment order), and kTriangleFloats floats per
// table entry. Empty vectors if the buffer has no references.
std::vector<uint32_t> download_triangle_refs(const FragmentBuffer& buffer);
std::vector<float> download_triangles(const FragmentBuffer& buffer);

// Visible object id per camera pixel (guard band cropped), GL row order
// (row 0 = bottom), width*height values; 0 = no surface. (readback.cpp)
std::vector<uint32_t> read_visible_ids(const FragmentBuffer& buffer, int width, int height, int guard_px);
// Linear view depth of the visible surface per camera pixel, the same layout;
// +inf = no surface.
std::vector<float> read_visible_depths(const FragmentBuffer& buffer, int width, int height, int guard_px);

// Fills the visible-surface fields of `data` from its fragments (nearest
// fragment per pixel; normal left as (0,0,1,0) — tests set it themselves).
void derive_visible_surface(FragmentBufferData& data);

}  // namespace ssdf
