// kernels.cpp — ssdf::DistanceKernels (docs/architecture.md §2, §4; paper §3.2).
//
// [SECTION] names and parameters
// [SECTION] programs and GL state
// [SECTION] grid build (count -> prefix sum -> scatter + summarise)
// [SECTION] sub-pixel refinement
// [SECTION] run
// [SECTION] read-backs
//
// Every kernel is a compute shader over the camera pixels (guard band
// cropped: output (x, y) reads buffer pixel (x + guard, y + guard)); the
// sources are ssdf/shaders/kernel_*.comp on top of common.glsl and
// kernel_common.glsl. Render thread only.
#include <ssdf/kernels.hpp>

#include "ssdf_embedded.hpp"

#include <algorithm>
#include <bit>
#include <unordered_set>
#include <chrono>
#include <array>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace ssdf {

// The triangle variant of kernel_subpixel.comp binds 16 storage blocks.
constexpr GLint kTriangleSubpixelBlocks = 16;

bool triangle_subpixel_supported(const GlContext&) {
  GLint blocks = 0;
  glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &blocks);
  return blocks >= kTriangleSubpixelBlocks;
}

// ---------------------------------------------------------------------------
// [SECTION] names and parameters
// ---------------------------------------------------------------------------

const char* to_string(KernelType kernel) {
  switch (kernel) {
    case KernelType::Random: return "random";
    case KernelType::Halton: return "halton";
    case KernelType::ExactImage: return "exact-image";
    case KernelType::Grid: return "grid";
    case KernelType::Directed: return "directed";
    case KernelType::XRay: return "xray";
    case KernelType::XRayBack: return "xray-back";
  }
  return "unknown";
}

KernelType kernel_from_string(const std::string& name) {
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed, KernelType::XRay, KernelType::XRayBack})
    if (name == to_string(k)) return k;
  throw std::invalid_argument("kernel: unknown name '" + name +
                              "' (expected random, halton, exact-image, grid, directed, xray or xray-back)");
}

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

void delete_sampler(GLuint id) { glDeleteSamplers(1, &id); }
using Sampler = gl::Handle<delete_sampler>;

// CPU twin of pcg_hash() in kernel_common.glsl (for the grid's id mask).
uint32_t pcg_hash(uint32_t v) {
  uint32_t state = v * 747796405u + 2891336453u;
  uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}
uint32_t id_bit(uint32_t id) { return 1u << (pcg_hash(id) & 31u); }

uint32_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return uint32_t(std::min<uint64_t>(p, 1u << 31));
}

// Id sets as bitsets (bit id of word id/32). Large ids would make the bitset
// large: refuse beyond 2^27 (16 MiB) with a message rather than allocate.
constexpr uint32_t kMaxSetId = 1u << 27;
std::vector<uint32_t> bitset_words(const std::vector<uint32_t>& ids, const char* what) {
  if (ids.empty()) return {};
  uint32_t max_id = 0;
  for (uint32_t id : ids) {
    if (id == 0 || id > kMaxSetId)
      throw std::invalid_argument(std::string(what) + ": object id " + std::to_string(id) + " out of range 1.." +
                                  std::to_string(kMaxSetId));
    max_id = std::max(max_id, id);
  }
  std::vector<uint32_t> words(max_id / 32 + 1, 0u);
  for (uint32_t id : ids) words[id / 32] |= 1u << (id % 32);
  return words;
}

