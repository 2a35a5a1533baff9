#include <vgr/render_outputs.hpp>

#include <protocol/npy.hpp>
#include <ssdf/image_io.hpp>

#include <fstream>

namespace vgr {

void write_render_outputs(const std::filesystem::path& dir, const RenderResult& r) {
  std::filesystem::create_directories(dir);
  protocol::npy::write(dir / "distance.npy", r.distance, r.height, r.width);
  protocol::npy::write(dir / "nearest_id.npy", r.nearest_id, r.height, r.width);
  ssdf::write_png(dir / "color.png", r.color, r.width, r.color_height);
  std::ofstream stats(dir / "stats.json");
  stats << r.stats_json << "\n";
  if (!stats) throw std::runtime_error((dir / "stats.json").string() + ": write failed");
}

}  // namespace vgr
