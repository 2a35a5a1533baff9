// ssdf/shader_interface.hpp — the interface between ssdf's C++ and its GLSL,
// declared once (docs/architecture.md §3): every SSBO binding point, image
// unit, texture unit and status-word index, the constants both sides use,
// and the C++ twins of the shaders' std430 structs. Pure C++, no GL.
//
// Both sides come from here. C++ uses the constants below; the shaders see
// the same values as generated #defines: kShaderInterface (the table at the
// end) is written out by shader_interface_glsl() at build time
// (ssdf/tools/write_shader_interface_glsl.cpp -> shader_interface.glsl,
// embedded as ssdf::shaders::shader_interface_glsl) and put right after the
// #version line of every program, by gl::Program at run time and by the
// build-time validation (cmake/ValidateGlsl.cmake). No shader writes a
// binding number and no bind call a literal one.
//
// One number may mean different things in different passes (SSBO 14 is the
// mesh positions of the geometry passes and the grid kernel's visiting
// order; 8 is the node pool, the two-pass fill's triangle references and the
// triangle table's write side): each meaning is its own row, named for it,
// with the GLSL blocks or uniforms it binds. A GLSL name has one row, so
// tests/ssdf/test_shader_interface.cpp checks every program's active blocks
// and opaque uniforms by name, and the block layouts against the twins.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace ssdf {

// ---------------------------------------------------------------------------
// std430 twins (field names are the GLSL ones: the test matches them)
// ---------------------------------------------------------------------------

// One fragment of the fragment buffer (ssdf/fragment_buffer.hpp).
struct Fragment {
  float depth;        // linear view depth, metres
  uint32_t id_flags;  // object id in bits 0..30, bit 31 = front-facing
};
static_assert(sizeof(Fragment) == 8 && offsetof(Fragment, id_flags) == 4);

// A linked-list node of the A-buffer's node pool (abuffer_common.glsl).
struct Node {
  float depth;
  uint32_t id_flags;
  uint32_t next;  // next node index, kEndOfList = end
};
static_assert(sizeof(Node) == 12 && offsetof(Node, next) == 8);
// The node with ABufferOptions::triangle_refs (ABUF_TRIANGLES programs).
struct NodeWithTriangle {
  float depth;
  uint32_t id_flags;
  uint32_t next;
  uint32_t tri;  // triangle table index
};
static_assert(sizeof(NodeWithTriangle) == 16 && offsetof(NodeWithTriangle, tri) == 12);

// The distance kernels' per-pass counters (kernel_common.glsl).
struct PassCounters {
  uint32_t pass_unfinished;  // invocations that ran out of budget this pass
  uint32_t pass_truncated;   // invocations whose loops hit the driver's cap
};
static_assert(sizeof(PassCounters) == 8);

// The sub-pixel refinement's counters (kernel_subpixel.comp).
struct SubpixelCounters {
  uint32_t sp_examined;
  uint32_t sp_refined;
  uint32_t sp_unmatched;
  uint32_t sp_over_budget;
  uint32_t sp_triangle_tests;
};
static_assert(sizeof(SubpixelCounters) == 20 && offsetof(SubpixelCounters, sp_triangle_tests) == 16);

// The grid kernel (kernel_grid_common.glsl): an entry is a fragment's
// view-space point with its id bits (GLSL vec4), a slot and a bucket summary
// are uvec4, a visiting-order offset is an ivec4.
struct GridEntry {
  float x, y, z;
  uint32_t id_bits;  // uintBitsToFloat(id) in GLSL
};
static_assert(sizeof(GridEntry) == 16);
struct GridSlot {
  uint32_t min_id, max_id, cursor, unused;
};
static_assert(sizeof(GridSlot) == 16);
struct GridMeta {
  uint32_t min_id, max_id, id_mask, unused;
};
static_assert(sizeof(GridMeta) == 16);
struct GridOrderEntry {
  int32_t dx, dy, dz;
  int32_t bound_bits;  // floatBitsToInt(lower bound, metres)
};
static_assert(sizeof(GridOrderEntry) == 16);