gl::Texture make_image(GLenum format, int w, int h) {
  gl::Texture t = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(t.id(), 1, format, w, h);
  glTextureParameteri(t.id(), GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(t.id(), GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  return t;
}

// Default grid cell edge as a fraction of D. Measured (bench_kernels
// --cell-sweep, 100^2 dense scene, llvmpipe): D 1492 ms, D/2 660, D/4 456,
// D/8 1307 — larger cells read more fragments, smaller ones visit more cells.
constexpr float kDefaultCellFraction = 0.25f;
// Id slots per bucket (kSlots in kernel_grid_common.glsl). Measured by a
// CPU replay of the kernel on the 400^2 factory buffer (0.5 M fragments,
// D/4 cells): with 2^19 buckets 4 slots read 2552 entries per pixel, 16
// read 2383 — the bucket count matters, the slots barely, and 4 slots take
// a quarter of the memory and clearing.
constexpr uint32_t kGridSlots = 4;

// The grid's visiting order: every cell offset (dx, dy, dz) around p's cell
// whose lower bound — the least distance from any point of p's cell to any
// point of the offset cell, cell * |max(|d| - 1, 0)| — is within D, sorted
// by that bound (kernel_grid.comp walks it and stops at the first bound
// beyond its best distance). Compared with the Chebyshev shells of the cube
// it replaces, a pixel with nothing within D visits ~half the cells (667 of
// 1331 at D/4) and no integer division decodes the cell.
std::vector<int32_t> grid_order_table(float radius, float cell) {
  const int kmax = int(std::ceil(radius / cell)) + 1;
  const double limit = double(radius) / cell * 1.001 + 0.01;  // generous: visiting more never changes the result
  struct Offset {
    int d[3];
    double lb;
  };
  std::vector<Offset> v;
  for (int z = -kmax; z <= kmax; ++z)
    for (int y = -kmax; y <= kmax; ++y)
      for (int x = -kmax; x <= kmax; ++x) {
        double g[3] = {double(std::max(std::abs(x) - 1, 0)), double(std::max(std::abs(y) - 1, 0)),
                       double(std::max(std::abs(z) - 1, 0))};
        double lb = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        if (lb <= limit) v.push_back({{x, y, z}, lb});
      }
  std::stable_sort(v.begin(), v.end(), [](const Offset& a, const Offset& b) { return a.lb < b.lb; });
  std::vector<int32_t> out;
  out.reserve(v.size() * 4);
  for (const Offset& o : v) {
    // Rounded down so the bound stays a bound (the shader also subtracts a slack).
    float lb = std::nextafter(float(o.lb * cell), 0.0f);
    out.insert(out.end(), {o.d[0], o.d[1], o.d[2], std::bit_cast<int32_t>(std::max(lb, 0.0f))});
  }
  return out;
}

// Sub-pixel refinement tolerances (kernel_subpixel.comp): depth continuity
// |z_n - z_q| <= 4 fp per pixel step (sheets up to atan 4 = 76 deg from
// face-on), and 0.5 fp for the deviation from the plane through the
// opposite neighbour (a step or kink larger than that is not bridged).
constexpr float kSubpixelSlope = 4.0f;
constexpr float kSubpixelKink = 0.5f;

// ---- the grid's octree (kernel_grid_tree.comp), built on the CPU ----------
// The builder's node (pack_tree turns the nodes into the query's texels).
struct TreeNode {
  float lo[4];      // box min, w = parent index (uint bits)
  float hi[4];      // box max, w = first child / first entry (uint bits)
  uint32_t info[4]; // count | kTreeLeaf, min id, max id, -
};
constexpr uint32_t kTreeLeaf = 0x80000000u;
// Points per leaf: what one query step reads (16 texels = 16 entries or 8
// child records of 2 texels), so a leaf is one step.
constexpr uint32_t kTreeLeafSize = 16;
// The query's meta word (kernel_grid_tree.comp): count | leaf | sole id << 9.
constexpr uint32_t kTreeMetaLeaf = 0x100u;
constexpr uint32_t kTreeSoleIdLimit = 1u << 23;
// The build's key (build_octree): a Morton code of 16 bits per axis (cells
// of 1/65536 of the scene's extent; points that share one are split by
// count), so the radix sort takes four 12-bit passes.
constexpr int kTreeMortonBits = 16;

uint64_t spread_bits3(uint32_t v) {  // 21 bits -> every third bit of 63
  uint64_t x = v & 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffull;
  x = (x | x << 16) & 0x1f0000ff0000ffull;
  x = (x | x << 8) & 0x100f00f00f00f00full;
  x = (x | x << 4) & 0x10c30c30c30c30c3ull;
  x = (x | x << 2) & 0x1249249249249249ull;
  return x;
}

// LSD radix sort by the low `key_bits` of the key (12-bit digits; a digit
// all keys share is skipped). Stable, so equal keys keep their fragment
// order: the build is deterministic. Measured on the 400^2 factory view
// (0.5 M keys): 146 ms for the whole CPU build with std::sort, 92 ms with
// 11-bit digits over 63-bit keys (shared load); 13-15 ms for the sort alone
// with those; 48-bit keys (four passes) now.
void radix_sort(std::vector<std::pair<uint64_t, uint32_t>>& v, int key_bits) {
  std::vector<std::pair<uint64_t, uint32_t>> tmp(v.size());
  constexpr int kBits = 12;
  constexpr size_t kBuckets = size_t(1) << kBits;
  std::vector<uint32_t> count(kBuckets);
  for (int shift = 0; shift < key_bits; shift += kBits) {
    std::fill(count.begin(), count.end(), 0u);
    for (const auto& e : v) ++count[(e.first >> shift) & (kBuckets - 1)];
    if (!v.empty() && count[(v[0].first >> shift) & (kBuckets - 1)] == v.size()) continue;
    uint32_t sum = 0;
    for (auto& c : count) {
      uint32_t k = c;
      c = sum;
      sum += k;
    }
    for (const auto& e : v) tmp[count[(e.first >> shift) & (kBuckets - 1)]++] = e;
    v.swap(tmp);
  }
}

// Widens the tree: a node's children are replaced by their own children,
// largest subtree first, while the node keeps <= 8 (the query evaluates all
// of a node's children in one step, so depth costs steps and width does
// not). Surface octree nodes have ~4 children. Measured on the 400^2
// factory view (per-pixel step counter): 63 steps per pixel (75 as the max
// over 8-pixel rows, what a SIMD batch pays) without it, 56 (67) with it;
// leaves of 4 or 16 points instead of 8 gave 58 (70) and 55 (66).
// Boxes and id summaries are the subtrees', copied.
std::vector<TreeNode> collapse_octree(const std::vector<TreeNode>& in) {
  auto first_of = [&](const TreeNode& n) { return std::bit_cast<uint32_t>(n.hi[3]); };
  auto count_of = [&](const TreeNode& n) { return n.info[0] & ~kTreeLeaf; };
  std::vector<float> diag(in.size());  // for choosing the largest subtree: box diagonal
  for (size_t k = 0; k < in.size(); ++k) {
    const TreeNode& n = in[k];
    float d = 0;
    for (int a = 0; a < 3; ++a) d += (n.hi[a] - n.lo[a]) * (n.hi[a] - n.lo[a]);
    diag[k] = d;
  }
  auto points_of = [&](uint32_t k) { return diag[k]; };
  std::vector<TreeNode> out(1, in[0]);
  struct Task {
    uint32_t out_index, in_index;
  };
  std::vector<Task> tasks = {{0u, 0u}};
  std::vector<uint32_t> kids;
  for (size_t t = 0; t < tasks.size(); ++t) {
    const Task task = tasks[t];
    const TreeNode& src = in[task.in_index];
    if (src.info[0] & kTreeLeaf) continue;  // copied as is (entries are not renumbered)
    kids.clear();
    for (uint32_t c = first_of(src); c < first_of(src) + count_of(src); ++c) kids.push_back(c);
    for (;;) {
      int best = -1;
      for (size_t k = 0; k < kids.size(); ++k) {
        const TreeNode& c = in[kids[k]];
        if ((c.info[0] & kTreeLeaf) || kids.size() - 1 + count_of(c) > 8) continue;
        if (best < 0 || points_of(kids[k]) > points_of(kids[size_t(best)])) best = int(k);
      }
      if (best < 0) break;
      const TreeNode& c = in[kids[size_t(best)]];
      kids.erase(kids.begin() + best);
      for (uint32_t g = first_of(c); g < first_of(c) + count_of(c); ++g) kids.push_back(g);
    }
    uint32_t first = uint32_t(out.size());
    for (uint32_t k : kids) {
      TreeNode c = in[k];
      c.lo[3] = std::bit_cast<float>(task.out_index);
      out.push_back(c);
      tasks.push_back({uint32_t(out.size() - 1), k});
    }
    TreeNode& dst = out[task.out_index];
    dst.hi[3] = std::bit_cast<float>(first);
    dst.info[0] = uint32_t(kids.size());
  }
  return out;
}

// Sparse octree over the valid points of `points` (vec4: xyz, id bits; id 0
// = no point) for which `keep(id)` holds. Points are ordered by the Morton
// code of their position in the bounding cube (kTreeMortonBits per axis), so every
// node is a contiguous range; nodes are allocated breadth first, so
// children are contiguous and follow their parent; a level where all points
// fall in one octant makes no node. Leaves hold <= kTreeLeafSize points; a
// range the Morton levels cannot separate (equal codes) is cut into <= 8
// consecutive parts until they are that small. Writes the points in leaf
// order to `sorted`.
template <class Keep>
std::vector<TreeNode> build_octree(const std::vector<std::array<float, 4>>& points,
                                   std::vector<std::array<float, 4>>& sorted, Keep keep) {
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  std::vector<uint32_t> valid;
  valid.reserve(points.size());
  for (uint32_t i = 0; i < points.size(); ++i) {
    uint32_t id = std::bit_cast<uint32_t>(points[i][3]);
    if (id == 0u || !keep(id)) continue;
    valid.push_back(i);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], points[i][a]);
      hi[a] = std::max(hi[a], points[i][a]);
    }
  }
  std::vector<std::pair<uint64_t, uint32_t>> keyed(valid.size());
  double edge = 0.0;
  for (int a = 0; a < 3; ++a) edge = std::max(edge, double(hi[a]) - double(lo[a]));
  const float scale = edge > 0.0 ? float(double(1u << kTreeMortonBits) / (edge * (1.0 + 1e-6))) : 0.0f;
  const float top_cell = float((1u << kTreeMortonBits) - 1);
  auto morton = [&](const float* p) {
    uint64_t code = 0;
    for (int a = 0; a < 3; ++a) {
      float q = std::clamp((p[a] - lo[a]) * scale, 0.0f, top_cell);
      code |= spread_bits3(uint32_t(q)) << a;
    }
    return code;
  };
  // Tried: object first (the object's rank, by the Morton code of its
  // centroid, above the point's code, so every subtree under the rank digits
  // holds one object): 69 instead of 52 query steps per pixel on the 400^2
  // factory view (more, smaller leaves where objects touch), 1.3x slower.
  for (size_t k = 0; k < valid.size(); ++k) keyed[k] = {morton(points[valid[k]].data()), valid[k]};
  radix_sort(keyed, 3 * kTreeMortonBits);
  sorted.resize(keyed.size());
  for (size_t k = 0; k < keyed.size(); ++k) sorted[k] = points[keyed[k].second];

  std::vector<TreeNode> nodes(1);
  nodes.reserve(keyed.size() / 4 + 1);
  struct Task {
    uint32_t node, begin, end;
    int shift;  // bit of the next octant digit (60, 57, ..., 0; < 0: none left)
  };
  std::vector<Task> tasks = {{0u, 0u, uint32_t(keyed.size()), 60}};
  tasks.reserve(keyed.size() / 4 + 1);
  auto set_u = [](float& f, uint32_t u) { f = std::bit_cast<float>(u); };
  for (size_t t = 0; t < tasks.size(); ++t) {
    Task task = tasks[t];
    for (;;) {
      // Levels where every point falls in one octant make no node: jump to
      // the octant digit of the highest bit where the range's codes differ
      // (sorted, so the first and last codes show it).
      if (task.end - task.begin > kTreeLeafSize && task.shift >= 0) {
        uint64_t diff = keyed[task.begin].first ^ keyed[task.end - 1].first;
        int top = diff ? 63 - std::countl_zero(diff) : -1;
        task.shift = std::min(task.shift, top < 0 ? -1 : top - top % 3);
      }
      if (task.end - task.begin <= kTreeLeafSize) {
        TreeNode& nd = nodes[task.node];
        set_u(nd.hi[3], task.begin);
        nd.info[0] = (task.end - task.begin) | kTreeLeaf;
        break;
      }
      uint32_t bound[9];
      bound[0] = task.begin;
      bound[8] = task.end;
      if (task.shift < 0) {
        // Equal codes: 8 consecutive parts (each then splits again if needed).
        const uint64_t len = task.end - task.begin;
        for (uint64_t d = 1; d < 8; ++d) bound[d] = task.begin + uint32_t(len * d / 8);
      } else {
        // Octant boundaries (the codes share every bit above `shift + 2`).
        for (uint64_t digit = 1; digit < 8; ++digit)
          bound[digit] = uint32_t(std::partition_point(keyed.begin() + bound[digit - 1], keyed.begin() + task.end,
                                                       [&](const auto& e) { return ((e.first >> task.shift) & 7u) < digit; }) -
                                  keyed.begin());
      }
      int children = 0;
      for (int d = 0; d < 8; ++d) children += bound[d + 1] > bound[d];
      if (children == 1) {
        task.shift -= 3;
        continue;
      }
      uint32_t first = uint32_t(nodes.size());
      for (int d = 0; d < 8; ++d) {
        if (bound[d + 1] == bound[d]) continue;
        TreeNode c{};
        set_u(c.lo[3], task.node);
        nodes.push_back(c);
        tasks.push_back({uint32_t(nodes.size() - 1), bound[d], bound[d + 1], std::max(task.shift - 3, -1)});
      }
      TreeNode& nd = nodes[task.node];
      set_u(nd.hi[3], first);
      nd.info[0] = uint32_t(children);
      break;
    }
  }
  // Boxes and id ranges bottom-up (children have larger indices).
  for (size_t k = nodes.size(); k-- > 0;) {
    TreeNode& nd = nodes[k];
    float b0[3] = {INFINITY, INFINITY, INFINITY}, b1[3] = {-INFINITY, -INFINITY, -INFINITY};
    uint32_t mn = 0xffffffffu, mx = 0u;
    uint32_t first = std::bit_cast<uint32_t>(nd.hi[3]), count = nd.info[0] & ~kTreeLeaf;
    for (uint32_t i = first; i < first + count; ++i) {
      if (nd.info[0] & kTreeLeaf) {
        const auto& p = sorted[i];
        uint32_t id = std::bit_cast<uint32_t>(p[3]);
        for (int a = 0; a < 3; ++a) b0[a] = std::min(b0[a], p[a]), b1[a] = std::max(b1[a], p[a]);
        mn = std::min(mn, id);
        mx = std::max(mx, id);
      } else {
        const TreeNode& c = nodes[i];
        for (int a = 0; a < 3; ++a) b0[a] = std::min(b0[a], c.lo[a]), b1[a] = std::max(b1[a], c.hi[a]);
        mn = std::min(mn, c.info[1]);
        mx = std::max(mx, c.info[2]);
      }
    }
    for (int a = 0; a < 3; ++a) nd.lo[a] = b0[a], nd.hi[a] = b1[a];
    nd.info[1] = mn;
    nd.info[2] = mx;
  }
  return collapse_octree(nodes);
}

