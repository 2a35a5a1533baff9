#include <vgr/render_outputs.hpp>

#include <vgr/format/png.hpp>
#include <vgr/format/render_files.hpp>

namespace vgr {

void write_render_outputs(const std::filesystem::path& dir, const RenderResult& r) {
  const std::vector<uint8_t> png = encode_png(r.color, r.width, r.color_height);
  write_render_files(dir, RenderFiles{.width = r.width,
                                      .height = r.height,
                                      .distance = r.distance,
                                      .nearest_id = r.nearest_id,
                                      .color_png = png,
                                      .stats_json = r.stats_json});
}

}  // namespace vgr