// The octree of kernel_grid_tree.comp: one RGBA32UI texture buffer. A node
// is a record of two texels, (lo.xyz, first) and (hi.xyz, meta), in
// [0, 2 N); then a link texel per node in [2 N, 3 N); then the entries
// (GridEntry bits) in leaf order. meta = count | kOctreeMetaLeaf | sole id
// << kOctreeSoleIdShift (ssdf/grid_octree.hpp).
using OctreeTexel = uint32_t[4];
struct OctreeRecord {
  uint32_t lo[3];
  uint32_t first;  // first child (internal) or first entry (leaf)
  uint32_t hi[3];
  uint32_t meta;
};
static_assert(sizeof(OctreeRecord) == 2 * sizeof(OctreeTexel) && offsetof(OctreeRecord, hi) == sizeof(OctreeTexel));
struct OctreeLink {
  uint32_t parent, first, meta, unused;
};
static_assert(sizeof(OctreeLink) == sizeof(OctreeTexel) && sizeof(GridEntry) == sizeof(OctreeTexel));

// The per-frame triangle table: the view-space corners a, b, c.
struct TriangleRecord {
  float a[3], b[3], c[3];
};

// ---------------------------------------------------------------------------
// Constants both sides use
// ---------------------------------------------------------------------------

inline constexpr uint32_t kFrontFacingBit = 0x80000000u;  // Fragment::id_flags
inline constexpr uint32_t kObjectIdMask = 0x7fffffffu;
inline constexpr uint32_t kEndOfList = 0xffffffffu;       // Node::next
inline constexpr uint32_t kGridSlots = 4;                 // id slots per grid bucket (kernel_grid.cpp)
inline constexpr uint32_t kOctreeMetaLeaf = 0x100u;       // octree meta: the node is a leaf
inline constexpr uint32_t kOctreeSoleIdShift = 9;         // octree meta: the node's only object
inline constexpr uint32_t kTriangleFloats = sizeof(TriangleRecord) / sizeof(float);
static_assert(kTriangleFloats == 9);
// A buffer larger than one SSBO binding may hold (the driver's
// GL_MAX_SHADER_STORAGE_BLOCK_SIZE) spans consecutive bindings: the shaders
// declare this many blocks for each such buffer (fragments, triangle
// references, node pool, grid entries, triangle table).
inline constexpr int kSplitBlocks = 4;

// ---------------------------------------------------------------------------
// SSBO binding points
// ---------------------------------------------------------------------------

// The fragment buffer (ssdf/fragment_buffer.hpp), every pass: read by the
// kernels, written by the A-buffer's fill and list copy.
inline constexpr uint32_t kBindingOffsets = 0;
inline constexpr uint32_t kBindingFragments0 = 1;  // .. + kSplitBlocks - 1
// A-buffer capture (abuffer*.cpp).
inline constexpr uint32_t kBindingCounts = 5;        // per-pixel counts (the offsets before the scan)
inline constexpr uint32_t kBindingFillCursor = 6;    // two-pass fill: per-pixel cursor
inline constexpr uint32_t kBindingExactCounts = 6;   // stencil verify: exact (count, hash) per pixel
inline constexpr uint32_t kBindingStatus = 7;        // status words (StatusWord)
inline constexpr uint32_t kBindingPool0 = 8;         // node pool, .. + kSplitBlocks - 1
inline constexpr uint32_t kBindingFillRefs0 = 8;     // two-pass fill writes the triangle refs (no pool there)
inline constexpr uint32_t kBindingCopyRefs0 = 12;    // list copy writes them (8..11 are the pool)
inline constexpr uint32_t kBindingTableOut0 = 8;     // abuffer_triangles.comp writes the triangle table
inline constexpr uint32_t kBindingScanData = 12;     // prefix_sum.comp
inline constexpr uint32_t kBindingScanSums = 13;
inline constexpr uint32_t kBindingMeshPositions = 14;  // vertex pulling (visible.vert, vgr's visibility pass)
inline constexpr uint32_t kBindingMeshIndices = 15;
// Distance kernels (kernel*.cpp).
inline constexpr uint32_t kBindingIdSets = 5;          // query + environment bitsets
inline constexpr uint32_t kBindingPassCounters = 6;    // PassCounters
inline constexpr uint32_t kBindingGridSlots = 7;       // GridSlot per bucket slot
inline constexpr uint32_t kBindingGridOffsets = 8;
inline constexpr uint32_t kBindingGridMeta = 9;        // GridMeta per bucket
inline constexpr uint32_t kBindingGridEntries0 = 10;   // GridEntry, .. + kSplitBlocks - 1
inline constexpr uint32_t kBindingGridOrder = 14;      // GridOrderEntry (kernel_grid.comp)
inline constexpr uint32_t kBindingSubpixelCounters = 7;  // SubpixelCounters
inline constexpr uint32_t kBindingTriangleRefs0 = 8;   // read side of the triangle refs (kernel_subpixel.comp)
inline constexpr uint32_t kBindingTriangles0 = 12;     // read side of the triangle table