// The query's texels (kernel_grid_tree.comp): records, links, entries.
std::vector<std::array<uint32_t, 4>> pack_tree(const std::vector<TreeNode>& nodes,
                                               const std::vector<std::array<float, 4>>& sorted) {
  const size_t n = nodes.size();
  std::vector<std::array<uint32_t, 4>> tex(3 * n + sorted.size());
  for (size_t k = 0; k < n; ++k) {
    const TreeNode& nd = nodes[k];
    const uint32_t first = std::bit_cast<uint32_t>(nd.hi[3]), count = nd.info[0] & ~kTreeLeaf;
    const bool single = nd.info[1] == nd.info[2] && nd.info[1] < kTreeSoleIdLimit;
    const uint32_t meta = count | ((nd.info[0] & kTreeLeaf) ? kTreeMetaLeaf : 0u) | ((single ? nd.info[1] : 0u) << 9);
    auto bits = [](float f) { return std::bit_cast<uint32_t>(f); };
    tex[2 * k] = {bits(nd.lo[0]), bits(nd.lo[1]), bits(nd.lo[2]), first};
    tex[2 * k + 1] = {bits(nd.hi[0]), bits(nd.hi[1]), bits(nd.hi[2]), meta};
    tex[2 * n + k] = {bits(nd.lo[3]), first, meta, 0u};
  }
  for (size_t i = 0; i < sorted.size(); ++i) {
    const auto& p = sorted[i];
    tex[3 * n + i] = {std::bit_cast<uint32_t>(p[0]), std::bit_cast<uint32_t>(p[1]), std::bit_cast<uint32_t>(p[2]),
                      std::bit_cast<uint32_t>(p[3])};
  }
  return tex;
}

}  // namespace

// ---------------------------------------------------------------------------
// [SECTION] programs and GL state
// ---------------------------------------------------------------------------

// A kernel that reads the fragment pool, in its two variants (common.glsl):
// through texture-buffer views (FRAG_TEXTURES, compiled up front: every pool
// of one binding) and through the SSBOs (compiled when a pool first needs
// more than one binding).
class PoolProgram {
 public:
  PoolProgram() = default;
  PoolProgram(std::string name, std::vector<std::string_view> sources, std::string defines = {})
      : name_(std::move(name)), sources_(std::move(sources)), defines_(std::move(defines)),
        textures_(gl::Program::compute(name_, sources_, defines_ + "#define FRAG_TEXTURES\n")) {}
  explicit operator bool() const { return bool(textures_); }
  const gl::Program& pick(bool textures) {
    if (textures) return textures_;
    if (!ssbo_) ssbo_ = gl::Program::compute(name_ + "(SSBO pool)", sources_, defines_);
    return ssbo_;
  }

 private:
  std::string name_;
  std::vector<std::string_view> sources_;
  std::string defines_;
  gl::Program textures_, ssbo_;
};

struct DistanceKernels::Impl {
  PoolProgram random, halton, exact, grid, grid_points, grid_naive, directed, directed_cone, xray, xray_back;
  PoolProgram grid_count, grid_scatter;
  PoolProgram subpixel, subpixel_tri;  // fragment mesh / true triangles (SUBPIXEL_TRIANGLES)
  gl::Program grid_tree, colormap, scan_block, scan_add;
  // Texture-buffer views of the current pool (units 4, 5: common.glsl) and
  // whether this run reads through them (bind_pool).
  gl::Texture pool_offsets_view, pool_fragments_view, tri_refs_view, tris_view;
  GLint max_texture_buffer_texels = 0;
  bool pool_textures = false;
  gl::Texture point, witness;  // kernel_common.glsl image 4; kernel_subpixel.comp image 5
  gl::Buffer subpixel_counters;
  Sampler nearest;
  gl::Texture dir_lut;
  gl::Texture distance, nearest_id, color, state;
  gl::Buffer counters;  // pass_unfinished, pass_truncated (kernel_common.glsl)
  // Loop iterations per invocation per pass. gallivm's cap of 65535
  // (LP_MAX_TGSI_LOOP_ITERATIONS) is a counter initialised once per jitted
  // compute function, and llvmpipe runs all the SIMD batches of a work group
  // in one call, so the batches of an 8x8 group share it: measured on the
  // 200^2 factory view, exact-image with 60000 per invocation tripped the
  // canary on 1744 invocations, with 8000 it ran clean (= grid bit for
  // bit). 64 invocations in batches of >= 4 lanes are <= 16 batches:
  // 16 * (4000 + canary) < 65535. Other drivers have no such cap.
  uint32_t budget = 60000;
  int out_w = 0, out_h = 0;
  bool have_previous = false;
  KernelStats stats;
  long long max_block_bytes = 1ll << 27;

