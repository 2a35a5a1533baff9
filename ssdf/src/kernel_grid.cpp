// kernel_grid.cpp — the grid kernel's hashed cell grid (kernels_internal.hpp;
// shaders/kernel_grid_build.comp, kernel_grid.comp): count -> prefix sum ->
// scatter + summarise, and the entry storage the octree shares.
#include "kernels_internal.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>

namespace ssdf {

using namespace detail;

namespace {

uint32_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return uint32_t(std::min<uint64_t>(p, 1u << 31));
}

// Id slots per bucket: kGridSlots (ssdf/shader_interface.hpp; kSlots in
// kernel_grid_common.glsl) = 4. Measured by a CPU replay of the kernel on
// the 400^2 factory buffer (0.5 M fragments, D/4 cells): with 2^19 buckets
// 4 slots read 2552 entries per pixel, 16 read 2383 — the bucket count
// matters, the slots barely, and 4 slots take a quarter of the memory and
// clearing.
static_assert(kGridSlots == 4);

// The grid's visiting order: every cell offset (dx, dy, dz) around p's cell
// whose lower bound — the least distance from any point of p's cell to any
// point of the offset cell, cell * |max(|d| - 1, 0)| — is within D, sorted
// by that bound (kernel_grid.comp walks it and stops at the first bound
// beyond its best distance). Compared with the Chebyshev shells of the cube
// it replaces, a pixel with nothing within D visits ~half the cells (667 of
// 1331 at D/4) and no integer division decodes the cell.
std::vector<GridOrderEntry> grid_order_table(float radius, float cell) {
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
  std::vector<GridOrderEntry> out;
  out.reserve(v.size());
  for (const Offset& o : v) {
    // Rounded down so the bound stays a bound (the shader also subtracts a slack).
    float lb = std::nextafter(float(o.lb * cell), 0.0f);
    out.push_back({o.d[0], o.d[1], o.d[2], std::bit_cast<int32_t>(std::max(lb, 0.0f))});
  }
  return out;
}

}  // namespace

void DistanceKernels::Impl::ensure_grid(uint32_t buckets, uint64_t entries) {
  ensure_entries(entries);
  if (buckets > grid_buckets_cap) {
    grid_offsets = gl::make_buffer(GLsizeiptr(buckets * kGridSlots + 1) * 4, nullptr);
    grid_meta_buf = gl::make_buffer(GLsizeiptr(buckets) * GLsizeiptr(sizeof(GridMeta)), nullptr);
    grid_slots = gl::make_buffer(GLsizeiptr(buckets * kGridSlots) * GLsizeiptr(sizeof(GridSlot)), nullptr);
    grid_buckets_cap = buckets;
  }
}

void DistanceKernels::Impl::ensure_entries(uint64_t entries) {
  if (entries > entries_cap || entries_per_binding == 0) {
    uint32_t per = 1;
    while (uint64_t(per) * 2 * sizeof(GridEntry) <= uint64_t(max_block_bytes) && per < (1u << 30)) per *= 2;
    uint64_t bindings = std::max<uint64_t>(1, (entries + per - 1) / per);
    if (bindings > uint64_t(kGridEntryBindings))
      throw std::runtime_error("grid: " + std::to_string(entries) + " fragments need " + std::to_string(bindings) +
                               " SSBOs of " + std::to_string(per) + " entries, more than " +
                               std::to_string(kGridEntryBindings));
    // Leave headroom so a slowly growing scene does not re-allocate each frame.
    uint64_t cap = std::min<uint64_t>(uint64_t(per) * bindings, std::max<uint64_t>(entries + entries / 8, 1024));
    for (gl::Buffer& e : grid_entries) e.reset();
    for (uint64_t b = 0; b < bindings; ++b) {
      uint64_t n = std::min<uint64_t>(per, cap - b * per);
      grid_entries[b] = gl::make_buffer(GLsizeiptr(std::max<uint64_t>(n, 1) * sizeof(GridEntry)), nullptr);
    }
    entries_per_binding = per;
    entry_bindings = int(bindings);
    entries_cap = cap;
  }
}

void DistanceKernels::Impl::bind_grid() const {
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingGridSlots, grid_slots.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingGridOffsets, grid_offsets.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingGridMeta, grid_meta_buf.id());
  bind_grid_entries();
}

void DistanceKernels::Impl::set_grid_uniforms(const gl::Program& p, float cell, uint32_t buckets) const {
  glProgramUniform1f(p.id(), p.uniform("u_cell"), cell);
  glProgramUniform1ui(p.id(), p.uniform("u_hash_mask"), buckets - 1);
  glProgramUniform1ui(p.id(), p.uniform("u_entry_shift"), uint32_t(std::countr_zero(entries_per_binding)));
  glProgramUniform1ui(p.id(), p.uniform("u_buckets"), buckets);
}

// Bins every fragment of the buffer. Returns the bucket count used.
uint32_t DistanceKernels::Impl::build_grid(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params,
                                           float cell, uint32_t query_words, uint32_t env_words) {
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
  glClearNamedBufferSubData(grid_meta_buf.id(), GL_RGBA32UI, 0, GLsizeiptr(buckets) * GLsizeiptr(sizeof(GridMeta)),
                            GL_RGBA_INTEGER, GL_UNSIGNED_INT, meta_init);
  glClearNamedBufferSubData(grid_slots.id(), GL_RGBA32UI, 0,
                            GLsizeiptr(buckets * kGridSlots) * GLsizeiptr(sizeof(GridSlot)), GL_RGBA_INTEGER,
                            GL_UNSIGNED_INT, meta_init);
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
  // The scan binds its buffers over the grid's (bind_grid() below restores
  // them); no status words to track: any buffer backs that binding.
  prefix_sum.run(grid_offsets.id(), uint64_t(buckets) * kGridSlots + 1, false, dummy.id());
  bind_grid();
  scatter.use();
  dispatch_pixels(view.buffer_width(), view.buffer_height());
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  return buckets;
}

// Copies n entries between grid_entries (split over bindings) and `v`.
void DistanceKernels::Impl::transfer_entries(std::vector<std::array<float, 4>>& v, uint64_t n,
                                             bool upload) const {
  for (int b = 0; b < entry_bindings; ++b) {
    uint64_t first = uint64_t(b) * entries_per_binding;
    if (first >= n) break;
    uint64_t cnt = std::min<uint64_t>(entries_per_binding, n - first);
    if (upload)
      glNamedBufferSubData(grid_entries[b].id(), 0, GLsizeiptr(cnt * sizeof(GridEntry)), v.data() + first);
    else
      glGetNamedBufferSubData(grid_entries[b].id(), 0, GLsizeiptr(cnt * sizeof(GridEntry)), v.data() + first);
  }
}


void DistanceKernels::Impl::bind_grid_entries() const {
  for (int b = 0; b < kGridEntryBindings; ++b)
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBindingGridEntries0 + GLuint(b),
                     (b < entry_bindings ? grid_entries[b] : grid_entries[0]).id());
}

void DistanceKernels::Impl::ensure_grid_order(float radius, float cell) {
  if (grid_order && grid_order_radius == radius && grid_order_cell == cell) return;
  std::vector<GridOrderEntry> order = grid_order_table(radius, cell);
  grid_order = gl::make_buffer(GLsizeiptr(order.size() * sizeof(GridOrderEntry)), order.data());
  grid_order_count = uint32_t(order.size());
  grid_order_radius = radius;
  grid_order_cell = cell;
}

}  // namespace ssdf
