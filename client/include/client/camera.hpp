// client/camera.hpp — the camera of docs/architecture.md §2 on the client side: its JSON
// form, the ray of a pixel, and camera paths for fly-throughs (docs/architecture.md §9).
//
// Conventions match ssdf/camera.hpp (which client cannot link): OpenGL view
// space, camera looks down -Z; pixel (x, y) of an output image has row 0 at
// the top and its centre at ndc = ((x + 0.5) / W * 2 - 1, 1 - (y + 0.5) / H * 2).
#pragma once

#include <protocol/messages.hpp>

#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace client {

// Parses {"position":[x,y,z],"target":[x,y,z],"up":[0,1,0],"fov_y_deg":60,
// "near":0.05,"far":1000,"width":400,"height":400} (up, fov, near, far, width,
// height optional; an object wrapped as {"camera":{...}} is accepted). Throws
// Error(Usage) naming `where` and the field: "cam.json: camera.near: must be > 0".
protocol::CameraMsg camera_from_json(const std::string& text, const std::string& where = "camera");
protocol::CameraMsg load_camera(const std::filesystem::path& path);
std::string camera_to_json(const protocol::CameraMsg& camera);

// World-space point of output pixel (x, y) at linear view depth z is
// origin + z * dir (dir has view-space z component -1, so |dir| >= 1).
struct PixelRay {
  protocol::Vec3 origin{}, dir{};
};
PixelRay pixel_ray(const protocol::CameraMsg& camera, float x, float y);

// One frame of a camera path: the camera, the scene's animation time and the
// rigid poses of the objects the path moves.
struct PathFrame {
  protocol::CameraMsg camera;
  double time = 0.0;      // seconds (SetAnimationTime)
  bool has_time = false;  // explicit lists may leave it out
  // object id -> object->world, column-major (SetObjectTransform). An object
  // not listed in a frame is in the scene's own pose in that frame.
  std::map<uint32_t, std::array<float, 16>> objects;
};

// A path file (docs/architecture.md §9) is either an explicit list
//   {"frames":[{"camera":{...},"time":0.0}, ...]}
// or keyframes
//   {"fps":30,"keyframes":[{"t":0.0,"camera":{...}}, ...]}
// sampled at t0, t0 + 1/fps, ... <= t_last: positions by a Catmull-Rom
// spline over the keyframe times (Hermite form with tangents
// (p[i+1] - p[i-1]) / (t[i+1] - t[i-1]), one-sided at the ends; Catmull &
// Rom 1974), orientations (view direction + up) by quaternion slerp (Shoemake
// 1985), target distance, fov, near and far linearly; width/height from the
// first keyframe. Object poses: a frame or keyframe may carry
//   "objects":[{"id":2,"translation":[x,y,z],"rotation":[w,x,y,z]}, ...]
// (rotation optional, a unit quaternion, object -> world; explicit frames may
// give "matrix":[16 floats, column-major] instead). In keyframes every listed
// object must appear in every keyframe; its translation is interpolated
// linearly and its rotation by slerp. Throws Error(Usage) naming the file and
// the field at fault.
std::vector<PathFrame> parse_path(const std::string& text, const std::string& where);
std::vector<PathFrame> load_path(const std::filesystem::path& path);

}  // namespace client