  // Grid storage, grown on demand (immutable buffers are re-created).
  gl::Buffer grid_offsets, grid_meta_buf, grid_slots, grid_entries[4], grid_order, dummy;
  // The octree's texels (kernel_grid_tree.comp) and their texture view (unit 6).
  gl::Buffer tree_buf;
  gl::Texture tree_view;
  size_t tree_buf_bytes = 0;
  uint32_t tree_nodes = 0;
  std::vector<std::array<float, 4>> tree_points, tree_sorted;  // CPU side of build_tree, kept to reuse memory
  uint32_t grid_order_count = 0;
  float grid_order_radius = 0.0f, grid_order_cell = 0.0f;
  uint32_t grid_buckets_cap = 0;
  uint32_t entries_per_binding = 0;
  int entry_bindings = 0;
  uint64_t entries_cap = 0;
  std::vector<gl::Buffer> scan_sums;
  std::vector<uint32_t> scan_sums_cap;

  explicit Impl(const GlContext& context) {
    namespace s = ssdf::shaders;
    if (context.limits().max_ssbo_block_bytes > 0) max_block_bytes = context.limits().max_ssbo_block_bytes;
    if (context.renderer().find("llvmpipe") != std::string::npos) budget = 4000;
    glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texture_buffer_texels);
    const std::vector<std::string_view> base = {s::common_glsl, s::kernel_common_glsl};
    auto with = [&](std::initializer_list<std::string_view> more) {
      std::vector<std::string_view> v = base;
      v.insert(v.end(), more);
      return v;
    };
    random = PoolProgram("kernel_sample(random)", with({s::kernel_sample_comp}), "#define KERNEL_RANDOM\n");
    halton = PoolProgram("kernel_sample(halton)", with({s::kernel_sample_comp}), "#define KERNEL_HALTON\n");
    exact = PoolProgram("kernel_exact", with({s::kernel_exact_comp}));
    grid = PoolProgram("kernel_grid", with({s::kernel_grid_common_glsl, s::kernel_grid_comp}));
    grid_tree = gl::Program::compute("kernel_grid_tree", with({s::kernel_grid_tree_comp}));
    grid_points = PoolProgram("kernel_grid_build(points)",
                                       with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                       "#define GRID_POINTS\n");
    grid_naive = PoolProgram("kernel_grid(naive)", with({s::kernel_grid_common_glsl, s::kernel_grid_comp}),
                                      "#define GRID_NAIVE\n");
    grid_count = PoolProgram("kernel_grid_build(count)",
                                      with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                      "#define GRID_COUNT\n");
    grid_scatter = PoolProgram("kernel_grid_build(scatter)",
                                        with({s::kernel_grid_common_glsl, s::kernel_grid_build_comp}),
                                        "#define GRID_SCATTER\n");
    scan_block = gl::Program::compute("kernel_scan(block)", {s::kernel_scan_comp}, "#define SCAN_BLOCK\n");
    scan_add = gl::Program::compute("kernel_scan(add)", {s::kernel_scan_comp}, "#define SCAN_ADD\n");
    directed = PoolProgram("kernel_directed", with({s::kernel_directed_comp}));
    directed_cone = PoolProgram("kernel_directed(cone)", with({s::kernel_directed_comp}),
                                         "#define DIRECTED_CONE\n");
    xray = PoolProgram("kernel_xray", with({s::kernel_xray_comp}));
    xray_back = PoolProgram("kernel_xray(back)", with({s::kernel_xray_comp}), "#define XRAY_BACK\n");
    colormap = gl::Program::compute("kernel_colormap", with({s::kernel_colormap_comp}));
    subpixel = PoolProgram("kernel_subpixel", with({s::kernel_subpixel_comp}));
    // subpixel_tri is compiled on first use (it needs 16 compute SSBO
    // blocks, more than the GL minimum of 8; no other kernel does).

