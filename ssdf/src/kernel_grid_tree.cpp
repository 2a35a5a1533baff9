// kernel_grid_tree.cpp — the GPU side of the grid kernel's octree
// (kernels_internal.hpp; shaders/kernel_grid_tree.comp): the points out,
// the texels in. The CPU builder is grid_octree.cpp (ssdf/grid_octree.hpp).
#include "kernels_internal.hpp"

#include <ssdf/grid_octree.hpp>

#include <algorithm>
#include <bit>

namespace ssdf {

// The octree of kernel_grid_tree.comp: the GPU writes every fragment's
// point (the same frag_point() as exact-image, so distances match bit for
// bit), the CPU sorts them into an octree (build_grid_octree) and uploads nodes
// and leaf-ordered points. Why the CPU: a GPU radix sort is several passes
// of scans on llvmpipe; the CPU sort of 0.5 M keys takes tens of ms here.
// False if the tree would not fit the driver's texture-buffer limit (the
// caller then uses the hashed grid, exact too).
bool DistanceKernels::Impl::build_tree(const FragmentBuffer& fb, const ViewParams& view, const KernelParams& params,
                                       uint32_t query_words, uint32_t env_words) {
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
  std::vector<OctreeNode> nodes = build_grid_octree(tree_points, tree_sorted, params.environment_set);
  std::vector<std::array<uint32_t, 4>> texels = pack_grid_octree(nodes, tree_sorted);
  if (texels.size() > uint64_t(max_texture_buffer_texels)) return false;
  const size_t bytes = texels.size() * sizeof(OctreeTexel);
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

}  // namespace ssdf
