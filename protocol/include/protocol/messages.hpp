// protocol/messages.hpp — the messages of docs/architecture.md §7 as plain C++ structs, and
// their encoding to / decoding from frames.
//
// encode_*() builds a complete frame (header + FlatBuffers payload + blobs).
// decode_*() takes a Frame from FrameDecoder and returns the struct or a
// typed ProtocolError: it runs flatbuffers::Verifier on the payload first
// (VerifierFailed), then checks every value against `Limits` (InvalidValue:
// finite camera, resolution/samples in range, list lengths bounded). Checks
// that need the scene (known object ids) are the server's (UnknownObject).
//
// Units: metres, degrees for fov, milliseconds for times; images row 0 = top.
#pragma once

#include <protocol/errors.hpp>
#include <protocol/frame.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <variant>
#include <vector>

namespace protocol {

// Limits a decoder enforces on values (the server passes its flags).
struct Limits {
  int max_width = 4096;             // pixels
  int max_height = 4096;
  int max_samples = 4096;           // per pixel per frame
  int max_frames = 64;              // refinement frames in one request
  int max_guard_px = 256;
  size_t max_id_list = 65536;       // query/environment set entries
  size_t max_points = 1u << 20;     // point query points
  uint32_t max_clearance_pairs = 1u << 20;  // ClearanceRequest::max_pairs
};

// Bits of RenderRequest::outputs / RenderResult::outputs.
// Bits 8.. are the per-pixel truth of the view (protocol version 2, carried
// in the blob table; a version-1 session asking for them gets InvalidValue).
enum Output : uint32_t {
  kOutDistance = 1u,
  kOutNearestId = 2u,
  kOutColor = 4u,
  kOutAll = 7u,          // the version-1 outputs
  kOutVisibleId = 8u,    // A(x)
  kOutDepth = 16u,       // linear view depth of the visible surface
  kOutWitness = 32u,     // world point on the nearest other object
  kOutErrorBound = 64u,  // per-pixel bound: how far above the truth d(x) may be
  kOutTruth = kOutVisibleId | kOutDepth | kOutWitness,
  kOutKnown = 127u,
};

using Vec3 = std::array<float, 3>;

struct Hello {
  uint16_t min_version = kProtocolVersion;
  uint16_t max_version = kProtocolVersion;
  std::string token;
  std::string client_name;
};

struct Welcome {
  uint16_t version = kProtocolVersion;
  std::string server_name;
  uint64_t session_id = 0;
  int max_width = 0, max_height = 0, max_samples = 0;
  uint32_t max_frame_bytes = 0;
  int max_queued = 0;
};

struct ObjectEntry {
  uint32_t id = 0;
  std::string name;
  std::string kind;                 // static | dynamic | deformable
  uint64_t triangles = 0;
  Vec3 bounds_min{}, bounds_max{};   // world, at rest
  std::array<float, 16> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // object -> world at rest, column-major
  std::string source_id{};          // IFC GlobalId, STEP product path ("" = unknown; docs/architecture.md §6)
  std::string source_class{};       // IfcWall, STEP solid, ...
  std::string source_path{};        // site/building/storey, parent assembly
};

struct CameraMsg {                  // docs/architecture.md §2 camera
  Vec3 position{0, 0, 5}, target{0, 0, 0}, up{0, 1, 0};
  float fov_y_deg = 60.0f;
  float near = 0.05f, far = 1000.0f;
  int width = 400, height = 400;
};

struct SceneInfo {
  std::vector<ObjectEntry> objects;
  uint32_t chunks = 0;
  uint64_t triangles = 0;
  Vec3 bounds_min{}, bounds_max{};
  std::string scene_dir;
  std::string source_format;        // "IFC4", "STEP AP214"; "" for mesh formats
  std::string up_axis_conversion = "none";  // none | z_up_to_y_up
  float tessellation_error_m = 0.0f;
  // A camera a client can start from (docs/architecture.md §7): the
  // package's cameras/default.json ("package"), else a view framing the
  // scene bounds ("bounds"); "" = an older server sent none.
  CameraMsg default_camera{};
  std::string default_camera_source{};
};

struct RenderRequest {
  CameraMsg camera;
  std::string kernel = "grid";      // random halton exact-image grid directed xray xray-back groundtruth (Embree)
  int samples = 128;
  float radius_m = 1.0f;
  std::vector<uint32_t> query_set, environment_set;
  uint32_t outputs = kOutAll;
  bool refine = false;
  bool progressive = false;
  uint32_t deadline_ms = 0;         // 0 = none
  std::string abuffer;              // "" = server default, else stencil | list | two-pass
  int frames = 1;
  int guard_px = 0;
  float threshold_m = 0.0f;
  bool directed_cone = false;
  float cone_half_angle_deg = 30.0f;
  bool subpixel = true;             // exact-image / grid: sub-pixel surface refinement
  std::string capture;              // "" = server default, else raster | rays | auto
};

struct RenderResult {
  int width = 0, height = 0, color_height = 0;
  bool complete = true;
  bool refined = false;
  int frames_accumulated = 0;
  uint64_t accumulated_samples = 0;
  double queue_ms = 0.0, render_ms = 0.0;
  std::string stats_json;
  uint32_t outputs = 0;
  std::vector<float> distance;      // width*height, row 0 = top (if kOutDistance)
  std::vector<uint32_t> nearest_id; // width*height (if kOutNearestId)
  std::vector<uint8_t> color_png;   // PNG bytes (if kOutColor)
  std::vector<uint32_t> visible_id; // width*height (if kOutVisibleId)
  std::vector<float> depth;         // width*height (if kOutDepth)
  std::vector<float> witness;       // 3*width*height, xyz per pixel (if kOutWitness)
  std::vector<float> error_bound;   // width*height (if kOutErrorBound)
  float error_bound_m = -1.0f;      // bound over the image's finite pixels; -1 = not stated
};

struct SetObjectTransform {
  uint32_t object_id = 0;
  std::array<float, 16> matrix{};   // column-major, object -> world: affine (last row 0 0 0 1), invertible
  bool reset = false;               // true: no matrix on the wire; the object returns to the scene's own pose
};

struct SetAnimationTime {
  double time_s = 0.0;
};

struct PointQuery {
  std::vector<Vec3> points;         // world space
  float max_distance_m = std::numeric_limits<float>::infinity();
  uint32_t exclude_object = 0;
  std::vector<uint32_t> environment_set;
};

struct PointQueryResult {
  std::vector<float> distance;      // +inf: nothing within max_distance
  std::vector<uint32_t> object_id;  // 0 = none
  std::vector<Vec3> closest;        // world space
};

struct Cancel {
  uint64_t target_request_id = 0;
};

struct CancelResult {
  uint64_t target_request_id = 0;
  bool cancelled = false;
};

// One of the server's memory budgets and what it holds now.
struct MemoryBudget {
  std::string name;          // "gpu" | "chunk_cache" | "ray_bvh" | "clearance_cache"
  uint64_t budget_bytes = 0;
  uint64_t used_bytes = 0;
  std::string source;        // where the budget came from
  bool operator==(const MemoryBudget&) const = default;
};

struct Stats {
  int sessions = 0;
  uint64_t sessions_total = 0;
  int queue_depth = 0;
  uint64_t renders = 0;
  double frame_ms_last = 0, frame_ms_mean = 0, frame_ms_max = 0;
  uint64_t resident_bytes = 0;  // process RSS
  double uptime_s = 0;
  std::string json;
  std::vector<MemoryBudget> budgets;  // empty from a server that has none (or predates them)
  uint64_t memory_limit_bytes = 0;    // 0 = unknown
  std::string memory_limit_source;
};

// Model-wide clearance analysis (docs/architecture.md §10).
struct ClearanceRequest {
  float threshold_m = 0.05f;
  float touching_m = 0.0f;
  std::vector<uint32_t> set_a, set_b;  // both empty: all vs all; one: it vs everything; both: a vs b
  bool include_touching = true;
  uint32_t max_pairs = 100000;
};

struct ClearanceProgress {
  uint64_t chunk_pairs_done = 0, chunk_pairs_total = 0;
  uint64_t chunks_decoded = 0;
  uint64_t pairs_found = 0;
  double elapsed_ms = 0.0;
};

enum class ClearanceKind : uint8_t { Clearance = 0, Touching = 1, Hard = 2 };
const char* to_string(ClearanceKind kind);

struct ClearancePairMsg {
  uint32_t a = 0, b = 0;            // a < b
  float distance_m = 0.0f;
  Vec3 witness_a{}, witness_b{};    // on a, on b (world)
  ClearanceKind kind = ClearanceKind::Clearance;
};

struct ClearanceResult {
  float threshold_m = 0.0f, touching_m = 0.0f;
  std::vector<ClearancePairMsg> pairs;  // by distance
  bool complete = true;
  bool cancelled = false;
  float error_bound_m = 0.0f;
  std::string stats_json;
};

struct SceneInfoRequest {};
struct StatsRequest {};
struct Ack {};

// ---- encoding (always succeeds) --------------------------------------------
std::vector<uint8_t> encode(uint64_t request_id, const Hello& m);
std::vector<uint8_t> encode(uint64_t request_id, const Welcome& m);
std::vector<uint8_t> encode(uint64_t request_id, const ProtocolError& m);
std::vector<uint8_t> encode(uint64_t request_id, const SceneInfoRequest& m);
std::vector<uint8_t> encode(uint64_t request_id, const SceneInfo& m);
std::vector<uint8_t> encode(uint64_t request_id, const RenderRequest& m);
// Blobs are taken from the vectors selected by m.outputs.
std::vector<uint8_t> encode(uint64_t request_id, const RenderResult& m);
std::vector<uint8_t> encode(uint64_t request_id, const SetObjectTransform& m);
std::vector<uint8_t> encode(uint64_t request_id, const SetAnimationTime& m);
std::vector<uint8_t> encode(uint64_t request_id, const Ack& m);
std::vector<uint8_t> encode(uint64_t request_id, const PointQuery& m);
std::vector<uint8_t> encode(uint64_t request_id, const PointQueryResult& m);
std::vector<uint8_t> encode(uint64_t request_id, const Cancel& m);
std::vector<uint8_t> encode(uint64_t request_id, const CancelResult& m);
std::vector<uint8_t> encode(uint64_t request_id, const StatsRequest& m);
std::vector<uint8_t> encode(uint64_t request_id, const Stats& m);
std::vector<uint8_t> encode(uint64_t request_id, const ClearanceRequest& m);
std::vector<uint8_t> encode(uint64_t request_id, const ClearanceProgress& m);
std::vector<uint8_t> encode(uint64_t request_id, const ClearanceResult& m);

// ---- decoding (never trusts the frame) ------------------------------------
// A decoded message: the struct, or the error to send back.
template <class T>
struct Decoded {
  std::variant<T, ProtocolError> v;
  bool ok() const { return v.index() == 0; }
  const T& value() const { return std::get<0>(v); }
  T& value() { return std::get<0>(v); }
  const ProtocolError& error() const { return std::get<1>(v); }
};

Decoded<Hello> decode_hello(const Frame& f, const Limits& limits = {});
Decoded<Welcome> decode_welcome(const Frame& f, const Limits& limits = {});
Decoded<ProtocolError> decode_error(const Frame& f, const Limits& limits = {});
Decoded<SceneInfoRequest> decode_scene_info_request(const Frame& f, const Limits& limits = {});
Decoded<SceneInfo> decode_scene_info(const Frame& f, const Limits& limits = {});
Decoded<RenderRequest> decode_render_request(const Frame& f, const Limits& limits = {});
Decoded<RenderResult> decode_render_result(const Frame& f, const Limits& limits = {});
Decoded<SetObjectTransform> decode_set_object_transform(const Frame& f, const Limits& limits = {});
Decoded<SetAnimationTime> decode_set_animation_time(const Frame& f, const Limits& limits = {});
Decoded<Ack> decode_ack(const Frame& f, const Limits& limits = {});
Decoded<PointQuery> decode_point_query(const Frame& f, const Limits& limits = {});
Decoded<PointQueryResult> decode_point_query_result(const Frame& f, const Limits& limits = {});
Decoded<Cancel> decode_cancel(const Frame& f, const Limits& limits = {});
Decoded<CancelResult> decode_cancel_result(const Frame& f, const Limits& limits = {});
Decoded<StatsRequest> decode_stats_request(const Frame& f, const Limits& limits = {});
Decoded<Stats> decode_stats(const Frame& f, const Limits& limits = {});
Decoded<ClearanceRequest> decode_clearance_request(const Frame& f, const Limits& limits = {});
Decoded<ClearanceProgress> decode_clearance_progress(const Frame& f, const Limits& limits = {});
Decoded<ClearanceResult> decode_clearance_result(const Frame& f, const Limits& limits = {});

// Known kernel / A-buffer names (validated by decode_render_request).
bool is_known_kernel(const std::string& name);
bool is_known_abuffer(const std::string& name);  // "" included
bool is_known_capture(const std::string& name);  // "" included

// Validates a camera: finite vectors, position != target, up not parallel to
// the view direction, 0 < fov < 180, 0 < near < far, 1 <= width/height <= max.
// Returns ErrorCode::None or InvalidValue with the field in the message.
ProtocolError validate_camera(const CameraMsg& camera, const Limits& limits);

// Decodes any frame by its header type (used by the fuzz targets to drive
// every verifier). Returns None for a valid message.
ProtocolError decode_any(const Frame& f, const Limits& limits = {});

}  // namespace protocol