// ---------------------------------------------------------------------------
// Image units and texture units
// ---------------------------------------------------------------------------

inline constexpr uint32_t kImageHeads = 0;          // A-buffer list heads (R32UI)
inline constexpr uint32_t kImageDistance = 0;       // kernels: distance (R32F)
inline constexpr uint32_t kImageNearestId = 1;      // nearest id (R32UI)
inline constexpr uint32_t kImageResumeSolid = 2;    // directed: the solid test's resume state (RGBA32UI)
inline constexpr uint32_t kImageResumeState = 3;    // resume state (RGBA32UI)
inline constexpr uint32_t kImageNearestPoint = 4;   // nearest point P(f) (RGBA32F)
inline constexpr uint32_t kImageWitness = 5;        // sub-pixel witness point (RGBA32F)

inline constexpr uint32_t kUnitStencilSamples = 0;  // A-buffer stencil gather: the routed samples
inline constexpr uint32_t kUnitVisibleDepth = 0;    // kernels: visible surface
inline constexpr uint32_t kUnitVisibleId = 1;
inline constexpr uint32_t kUnitVisibleNormal = 2;
inline constexpr uint32_t kUnitDirectionLut = 3;    // directed cone
inline constexpr uint32_t kUnitPoolOffsets = 4;     // texture-buffer views of the fragment pool (FRAG_TEXTURES)
inline constexpr uint32_t kUnitPoolFragments = 5;
inline constexpr uint32_t kUnitOctree = 6;          // kernel_grid_tree.comp
inline constexpr uint32_t kUnitTriangleRefs = 6;    // kernel_subpixel.comp views (FRAG_TEXTURES)
inline constexpr uint32_t kUnitTriangles = 7;

// ---------------------------------------------------------------------------
// A-buffer status words (uint array at kBindingStatus)
// ---------------------------------------------------------------------------

enum StatusWord : uint32_t {
  kStatusNodeCounter = 0,     // list/stencil: nodes allocated (may exceed the pool: overflow)
  kStatusOverflow = 1,        // writes refused for lack of room (must stay 0)
  kStatusMisrouted = 2,       // stencil verify: pixels whose multiset differs from the exact count
  kStatusDropped = 3,         // stencil verify: fragments beyond the 254 / pass cap
  kStatusMaxCount = 4,        // most fragments on one pixel (prefix sum)
  kStatusMisroutedFrags = 5,  // stencil verify: |exact - captured| over misrouted pixels
  kStatusWords = 8            // words in the buffer
};

// ---------------------------------------------------------------------------
// The table
// ---------------------------------------------------------------------------

enum class ShaderSymbolKind : uint8_t { StorageBlock, Image, TextureUnit, StatusWord, Constant };

// A twin field by field, for the offsets the test compares with the
// driver's (and, with declare_in_glsl, the struct declaration the generated
// GLSL carries). Only 4-byte scalars: their std430 layout is the C++ one.
struct ShaderField {
  std::string_view glsl_type, name;
  uint32_t offset;
};
struct ShaderStruct {
  std::string_view name;
  uint32_t size;
  std::span<const ShaderField> fields;
  bool declare_in_glsl;
};