    // A sampler object decides filtering for the visible-surface textures,
    // whatever their own parameters (a texture left at the default
    // mipmapping min filter with one level would be incomplete).
    GLuint sid = 0;
    glCreateSamplers(1, &sid);
    nearest = Sampler(sid);
    glSamplerParameteri(sid, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glSamplerParameteri(sid, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glSamplerParameteri(sid, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glSamplerParameteri(sid, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

    // Latitude-longitude LUT of unit vectors (paper §3.2, DSSDF): texel
    // (i, j) holds the direction at phi = 2 pi (i + .5) / W, theta = pi (j + .5) / H
    // about +Z; the cone kernel rotates +Z onto the surface normal.
    const int lw = 512, lh = 256;
    std::vector<float> lut(size_t(lw) * lh * 4);
    for (int j = 0; j < lh; ++j)
      for (int i = 0; i < lw; ++i) {
        double phi = 2.0 * M_PI * (i + 0.5) / lw, theta = M_PI * (j + 0.5) / lh;
        float* t = &lut[(size_t(j) * lw + i) * 4];
        t[0] = float(std::sin(theta) * std::cos(phi));
        t[1] = float(std::sin(theta) * std::sin(phi));
        t[2] = float(std::cos(theta));
        t[3] = 0.0f;
      }
    dir_lut = gl::make_texture(GL_TEXTURE_2D);
    glTextureStorage2D(dir_lut.id(), 1, GL_RGBA32F, lw, lh);
    glTextureSubImage2D(dir_lut.id(), 0, 0, 0, lw, lh, GL_RGBA, GL_FLOAT, lut.data());
    glTextureParameteri(dir_lut.id(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(dir_lut.id(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTextureParameteri(dir_lut.id(), GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTextureParameteri(dir_lut.id(), GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    dummy = gl::make_buffer(16, nullptr);
    counters = gl::make_buffer(8, nullptr);
    subpixel_counters = gl::make_buffer(32, nullptr);
    gl::check_error("DistanceKernels: setup");
  }

  void ensure_outputs(int w, int h) {
    if (w == out_w && h == out_h && distance) return;
    distance = make_image(GL_R32F, w, h);
    nearest_id = make_image(GL_R32UI, w, h);
    color = make_image(GL_RGBA8, w, h);
    state = make_image(GL_RGBA32UI, w, h);
    point = make_image(GL_RGBA32F, w, h);
    witness = make_image(GL_RGBA32F, w, h);
    out_w = w;
    out_h = h;
    have_previous = false;
  }

  // Uniforms every kernel program reads (common.glsl, kernel_common.glsl).
  void set_common(const gl::Program& p, const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params,
                  bool refine, uint32_t query_words, uint32_t env_words) const {
    GLuint id = p.id();
    glProgramUniform2i(id, p.uniform("u_size"), view.width, view.height);
    glProgramUniform1i(id, p.uniform("u_guard"), view.guard_px);
    glProgramUniform2i(id, p.uniform("u_buffer_size"), view.buffer_width(), view.buffer_height());
    glProgramUniform1f(id, p.uniform("u_tan_half_fov_y"), view.tan_half_fov_y);
    glProgramUniform1f(id, p.uniform("u_aspect"), view.aspect);
    uint32_t per = fb.fragments_per_binding ? fb.fragments_per_binding : 1u;
    glProgramUniform1ui(id, p.uniform("u_frag_binding_shift"), uint32_t(std::countr_zero(per)));
    glProgramUniform1ui(id, p.uniform("u_query_words"), query_words);
    glProgramUniform1ui(id, p.uniform("u_env_words"), env_words);
    glProgramUniform1ui(id, p.uniform("u_env_base"), query_words);
    glProgramUniform1f(id, p.uniform("u_radius"), params.radius_m);
    glProgramUniform1f(id, p.uniform("u_near"), view.near);
    glProgramUniform1i(id, p.uniform("u_refine"), refine ? 1 : 0);
    glProgramUniform1ui(id, p.uniform("u_frame"), params.frame);
    glProgramUniform1i(id, p.uniform("u_samples"), params.samples);
    glProgramUniform1ui(id, p.uniform("u_budget"), budget);
    glProgramUniform1i(id, p.uniform("u_two"), 2);
    glProgramUniform1i(id, p.uniform("u_resume"), 0);
  }

  // Runs a kernel in as many passes as its invocations need (see
  // kernel_common.glsl: llvmpipe's loop cap). Returns the pass count.
  int dispatch_passes(const gl::Program& prog, int w, int h) {
    const uint32_t done[4] = {0u, 0u, 0u, 1u};
    glClearTexImage(state.id(), 0, GL_RGBA_INTEGER, GL_UNSIGNED_INT, done);
    glBindImageTexture(3, state.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32UI);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 6, counters.id());
    prog.use();
    // A pass advances every unfinished pixel by `budget` iterations; an
    // image of 800^2 pixels reading 10^9 fragments needs few passes. The cap
    // only guards against a kernel that stops making progress.
    const int kMaxPasses = 100000;
    uint32_t unfinished = 0, truncated = 0;
    int pass = 0;
    do {
      const uint32_t zero[2] = {0u, 0u};
      glNamedBufferSubData(counters.id(), 0, 8, zero);
      glProgramUniform1i(prog.id(), prog.uniform("u_resume"), pass > 0 ? 1 : 0);
      dispatch_pixels(w, h);
      glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT |
                      GL_SHADER_STORAGE_BARRIER_BIT);
      uint32_t c[2] = {0u, 0u};
      glGetNamedBufferSubData(counters.id(), 0, 8, c);
      unfinished = c[0];
      truncated += c[1];
      ++pass;
    } while (unfinished > 0 && truncated == 0 && pass < kMaxPasses);
    if (truncated > 0)
      throw std::runtime_error(prog.name() + ": " + std::to_string(truncated) +
                               " invocations hit the driver's loop-iteration cap; the result would be truncated");
    if (unfinished > 0)
      throw std::runtime_error(prog.name() + ": " + std::to_string(unfinished) + " pixels unfinished after " +
                               std::to_string(pass) + " passes");
    return pass;
  }

  static void dispatch_pixels(int w, int h) { glDispatchCompute(GLuint((w + 7) / 8), GLuint((h + 7) / 8), 1); }

  // -------------------------------------------------------------------------
  // [SECTION] sub-pixel refinement
  // -------------------------------------------------------------------------

  // After the kernel: refines exact-image/grid distances on the fragment
  // mesh (kernel_subpixel.comp) and writes the witness points; otherwise
  // the witness is the minimising fragment's point. Expects the kernel's
  // bindings (fragments, visible textures, images 0/1/4) still in place.
  void finish_witness(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, bool applies,
                      uint32_t query_words, uint32_t env_words) {
    stats.subpixel = applies;
    stats.subpixel_ms = 0.0;
    stats.subpixel_examined = stats.subpixel_refined = stats.subpixel_over_budget = 0;
    stats.subpixel_triangle_tests = 0;
    // The true triangles where asked for (run() refused Triangles on a
    // buffer without references) or, on Auto, where the capture has them.
    const bool tris = applies && fb.has_triangle_refs() &&
                      params.subpixel_source != KernelParams::SubpixelSource::FragmentMesh;
    stats.subpixel_triangles = tris;
    if (!applies) {
      glCopyImageSubData(point.id(), GL_TEXTURE_2D, 0, 0, 0, 0, witness.id(), GL_TEXTURE_2D, 0, 0, 0, 0, out_w,
                         out_h, 1);
      return;
    }
    auto t0 = Clock::now();
    if (tris && !subpixel_tri) {
      GLint blocks = 0;
      glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &blocks);
      if (blocks < kTriangleSubpixelBlocks)
        throw std::runtime_error("kernel_subpixel(triangles): the sub-pixel refinement on the true triangles needs 16 "
                                 "compute SSBO blocks (fragments, references, triangle table), the driver allows " +
                                 std::to_string(blocks) + "; use subpixel_source = FragmentMesh");
      namespace sh = ssdf::shaders;
      subpixel_tri = PoolProgram("kernel_subpixel(triangles)",
                                          {sh::common_glsl, sh::kernel_common_glsl, sh::kernel_subpixel_comp},
                                          "#define SUBPIXEL_TRIANGLES\n");
    }
    // Texture views of the references and the table too where each is one
    // binding (kernel_subpixel.comp), else the SSBO variant throughout.
    const bool views = pool_textures && (!tris || (fb.triangle_ref_bindings <= 1 && fb.triangle_bindings <= 1 &&
                                                   std::max(fb.fragment_count, 3 * fb.triangle_count) <=
                                                       uint64_t(max_texture_buffer_texels)));
    const gl::Program& prog = (tris ? subpixel_tri : subpixel).pick(views);
    if (tris && views) {
      if (!tri_refs_view) {
        tri_refs_view = gl::make_texture(GL_TEXTURE_BUFFER);
        tris_view = gl::make_texture(GL_TEXTURE_BUFFER);
      }
      glTextureBuffer(tri_refs_view.id(), GL_R32UI, fb.triangle_refs[0].id());
      glTextureBuffer(tris_view.id(), GL_RGB32F, fb.triangles[0].id());
      glBindTextureUnit(6, tri_refs_view.id());
      glBindTextureUnit(7, tris_view.id());
      glBindSampler(6, 0);
      glBindSampler(7, 0);
    }
    set_common(prog, fb, view, params, false, query_words, env_words);
    if (tris) {
      glProgramUniform1ui(prog.id(), prog.uniform("u_tri_shift"),
                          uint32_t(std::countr_zero(std::max(fb.triangles_per_binding, 1u))));
      glProgramUniform1i(prog.id(), prog.uniform("u_tri_radius"), params.subpixel_radius_px);
      for (int b = 0; b < kMaxFragmentBindings; ++b) {
        const gl::Buffer& r = b < fb.triangle_ref_bindings ? fb.triangle_refs[b] : fb.triangle_refs[0];
        const gl::Buffer& t = b < fb.triangle_bindings ? fb.triangles[b] : fb.triangles[0];
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingTriangleRefs0 + GLuint(b), r.id());
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingTriangles0 + GLuint(b), t.id());
      }
    } else {
      glProgramUniform1f(prog.id(), prog.uniform("u_slope_tol"), kSubpixelSlope);
      glProgramUniform1f(prog.id(), prog.uniform("u_kink_tol"), kSubpixelKink);
    }
    // One pass, always the full budget: the result must not depend on
    // set_iteration_budget (which only splits the kernels into passes).
    glProgramUniform1ui(prog.id(), prog.uniform("u_budget"), 60000u);
    const uint32_t zero[8] = {0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u};
    glNamedBufferSubData(subpixel_counters.id(), 0, 32, zero);
    glNamedBufferSubData(counters.id(), 0, 8, zero);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 6, counters.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 7, subpixel_counters.id());
    glBindImageTexture(5, witness.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA32F);
    prog.use();
    dispatch_pixels(out_w, out_h);
    glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT |
                    GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
    uint32_t c[5] = {0u, 0u, 0u, 0u, 0u}, pc[2] = {0u, 0u};
    glGetNamedBufferSubData(subpixel_counters.id(), 0, 20, c);
    glGetNamedBufferSubData(counters.id(), 0, 8, pc);
    stats.subpixel_ms = ms_since(t0);
    stats.subpixel_examined = c[0];
    stats.subpixel_refined = c[1];
    stats.subpixel_over_budget = c[3];
    stats.subpixel_triangle_tests = c[4];
    if (pc[1] > 0)
      throw std::runtime_error("kernel_subpixel: " + std::to_string(pc[1]) +
                               " invocations hit the driver's loop-iteration cap; the result would be truncated");
    // The winning fragment is always found again (same bits); a miss would
    // mean the kernel's point and the A-buffer disagree.
    if (c[2] > 0)
      throw std::logic_error("kernel_subpixel: " + std::to_string(c[2]) +
                             " pixels whose minimising fragment is not in the A-buffer");
    // c[3] (subpixel_over_budget): pixels whose 3x3 fragment lists exceed
    // the budget stay unrefined (still an upper bound); not an error.
  }

  // -------------------------------------------------------------------------
  // [SECTION] grid build (count -> prefix sum -> scatter + summarise)
  // -------------------------------------------------------------------------

  void ensure_grid(uint32_t buckets, uint64_t entries) {
    ensure_entries(entries);
    if (buckets > grid_buckets_cap) {
      grid_offsets = gl::make_buffer(GLsizeiptr(buckets * kGridSlots + 1) * 4, nullptr);
      grid_meta_buf = gl::make_buffer(GLsizeiptr(buckets) * 16, nullptr);
      grid_slots = gl::make_buffer(GLsizeiptr(buckets * kGridSlots) * 16, nullptr);
      grid_buckets_cap = buckets;
      // Block totals of each scan level: n -> ceil(n / 1024) -> ...
      scan_sums.clear();
      scan_sums_cap.clear();
      for (uint64_t n = uint64_t(buckets) * kGridSlots + 1; n > 1;) {
        n = (n + 1023) / 1024;
        scan_sums.push_back(gl::make_buffer(GLsizeiptr(n) * 4, nullptr));
        scan_sums_cap.push_back(uint32_t(n));
      }
    }
  }

  void ensure_entries(uint64_t entries) {
    if (entries > entries_cap || entries_per_binding == 0) {
      uint32_t per = 1;
      while (uint64_t(per) * 2 * 16 <= uint64_t(max_block_bytes) && per < (1u << 30)) per *= 2;
      uint64_t bindings = std::max<uint64_t>(1, (entries + per - 1) / per);
      if (bindings > 4)
        throw std::runtime_error("grid: " + std::to_string(entries) + " fragments need " + std::to_string(bindings) +
                                 " SSBOs of " + std::to_string(per) + " entries, more than 4");
      // Leave headroom so a slowly growing scene does not re-allocate each frame.
      uint64_t cap = std::min<uint64_t>(uint64_t(per) * bindings, std::max<uint64_t>(entries + entries / 8, 1024));
      for (int b = 0; b < 4; ++b) grid_entries[b].reset();
      for (uint64_t b = 0; b < bindings; ++b) {
        uint64_t n = std::min<uint64_t>(per, cap - b * per);
        grid_entries[b] = gl::make_buffer(GLsizeiptr(std::max<uint64_t>(n, 1)) * 16, nullptr);
      }
      entries_per_binding = per;
      entry_bindings = int(bindings);
      entries_cap = cap;
    }
  }

  void bind_grid() const {
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 7, grid_slots.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 8, grid_offsets.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 9, grid_meta_buf.id());
    for (int b = 0; b < 4; ++b)
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 10 + GLuint(b),
                       (b < entry_bindings ? grid_entries[b] : grid_entries[0]).id());
  }

  void set_grid_uniforms(const gl::Program& p, float cell, uint32_t buckets) const {
    glProgramUniform1f(p.id(), p.uniform("u_cell"), cell);
    glProgramUniform1ui(p.id(), p.uniform("u_hash_mask"), buckets - 1);
    glProgramUniform1ui(p.id(), p.uniform("u_entry_shift"), uint32_t(std::countr_zero(entries_per_binding)));
    glProgramUniform1ui(p.id(), p.uniform("u_buckets"), buckets);
  }

  // Exclusive prefix sum of n uints of `data`, in place (kernel_scan.comp).
  void scan(GLuint data, uint32_t n, size_t level) {
    uint32_t blocks = (n + 1023) / 1024;
    GLuint sums = scan_sums[level].id();
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 14, data);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 15, sums);
    glProgramUniform1ui(scan_block.id(), scan_block.uniform("u_count"), n);
    scan_block.use();
    glDispatchCompute(blocks, 1, 1);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    if (blocks > 1) {
      scan(sums, blocks, level + 1);
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 14, data);
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 15, sums);
      glProgramUniform1ui(scan_add.id(), scan_add.uniform("u_count"), n);
      scan_add.use();
      glDispatchCompute((n + 255) / 256, 1, 1);
      glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    }
  }

  // Bins every fragment of the buffer. Returns the bucket count used.
  uint32_t build_grid(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, float cell,
                      uint32_t query_words, uint32_t env_words) {
    // Buckets: the power of two at or above the fragment count, times
    // kGridSlots id slots each. Colliding cells share a bucket, and a query
    // then reads (and pays for) its neighbour's entries: measured by a CPU
    // replay on the 400^2 factory buffer (0.5 M fragments, 11 k occupied
    // D/4 cells), 8192 buckets (the former fragments/64) read 12.3 k entries
    // per pixel and 2^19 read 2.4 k. Capped at 2^20 so the scan's
    // dispatches stay under the 32768-group limit (4 Mi + 1 counters).
    uint32_t buckets = std::clamp<uint32_t>(next_pow2(fb.fragment_count), 256u, 1u << 20);
    ensure_grid(buckets, fb.fragment_count);
    const uint32_t zero = 0;
    glClearNamedBufferSubData(grid_offsets.id(), GL_R32UI, 0, GLsizeiptr(buckets * kGridSlots + 1) * 4,
                              GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
    // Summary: (min id, max id, id mask, scatter cursor) = (~0, 0, 0, 0).
    const uint32_t meta_init[4] = {0xffffffffu, 0u, 0u, 0u};
    glClearNamedBufferSubData(grid_meta_buf.id(), GL_RGBA32UI, 0, GLsizeiptr(buckets) * 16, GL_RGBA_INTEGER,
                              GL_UNSIGNED_INT, meta_init);
    glClearNamedBufferSubData(grid_slots.id(), GL_RGBA32UI, 0, GLsizeiptr(buckets * kGridSlots) * 16,
                              GL_RGBA_INTEGER, GL_UNSIGNED_INT, meta_init);
    bind_grid();
    const gl::Program& count = grid_count.pick(pool_textures);
    const gl::Program& scatter = grid_scatter.pick(pool_textures);
    for (const gl::Program* p : {&count, &scatter}) {
      set_common(*p, fb, view, params, false, query_words, env_words);
      set_grid_uniforms(*p, cell, buckets);
    }
    count.use();
    dispatch_pixels(view.buffer_width(), view.buffer_height());
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    scan(grid_offsets.id(), buckets * kGridSlots + 1, 0);
    bind_grid();
    scatter.use();
    dispatch_pixels(view.buffer_width(), view.buffer_height());
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    return buckets;
  }

  // Copies n entries between grid_entries (split over bindings) and `v`.
  void transfer_entries(std::vector<std::array<float, 4>>& v, uint64_t n, bool upload) const {
    for (int b = 0; b < entry_bindings; ++b) {
      uint64_t first = uint64_t(b) * entries_per_binding;
      if (first >= n) break;
      uint64_t cnt = std::min<uint64_t>(entries_per_binding, n - first);
      if (upload)
        glNamedBufferSubData(grid_entries[b].id(), 0, GLsizeiptr(cnt * 16), v.data() + first);
      else
        glGetNamedBufferSubData(grid_entries[b].id(), 0, GLsizeiptr(cnt * 16), v.data() + first);
    }
  }

  // The octree of kernel_grid_tree.comp: the GPU writes every fragment's
  // point (the same frag_point() as exact-image, so distances match bit for
  // bit), the CPU sorts them into an octree (build_octree) and uploads nodes
  // and leaf-ordered points. Why the CPU: a GPU radix sort is several passes
  // of scans on llvmpipe; the CPU sort of 0.5 M keys takes tens of ms here.
  // False if the tree would not fit the driver's texture-buffer limit (the
  // caller then uses the hashed grid, exact too).
  bool build_tree(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, uint32_t query_words,
                  uint32_t env_words) {
    const uint64_t n = fb.fragment_count;
    ensure_entries(std::max<uint64_t>(n, 1));
    bind_grid_entries();
    const gl::Program& points = grid_points.pick(pool_textures);
    set_common(points, fb, view, params, false, query_words, env_words);
    glProgramUniform1ui(points.id(), points.uniform("u_entry_shift"), uint32_t(std::countr_zero(entries_per_binding)));
    points.use();
    dispatch_pixels(view.buffer_width(), view.buffer_height());
    glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
    tree_points.resize(n);
    transfer_entries(tree_points, n, false);
    // With an environment set only its objects' points go into the tree.
    std::vector<TreeNode> nodes;
    if (params.environment_set.empty()) {
      nodes = build_octree(tree_points, tree_sorted, [](uint32_t) { return true; });
    } else {
      std::unordered_set<uint32_t> env(params.environment_set.begin(), params.environment_set.end());
      nodes = build_octree(tree_points, tree_sorted, [&](uint32_t id) { return env.count(id) > 0; });
    }
    std::vector<std::array<uint32_t, 4>> texels = pack_tree(nodes, tree_sorted);
    if (texels.size() > uint64_t(max_texture_buffer_texels)) return false;
    const size_t bytes = texels.size() * 16;
    if (bytes > tree_buf_bytes || !tree_buf) {
      tree_buf_bytes = bytes + bytes / 8;
      tree_buf = gl::make_buffer(GLsizeiptr(tree_buf_bytes), nullptr, GL_DYNAMIC_STORAGE_BIT);
      if (!tree_view) tree_view = gl::make_texture(GL_TEXTURE_BUFFER);
      glTextureBuffer(tree_view.id(), GL_RGBA32UI, tree_buf.id());
    }
    glNamedBufferSubData(tree_buf.id(), 0, GLsizeiptr(bytes), texels.data());
    tree_nodes = uint32_t(nodes.size());
    return true;
  }

  // The pool's texture-buffer views (common.glsl, FRAG_TEXTURES) where the
  // pool is one binding within the driver's texel limit; else the SSBOs.
  void bind_pool(const FragmentBuffer& fb) {
    const uint64_t pixels = uint64_t(fb.width) * uint64_t(fb.height) + 1;
    pool_textures = fb.fragment_bindings <= 1 && fb.fragments[0] && fb.offsets &&
                    std::max(fb.fragment_count, pixels) <= uint64_t(max_texture_buffer_texels);
    if (!pool_textures) return;
    if (!pool_offsets_view) {
      pool_offsets_view = gl::make_texture(GL_TEXTURE_BUFFER);
      pool_fragments_view = gl::make_texture(GL_TEXTURE_BUFFER);
    }
    glTextureBuffer(pool_offsets_view.id(), GL_R32UI, fb.offsets.id());
    glTextureBuffer(pool_fragments_view.id(), GL_RG32UI, fb.fragments[0].id());
    glBindTextureUnit(4, pool_offsets_view.id());
    glBindTextureUnit(5, pool_fragments_view.id());
    glBindSampler(4, 0);
    glBindSampler(5, 0);
  }

  void bind_grid_entries() const {
    for (int b = 0; b < 4; ++b)
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 10 + GLuint(b),
                       (b < entry_bindings ? grid_entries[b] : grid_entries[0]).id());
  }
};

