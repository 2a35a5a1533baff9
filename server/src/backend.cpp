// RenderBackend's default start-up probe (see backend.hpp).
#include <server/backend.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace server {

void RenderBackend::probe() {
  const protocol::SceneInfo& info = scene_info();
  // The smallest object with triangles: a real render (its chunks are culled,
  // streamed, decoded, drawn, and a kernel runs) that stays cheap on a scene
  // of any size, because the frustum is fitted to that one object's bounds.
  // Static objects first: their rest bounds are where they are at time 0.
  const protocol::ObjectEntry* pick = nullptr;
  auto better = [&](const protocol::ObjectEntry& o) {
    if (o.triangles == 0) return false;
    if (!pick) return true;
    const bool s = o.kind == "static", ps = pick->kind == "static";
    return s != ps ? s : o.triangles < pick->triangles;
  };
  for (const protocol::ObjectEntry& o : info.objects)
    if (better(o)) pick = &o;
  if (!pick) throw std::runtime_error("probe: the scene has no object with triangles");
  protocol::Vec3 c{}, half{};
  for (int i = 0; i < 3; ++i) {
    c[i] = 0.5f * (pick->bounds_min[i] + pick->bounds_max[i]);
    half[i] = 0.5f * (pick->bounds_max[i] - pick->bounds_min[i]);
  }
  const float r = std::max(1e-3f, std::sqrt(half[0] * half[0] + half[1] * half[1] + half[2] * half[2]));
  protocol::RenderRequest req;
  req.camera.target = c;
  // Off the axes, so that a flat object is not seen edge-on.
  req.camera.position = {c[0] + 1.2f * r, c[1] + 1.5f * r, c[2] + 2.0f * r};
  req.camera.up = {0, 1, 0};
  req.camera.near = 0.5f * r;
  req.camera.far = 6.0f * r;
  req.camera.width = req.camera.height = 8;
  req.kernel = "grid";
  req.radius_m = 0.1f * r;
  req.outputs = protocol::kOutAll;
  const BackendImage img = render(req, SessionScene{}, 0, 0.0);
  const size_t n = 64;
  if (img.width != 8 || img.height != 8 || img.distance.size() != n || img.nearest_id.size() != n)
    throw std::runtime_error("probe: the renderer returned an image of the wrong size");
  if (!img.complete) throw std::runtime_error("probe: the frame of object " + std::to_string(pick->id) +
                                              " (" + pick->name + ") is incomplete");
}

}  // namespace server