#define SSDF_SHADER_FIELD(T, type, f) \
  ShaderField { type, #f, uint32_t(offsetof(T, f)) }
inline constexpr ShaderField kFragmentFields[] = {SSDF_SHADER_FIELD(Fragment, "float", depth),
                                                  SSDF_SHADER_FIELD(Fragment, "uint", id_flags)};
inline constexpr ShaderField kNodeFields[] = {SSDF_SHADER_FIELD(Node, "float", depth),
                                              SSDF_SHADER_FIELD(Node, "uint", id_flags),
                                              SSDF_SHADER_FIELD(Node, "uint", next)};
inline constexpr ShaderField kNodeWithTriangleFields[] = {
    SSDF_SHADER_FIELD(NodeWithTriangle, "float", depth), SSDF_SHADER_FIELD(NodeWithTriangle, "uint", id_flags),
    SSDF_SHADER_FIELD(NodeWithTriangle, "uint", next), SSDF_SHADER_FIELD(NodeWithTriangle, "uint", tri)};
inline constexpr ShaderField kPassCountersFields[] = {SSDF_SHADER_FIELD(PassCounters, "uint", pass_unfinished),
                                                      SSDF_SHADER_FIELD(PassCounters, "uint", pass_truncated)};
inline constexpr ShaderField kSubpixelCountersFields[] = {
    SSDF_SHADER_FIELD(SubpixelCounters, "uint", sp_examined), SSDF_SHADER_FIELD(SubpixelCounters, "uint", sp_refined),
    SSDF_SHADER_FIELD(SubpixelCounters, "uint", sp_unmatched),
    SSDF_SHADER_FIELD(SubpixelCounters, "uint", sp_over_budget),
    SSDF_SHADER_FIELD(SubpixelCounters, "uint", sp_triangle_tests)};
#undef SSDF_SHADER_FIELD

inline constexpr ShaderStruct kFragmentStruct{"Fragment", sizeof(Fragment), kFragmentFields, true};
inline constexpr ShaderStruct kNodeStruct{"Node", sizeof(Node), kNodeFields, true};
inline constexpr ShaderStruct kNodeWithTriangleStruct{"NodeWithTriangle", sizeof(NodeWithTriangle),
                                                      kNodeWithTriangleFields, true};
// Block members in GLSL (no struct type there): offsets checked, not declared.
inline constexpr ShaderStruct kPassCountersStruct{"PassCounters", sizeof(PassCounters), kPassCountersFields, false};
inline constexpr ShaderStruct kSubpixelCountersStruct{"SubpixelCounters", sizeof(SubpixelCounters),
                                                      kSubpixelCountersFields, false};
inline constexpr const ShaderStruct* kShaderStructs[] = {&kFragmentStruct, &kNodeStruct, &kNodeWithTriangleStruct,
                                                         &kPassCountersStruct, &kSubpixelCountersStruct};

struct ShaderSymbol {
  std::string_view macro;  // the generated GLSL #define
  ShaderSymbolKind kind;
  uint32_t value;          // binding point, unit, word index or the constant
  // The GLSL blocks (storage blocks) or uniforms (images, textures) bound
  // there, space-separated; with count > 1 block base names: <name>0 ..
  // <name>{count-1} bind value .. value + count - 1.
  std::string_view glsl_names;
  std::string_view meaning;  // ASCII: it goes into the generated GLSL
  uint32_t count = 1;
  // Storage blocks: std430 bytes per element of the block's unsized array
  // (the C++ element's sizeof), or of the whole block when it has none.
  uint32_t bytes = 0;
  const ShaderStruct* twin = nullptr;            // the layout the block's members must have
  const ShaderStruct* twin_triangles = nullptr;  // the same in ABUF_TRIANGLES programs (node pool)
};

// Row builders: the table below reads as one line per meaning.
namespace shader_interface_detail {
using Kind = ShaderSymbolKind;
inline constexpr uint32_t kU32 = sizeof(uint32_t);
constexpr ShaderSymbol ssbo(std::string_view macro, uint32_t binding, std::string_view blocks, uint32_t bytes,
                            std::string_view meaning, uint32_t count = 1, const ShaderStruct* twin = nullptr,
                            const ShaderStruct* twin_triangles = nullptr) {
  return {macro, Kind::StorageBlock, binding, blocks, meaning, count, bytes, twin, twin_triangles};
}
constexpr ShaderSymbol opaque(Kind kind, std::string_view macro, uint32_t unit, std::string_view uniform,
                              std::string_view meaning) {
  return {macro, kind, unit, uniform, meaning};
}
constexpr ShaderSymbol image(std::string_view m, uint32_t u, std::string_view n, std::string_view what) {
  return opaque(Kind::Image, m, u, n, what);
}
constexpr ShaderSymbol texture(std::string_view m, uint32_t u, std::string_view n, std::string_view what) {
  return opaque(Kind::TextureUnit, m, u, n, what);
}
constexpr ShaderSymbol word(std::string_view macro, uint32_t index, std::string_view meaning) {
  return {macro, Kind::StatusWord, index, "", meaning};
}
constexpr ShaderSymbol constant(std::string_view macro, uint32_t value, std::string_view meaning) {
  return {macro, Kind::Constant, value, "", meaning};
}

// clang-format off
inline constexpr ShaderSymbol kTable[] = {
    // Storage blocks. The fragment buffer:
    ssbo("SSBO_FRAGMENT_OFFSETS", kBindingOffsets, "FragmentOffsets FillOffsets Offsets", kU32,
                 "fragment buffer: W*H+1 offsets"),
    ssbo("SSBO_FRAGMENTS0", kBindingFragments0, "Fragments OutFragments", sizeof(Fragment),
                 "fragment buffer: the fragments", kSplitBlocks, &kFragmentStruct),
    // A-buffer capture:
    ssbo("SSBO_COUNTS", kBindingCounts, "Counts", kU32, "capture: per-pixel counts"),
    ssbo("SSBO_FILL_CURSOR", kBindingFillCursor, "Cursor", kU32, "two-pass fill: per-pixel cursor"),
    ssbo("SSBO_EXACT_COUNTS", kBindingExactCounts, "Exact", kU32,
                 "stencil verify: exact (count, hash) per pixel"),
    ssbo("SSBO_ABUF_STATUS", kBindingStatus, "AbufStatus", kU32, "A-buffer status words (ST_*)"),
    ssbo("SSBO_NODE_POOL0", kBindingPool0, "Pool", sizeof(Node), "linked-list node pool", kSplitBlocks,
                 &kNodeStruct, &kNodeWithTriangleStruct),
    ssbo("SSBO_FILL_REFS0", kBindingFillRefs0, "FillRefs", kU32,
                 "two-pass fill: triangle refs written", kSplitBlocks),
    ssbo("SSBO_COPY_REFS0", kBindingCopyRefs0, "CopyRefs", kU32, "list copy: triangle refs written",
                 kSplitBlocks),
    ssbo("SSBO_TRIANGLE_TABLE_OUT0", kBindingTableOut0, "OutTriangles", sizeof(float),
                 "triangle table written (TRIANGLE_FLOATS per triangle)", kSplitBlocks),
    ssbo("SSBO_SCAN_DATA", kBindingScanData, "ScanData", kU32, "prefix sum: data"),
    ssbo("SSBO_SCAN_SUMS", kBindingScanSums, "ScanSums", kU32, "prefix sum: block totals"),
    ssbo("SSBO_MESH_POSITIONS", kBindingMeshPositions, "MeshPositions", sizeof(float),
                 "vertex pulling: xyz per vertex"),
    ssbo("SSBO_MESH_INDICES", kBindingMeshIndices, "MeshIndices", kU32,
                 "vertex pulling: 3 indices per triangle"),
    // Distance kernels:
    ssbo("SSBO_ID_SETS", kBindingIdSets, "IdSets", kU32, "kernels: query and environment bitsets"),
    ssbo("SSBO_PASS_COUNTERS", kBindingPassCounters, "PassCounters", sizeof(PassCounters),
                 "kernels: per-pass counters", 1, &kPassCountersStruct),
    ssbo("SSBO_GRID_SLOTS", kBindingGridSlots, "GridSlots", sizeof(GridSlot),
                 "grid: (min id, max id, cursor, -) per slot"),
    ssbo("SSBO_GRID_OFFSETS", kBindingGridOffsets, "GridOffsets", kU32,
                 "grid: slot counts, then offsets"),
    ssbo("SSBO_GRID_META", kBindingGridMeta, "GridMeta", sizeof(GridMeta),
                 "grid: (min id, max id, id mask, -) per bucket"),
    ssbo("SSBO_GRID_ENTRIES0", kBindingGridEntries0, "GridEntries", sizeof(GridEntry),
                 "grid and octree: (P.xyz, id bits) per fragment", kSplitBlocks),
    ssbo("SSBO_GRID_ORDER", kBindingGridOrder, "GridOrder", sizeof(GridOrderEntry),
                 "grid: cell offsets by lower bound"),
    ssbo("SSBO_SUBPIXEL_COUNTERS", kBindingSubpixelCounters, "SubpixelCounters", sizeof(SubpixelCounters),
                 "sub-pixel refinement counters", 1, &kSubpixelCountersStruct),
    ssbo("SSBO_TRIANGLE_REFS0", kBindingTriangleRefs0, "TriangleRefs", kU32,
                 "sub-pixel: triangle ref per fragment", kSplitBlocks),
    ssbo("SSBO_TRIANGLES0", kBindingTriangles0, "Triangles", sizeof(float), "sub-pixel: the triangle table",
                 kSplitBlocks),
    // Images:
    image("IMAGE_HEADS", kImageHeads, "u_heads", "A-buffer list heads"),
    image("IMAGE_DISTANCE", kImageDistance, "u_out_distance", "kernels: distance"),
    image("IMAGE_NEAREST_ID", kImageNearestId, "u_out_nearest", "kernels: nearest id"),
    image("IMAGE_RESUME_STATE", kImageResumeState, "u_state", "kernels: resume state"),
    image("IMAGE_RESUME_SOLID", kImageResumeSolid, "u_solid_state", "directed: solid test resume state"),
    image("IMAGE_NEAREST_POINT", kImageNearestPoint, "u_out_point", "kernels: nearest point"),
    image("IMAGE_WITNESS", kImageWitness, "u_out_witness", "sub-pixel: witness point"),
    // Texture units:
    texture("UNIT_STENCIL_SAMPLES", kUnitStencilSamples, "u_samples", "stencil gather: routed samples"),
    texture("UNIT_VISIBLE_DEPTH", kUnitVisibleDepth, "u_vis_depth", "kernels: visible depth"),
    texture("UNIT_VISIBLE_ID", kUnitVisibleId, "u_vis_id", "kernels: visible id"),
    texture("UNIT_VISIBLE_NORMAL", kUnitVisibleNormal, "u_vis_normal", "kernels: visible normal"),
    texture("UNIT_DIRECTION_LUT", kUnitDirectionLut, "u_dir_lut", "directed cone: direction LUT"),
    texture("UNIT_POOL_OFFSETS", kUnitPoolOffsets, "u_pool_offsets", "FRAG_TEXTURES: offsets view"),
    texture("UNIT_POOL_FRAGMENTS", kUnitPoolFragments, "u_pool_fragments", "FRAG_TEXTURES: fragments view"),
    texture("UNIT_OCTREE", kUnitOctree, "u_tree", "grid: the octree texels"),
    texture("UNIT_TRIANGLE_REFS", kUnitTriangleRefs, "u_tri_refs_view", "sub-pixel: triangle refs view"),
    texture("UNIT_TRIANGLES", kUnitTriangles, "u_tris_view", "sub-pixel: triangle table view"),
    // Status words:
    word("ST_NODE_COUNTER", kStatusNodeCounter, "nodes allocated"),
    word("ST_OVERFLOW", kStatusOverflow, "writes refused for lack of room"),
    word("ST_MISROUTED", kStatusMisrouted, "stencil verify: misrouted pixels"),
    word("ST_DROPPED", kStatusDropped, "stencil verify: fragments past the cap"),
    word("ST_MAX_COUNT", kStatusMaxCount, "most fragments on one pixel"),
    word("ST_MISROUTED_FRAGS", kStatusMisroutedFrags, "stencil verify: misrouted fragments"),
    // Constants:
    constant("FRONT_FACING_BIT", kFrontFacingBit, "id_flags: front-facing"),
    constant("OBJECT_ID_MASK", kObjectIdMask, "id_flags: the object id"),
    constant("END_OF_LIST", kEndOfList, "Node.next: end of the list"),
    constant("GRID_SLOTS", kGridSlots, "grid: id slots per bucket"),
    constant("OCTREE_META_LEAF", kOctreeMetaLeaf, "octree meta: leaf bit"),
    constant("OCTREE_SOLE_ID_SHIFT", kOctreeSoleIdShift, "octree meta: shift of the sole id"),
    constant("TRIANGLE_FLOATS", kTriangleFloats, "floats per triangle table entry"),
};
// clang-format on
}  // namespace shader_interface_detail

inline constexpr std::span<const ShaderSymbol> kShaderInterface = shader_interface_detail::kTable;

// The table as GLSL: one #define per row, then the declare_in_glsl structs
// (shader_interface_glsl.cpp; the build writes it to shader_interface.glsl).
std::string shader_interface_glsl();

// ---------------------------------------------------------------------------
// Checks of the table itself, at compile time
// ---------------------------------------------------------------------------

namespace shader_interface_detail {

constexpr bool names_overlap(std::string_view a, std::string_view b) {
  for (size_t i = 0; i < a.size();) {
    size_t j = a.find(' ', i);
    if (j == std::string_view::npos) j = a.size();
    std::string_view word = a.substr(i, j - i);
    for (size_t k = 0; k < b.size();) {
      size_t l = b.find(' ', k);
      if (l == std::string_view::npos) l = b.size();
      if (!word.empty() && b.substr(k, l - k) == word) return true;
      k = l + 1;
    }
    i = j + 1;
  }
  return false;
}

constexpr bool ascii(std::string_view s) {
  for (char c : s)
    if (static_cast<unsigned char>(c) >= 0x80 || c == '\n') return false;
  return true;
}

// Every macro once, every GLSL name in one row, text fit for a GLSL comment.
constexpr bool table_is_consistent() {
  const size_t n = kShaderInterface.size();
  for (size_t i = 0; i < n; ++i) {
    const ShaderSymbol& a = kShaderInterface[i];
    if (a.macro.empty() || !ascii(a.meaning) || !ascii(a.glsl_names) || a.count < 1) return false;
    if (a.kind == ShaderSymbolKind::StorageBlock && (a.bytes == 0 || a.glsl_names.empty())) return false;
    if (a.twin && a.twin->size != a.bytes) return false;
    for (size_t j = i + 1; j < n; ++j) {
      const ShaderSymbol& b = kShaderInterface[j];
      if (a.macro == b.macro) return false;
      if (a.kind == b.kind && names_overlap(a.glsl_names, b.glsl_names)) return false;
    }
  }
  return true;
}
// GCC cannot constant-evaluate the comparison of a global's address with
// null under -fsanitize=address (the twin pointers); the regular build, which
// every configuration of CI also makes, checks the table.
#if !defined(__SANITIZE_ADDRESS__)
static_assert(table_is_consistent(), "kShaderInterface: a macro or GLSL name twice, or a row without its sizes");
#endif

// A twin's fields cover it without gaps, 4-byte scalars in order: its std430
// layout is then the C++ layout.
constexpr bool dense(const ShaderStruct& s) {
  uint32_t at = 0;
  for (const ShaderField& f : s.fields) {
    if (f.offset != at || !(f.glsl_type == "float" || f.glsl_type == "uint" || f.glsl_type == "int")) return false;
    at += 4;
  }
  return at == s.size;
}
static_assert(dense(kFragmentStruct) && dense(kNodeStruct) && dense(kNodeWithTriangleStruct) &&
                  dense(kPassCountersStruct) && dense(kSubpixelCountersStruct),
              "a std430 twin's field list does not match its struct");

}  // namespace shader_interface_detail

}  // namespace ssdf