// ---------------------------------------------------------------------------
// [SECTION] run
// ---------------------------------------------------------------------------

DistanceKernels::DistanceKernels(const GlContext& context) : impl_(std::make_unique<Impl>(context)) {}
DistanceKernels::~DistanceKernels() = default;
DistanceKernels::DistanceKernels(DistanceKernels&&) noexcept = default;
DistanceKernels& DistanceKernels::operator=(DistanceKernels&&) noexcept = default;

void DistanceKernels::run(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params, bool refine) {
  Impl& m = *impl_;
  if (view.width <= 0 || view.height <= 0) throw std::invalid_argument("DistanceKernels::run: empty view");
  if (fb.width != view.buffer_width() || fb.height != view.buffer_height() || !fb.offsets || !fb.visible_depth ||
      !fb.visible_id || !fb.visible_normal)
    throw std::invalid_argument("DistanceKernels::run: fragment buffer " + std::to_string(fb.width) + "x" +
                                std::to_string(fb.height) + " does not match the view's guarded buffer " +
                                std::to_string(view.buffer_width()) + "x" + std::to_string(view.buffer_height()) +
                                " (or lacks its visible-surface textures)");
  if (!(params.radius_m > 0.0f) || !std::isfinite(params.radius_m))
    throw std::invalid_argument("DistanceKernels::run: radius_m must be a positive finite number");
  const bool sampled = params.kernel == KernelType::Random || params.kernel == KernelType::Halton ||
                       (params.kernel == KernelType::Directed && params.directed_cone);
  if (sampled && params.samples < 1) throw std::invalid_argument("DistanceKernels::run: samples must be >= 1");
  if (params.kernel == KernelType::Directed && params.directed_cone &&
      !(params.cone_half_angle_deg > 0.0f && params.cone_half_angle_deg <= 180.0f))
    throw std::invalid_argument("DistanceKernels::run: cone_half_angle_deg must be in (0, 180]");
  if (params.kernel == KernelType::Grid && params.grid_cell_fraction < 0.0f)
    throw std::invalid_argument("DistanceKernels::run: grid_cell_fraction must be >= 0");
  if (params.subpixel && params.subpixel_source == KernelParams::SubpixelSource::Triangles &&
      !fb.has_triangle_refs())
    throw std::invalid_argument(
        "DistanceKernels::run: subpixel_source = Triangles needs a fragment buffer captured with "
        "ABufferOptions::triangle_refs; this one has no triangle references");
  if (params.subpixel_radius_px < 1 || params.subpixel_radius_px > 3)
    throw std::invalid_argument("DistanceKernels::run: subpixel_radius_px must be 1, 2 or 3 (got " +
                                std::to_string(params.subpixel_radius_px) + ")");

  if (fb.max_depth_complexity > 60000)
    throw std::invalid_argument("DistanceKernels::run: " + std::to_string(fb.max_depth_complexity) +
                                " fragments on one pixel exceed what one shader loop may run on llvmpipe");
  m.ensure_outputs(view.width, view.height);
  const bool combine = refine && m.have_previous;

  // Id sets: query bitset words, then environment bitset words, one SSBO.
  std::vector<uint32_t> qw = bitset_words(params.query_set, "query_set");
  std::vector<uint32_t> ew = bitset_words(params.environment_set, "environment_set");
  std::vector<uint32_t> sets = qw;
  sets.insert(sets.end(), ew.begin(), ew.end());
  gl::Buffer set_buf = sets.empty() ? gl::Buffer() : gl::make_buffer(GLsizeiptr(sets.size() * 4), sets.data());
  uint32_t env_mask = ew.empty() ? 0xffffffffu : 0u;
  for (uint32_t id : params.environment_set) env_mask |= id_bit(id);

  glFinish();
  auto t0 = Clock::now();
  fb.bind();
  m.bind_pool(fb);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 5, set_buf ? set_buf.id() : m.dummy.id());
  glBindTextureUnit(0, fb.visible_depth.id());
  glBindTextureUnit(1, fb.visible_id.id());
  glBindTextureUnit(2, fb.visible_normal.id());
  for (GLuint u = 0; u < 3; ++u) glBindSampler(u, m.nearest.id());
  glBindImageTexture(0, m.distance.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32F);
  glBindImageTexture(1, m.nearest_id.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
  glBindImageTexture(4, m.point.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32F);

  const gl::Program* prog = nullptr;
  m.stats.build_ms = 0.0;
  m.stats.grid_octree = false;
  m.stats.pool_textures = m.pool_textures;
  switch (params.kernel) {
    case KernelType::Random: prog = &m.random.pick(m.pool_textures); break;
    case KernelType::Halton: prog = &m.halton.pick(m.pool_textures); break;
    case KernelType::ExactImage: prog = &m.exact.pick(m.pool_textures); break;
    case KernelType::XRay: prog = &m.xray.pick(m.pool_textures); break;
    case KernelType::XRayBack: prog = &m.xray_back.pick(m.pool_textures); break;
    case KernelType::Directed:
      prog = &(params.directed_cone ? m.directed_cone : m.directed).pick(m.pool_textures);
      if (params.directed_cone) {
        glBindTextureUnit(3, m.dir_lut.id());
        glBindSampler(3, 0);
        glProgramUniform1f(prog->id(), prog->uniform("u_cone_cos"),
                           float(std::cos(params.cone_half_angle_deg * M_PI / 180.0)));
      }
      break;
    case KernelType::Grid: {
      // Default: the octree (kernel_grid_tree.comp); the hashed grid where
      // asked for, or where the tree exceeds the driver's texel limit.
      if (!params.grid_naive && params.grid_cell_fraction == 0.0f &&
          m.build_tree(fb, view, params, uint32_t(qw.size()), uint32_t(ew.size()))) {
        glFinish();
        m.stats.build_ms = ms_since(t0);
        m.stats.grid_octree = true;
        prog = &m.grid_tree;
        glProgramUniform1ui(prog->id(), prog->uniform("u_tree_links"), 2u * m.tree_nodes);
        glProgramUniform1ui(prog->id(), prog->uniform("u_tree_entries"), 3u * m.tree_nodes);
        glBindTextureUnit(6, m.tree_view.id());
        glBindSampler(6, 0);
        break;
      }
      float fraction = params.grid_naive ? 1.0f
                       : params.grid_cell_fraction > 0.0f ? params.grid_cell_fraction
                                                          : kDefaultCellFraction;
      float cell = params.radius_m * fraction;
      uint32_t buckets = m.build_grid(fb, view, params, cell, uint32_t(qw.size()), uint32_t(ew.size()));
      glFinish();
      m.stats.build_ms = ms_since(t0);
      prog = &(params.grid_naive ? m.grid_naive : m.grid).pick(m.pool_textures);
      m.set_grid_uniforms(*prog, cell, buckets);
      if (!params.grid_naive) {
        if (!m.grid_order || m.grid_order_radius != params.radius_m || m.grid_order_cell != cell) {
          std::vector<int32_t> order = grid_order_table(params.radius_m, cell);
          m.grid_order = gl::make_buffer(GLsizeiptr(order.size() * 4), order.data());
          m.grid_order_count = uint32_t(order.size() / 4);
          m.grid_order_radius = params.radius_m;
          m.grid_order_cell = cell;
        }
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 14, m.grid_order.id());
        glProgramUniform1ui(prog->id(), prog->uniform("u_order_count"), m.grid_order_count);
      }
      glProgramUniform1ui(prog->id(), prog->uniform("u_env_mask"), env_mask);
      m.bind_grid();
      break;
    }
  }
  m.set_common(*prog, fb, view, params, combine, uint32_t(qw.size()), uint32_t(ew.size()));
  m.stats.passes = m.dispatch_passes(*prog, view.width, view.height);
  glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
  glFinish();
  const bool subpixel = params.subpixel && (params.kernel == KernelType::ExactImage || params.kernel == KernelType::Grid);
  m.finish_witness(fb, view, params, subpixel, uint32_t(qw.size()), uint32_t(ew.size()));
  glFinish();
  m.stats.ms = ms_since(t0);

  // Colour map (not part of the kernel time).
  m.set_common(m.colormap, fb, view, params, false, uint32_t(qw.size()), uint32_t(ew.size()));
  glProgramUniform1f(m.colormap.id(), m.colormap.uniform("u_threshold"), params.threshold_m);
  glBindImageTexture(2, m.color.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
  m.colormap.use();
  Impl::dispatch_pixels(view.width, view.height);
  glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);
  for (GLuint u = 0; u < 4; ++u) glBindSampler(u, 0);
  glUseProgram(0);
  gl::check_error("DistanceKernels::run");

  const uint64_t frame_samples = sampled ? uint64_t(params.samples) : 1u;
  if (combine) {
    m.stats.accumulated_samples += frame_samples;
    m.stats.frames_accumulated += 1;
  } else {
    m.stats.accumulated_samples = frame_samples;
    m.stats.frames_accumulated = 1;
  }
  m.have_previous = true;
}

// ---------------------------------------------------------------------------
// [SECTION] read-backs
// ---------------------------------------------------------------------------

const gl::Texture& DistanceKernels::distance() const { return impl_->distance; }
const gl::Texture& DistanceKernels::nearest_id() const { return impl_->nearest_id; }
const gl::Texture& DistanceKernels::color() const { return impl_->color; }
const gl::Texture& DistanceKernels::nearest_point() const { return impl_->witness; }
const KernelStats& DistanceKernels::stats() const { return impl_->stats; }
uint32_t DistanceKernels::iteration_budget() const { return impl_->budget; }
void DistanceKernels::set_texture_buffer_limit(uint64_t texels) {
  GLint driver = 0;
  glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &driver);
  impl_->max_texture_buffer_texels = GLint(std::min<uint64_t>(texels, uint64_t(driver)));
}
void DistanceKernels::set_iteration_budget(uint32_t iterations) {
  if (iterations < 1 || iterations > 60000)
    throw std::invalid_argument("DistanceKernels::set_iteration_budget: must be 1..60000");
  impl_->budget = iterations;
}

namespace {
template <class T>
std::vector<T> read_texture(const gl::Texture& t, int w, int h, int channels, GLenum format, GLenum type) {
  if (!t) throw std::logic_error("DistanceKernels: read before the first run()");
  std::vector<T> out(size_t(w) * h * channels);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glGetTextureImage(t.id(), 0, format, type, GLsizei(out.size() * sizeof(T)), out.data());
  gl::check_error("DistanceKernels: read-back");
  return out;
}
}  // namespace

std::vector<float> DistanceKernels::read_distance() const {
  return read_texture<float>(impl_->distance, impl_->out_w, impl_->out_h, 1, GL_RED, GL_FLOAT);
}
std::vector<uint32_t> DistanceKernels::read_nearest_id() const {
  return read_texture<uint32_t>(impl_->nearest_id, impl_->out_w, impl_->out_h, 1, GL_RED_INTEGER, GL_UNSIGNED_INT);
}
std::vector<glm::vec3> DistanceKernels::read_nearest_point() const {
  std::vector<float> v = read_texture<float>(impl_->witness, impl_->out_w, impl_->out_h, 4, GL_RGBA, GL_FLOAT);
  std::vector<glm::vec3> out(v.size() / 4);
  for (size_t i = 0; i < out.size(); ++i) out[i] = glm::vec3(v[4 * i], v[4 * i + 1], v[4 * i + 2]);
  return out;
}
std::vector<uint8_t> DistanceKernels::read_color() const {
  return read_texture<uint8_t>(impl_->color, impl_->out_w, impl_->out_h, 4, GL_RGBA, GL_UNSIGNED_BYTE);
}

}  // namespace ssdf
