// Messages <-> FlatBuffers frames. Every decode verifies first
// (flatbuffers::Verifier), then validates values; nothing here asserts on
// peer bytes (CONTRIBUTING.md).
#include <protocol/messages.hpp>

#include "ssdf_generated.h"

#include <flatbuffers/flatbuffers.h>

#include <bit>
#include <cmath>
#include <cstring>

namespace protocol {

namespace fb = flatbuffers;
namespace w = ssdf::wire;

namespace {

// ---- helpers ---------------------------------------------------------------
std::vector<uint8_t> finish(fb::FlatBufferBuilder& b, MessageType type, uint64_t id,
                            std::span<const std::span<const uint8_t>> blobs = {}) {
  return encode_frame(type, id, std::span<const uint8_t>(b.GetBufferPointer(), b.GetSize()), blobs);
}

w::Vec3 to_wire(const Vec3& v) { return w::Vec3(v[0], v[1], v[2]); }
Vec3 from_wire(const w::Vec3* v) { return v ? Vec3{v->x(), v->y(), v->z()} : Vec3{0, 0, 0}; }

ProtocolError invalid(std::string msg) { return ProtocolError{ErrorCode::InvalidValue, std::move(msg)}; }

// Verifies the payload as a T root and returns it, or an error. The header's
// type must match the decoder that was called (a caller bug otherwise, but a
// peer can trigger it through dispatch tables, so it is an error, not an assert).
template <class T>
std::variant<const T*, ProtocolError> verified(const Frame& f, MessageType expected) {
  if (f.type() != expected)
    return ProtocolError{ErrorCode::UnknownMessage, std::string("expected a ") + to_string(expected) + " frame, got " +
                                                        to_string(f.type())};
  if (f.payload.empty())
    return ProtocolError{ErrorCode::VerifierFailed, std::string(to_string(expected)) + ": empty payload"};
  // Depth and table-count limits bound the verifier's own work on hostile
  // input (FlatBuffers' defaults are 64 and 1,000,000).
  fb::Verifier v(f.payload.data(), f.payload.size(), /*max_depth=*/16, /*max_tables=*/1u << 20);
  if (!v.VerifyBuffer<T>(nullptr))
    return ProtocolError{ErrorCode::VerifierFailed,
                         std::string(to_string(expected)) + ": payload of " + std::to_string(f.payload.size()) +
                             " bytes fails the FlatBuffers verifier"};
  if (f.header.body_length() != f.payload.size() && !may_carry_blobs(expected))
    return ProtocolError{ErrorCode::InvalidValue, std::string(to_string(expected)) + ": unexpected blobs"};
  return fb::GetRoot<T>(f.payload.data());
}

template <class Out, class T>
bool unwrap(std::variant<const T*, ProtocolError>& r, Decoded<Out>& out, const T*& root) {
  if (r.index() == 1) {
    out.v.template emplace<1>(std::get<1>(r));
    return false;
  }
  root = std::get<0>(r);
  return true;
}

std::string str(const fb::String* s) { return s ? s->str() : std::string(); }

// Messages without fields (scene-info request, ack, stats request): only the
// frame type and a verifiable empty table matter.
template <class Create>
std::vector<uint8_t> encode_empty(uint64_t id, MessageType type, Create create) {
  fb::FlatBufferBuilder b(64);
  b.Finish(create(b));
  return finish(b, type, id);
}

template <class Wire, class Msg>
Decoded<Msg> decode_empty(const Frame& f, MessageType type) {
  Decoded<Msg> out;
  auto r = verified<Wire>(f, type);
  const Wire* h;
  if (!unwrap(r, out, h)) return out;
  out.v = Msg{};
  return out;
}

bool finite3(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

std::vector<uint32_t> ids(const fb::Vector<uint32_t>* v) {
  std::vector<uint32_t> out;
  if (v) out.assign(v->begin(), v->end());
  return out;
}

ProtocolError check_ids(const char* field, const std::vector<uint32_t>& v, const Limits& limits) {
  if (v.size() > limits.max_id_list)
    return invalid(std::string(field) + ": " + std::to_string(v.size()) + " ids exceed the limit of " +
                   std::to_string(limits.max_id_list));
  for (uint32_t id : v)
    if (id == 0) return invalid(std::string(field) + ": object id 0 is reserved for \"none\"");
  return {};
}

// Little-endian blobs <-> host arrays.
template <class T>
std::vector<uint8_t> to_le_bytes(const std::vector<T>& v) {
  static_assert(sizeof(T) == 4);
  std::vector<uint8_t> out(v.size() * 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (!v.empty()) std::memcpy(out.data(), v.data(), out.size());
  } else {
    for (size_t i = 0; i < v.size(); ++i) {
      uint32_t u;
      std::memcpy(&u, &v[i], 4);
      for (int k = 0; k < 4; ++k) out[4 * i + k] = uint8_t(u >> (8 * k));
    }
  }
  return out;
}
template <class T>
std::vector<T> from_le_bytes(const std::vector<uint8_t>& b) {
  static_assert(sizeof(T) == 4);
  std::vector<T> out(b.size() / 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (!out.empty()) std::memcpy(out.data(), b.data(), out.size() * 4);
  } else {
    for (size_t i = 0; i < out.size(); ++i) {
      uint32_t u = uint32_t(b[4 * i]) | uint32_t(b[4 * i + 1]) << 8 | uint32_t(b[4 * i + 2]) << 16 |
                   uint32_t(b[4 * i + 3]) << 24;
      std::memcpy(&out[i], &u, 4);
    }
  }
  return out;
}

}  // namespace

// ---- names -----------------------------------------------------------------
bool is_known_kernel(const std::string& k) {
  return k == "random" || k == "halton" || k == "exact-image" || k == "grid" || k == "directed" || k == "xray" ||
         k == "xray-back" || k == "groundtruth";
}
bool is_known_abuffer(const std::string& a) { return a.empty() || a == "stencil" || a == "list" || a == "two-pass"; }

ProtocolError validate_camera(const CameraMsg& c, const Limits& limits) {
  if (!finite3(c.position)) return invalid("camera.position: must be finite");
  if (!finite3(c.target)) return invalid("camera.target: must be finite");
  if (!finite3(c.up)) return invalid("camera.up: must be finite");
  const Vec3 d{c.target[0] - c.position[0], c.target[1] - c.position[1], c.target[2] - c.position[2]};
  const double dl = std::sqrt(double(d[0]) * d[0] + double(d[1]) * d[1] + double(d[2]) * d[2]);
  if (!(dl > 1e-9)) return invalid("camera.target: must differ from camera.position");
  const double ul = std::sqrt(double(c.up[0]) * c.up[0] + double(c.up[1]) * c.up[1] + double(c.up[2]) * c.up[2]);
  if (!(ul > 1e-9) || !std::isfinite(ul)) return invalid("camera.up: must be a non-zero vector");
  const double cx = double(d[1]) * c.up[2] - double(d[2]) * c.up[1];
  const double cy = double(d[2]) * c.up[0] - double(d[0]) * c.up[2];
  const double cz = double(d[0]) * c.up[1] - double(d[1]) * c.up[0];
  if (std::sqrt(cx * cx + cy * cy + cz * cz) <= 1e-6 * dl * ul)
    return invalid("camera.up: must not be parallel to the view direction");
  if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) return invalid("camera.fov_y_deg: must be in (0, 180)");
  if (!(std::isfinite(c.near) && c.near > 0.0f)) return invalid("camera.near: must be a positive number");
  if (!(std::isfinite(c.far) && c.far > c.near)) return invalid("camera.far: must be finite and > near");
  if (c.width < 1 || c.width > limits.max_width)
    return invalid("camera.width: " + std::to_string(c.width) + " is outside [1, " +
                   std::to_string(limits.max_width) + "]");
  if (c.height < 1 || c.height > limits.max_height)
    return invalid("camera.height: " + std::to_string(c.height) + " is outside [1, " +
                   std::to_string(limits.max_height) + "]");
  return {};
}

// ---- Hello / Welcome / Error -------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const Hello& m) {
  fb::FlatBufferBuilder b(256);
  auto tok = b.CreateString(m.token);
  auto name = b.CreateString(m.client_name);
  b.Finish(w::CreateHello(b, m.min_version, m.max_version, tok, name));
  return finish(b, MessageType::Hello, id);
}

Decoded<Hello> decode_hello(const Frame& f, const Limits&) {
  Decoded<Hello> out;
  auto r = verified<w::Hello>(f, MessageType::Hello);
  const w::Hello* h;
  if (!unwrap(r, out, h)) return out;
  Hello m;
  m.min_version = h->min_version();
  m.max_version = h->max_version();
  m.token = str(h->token());
  m.client_name = str(h->client_name());
  if (m.min_version == 0 || m.min_version > m.max_version)
    return {invalid("hello: version range [" + std::to_string(m.min_version) + ", " +
                    std::to_string(m.max_version) + "] is empty")};
  if (m.token.size() > 4096) return {invalid("hello.token: longer than 4096 bytes")};
  if (m.client_name.size() > 256) m.client_name.resize(256);
  out.v = std::move(m);
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const Welcome& m) {
  fb::FlatBufferBuilder b(256);
  auto name = b.CreateString(m.server_name);
  b.Finish(w::CreateWelcome(b, m.version, name, m.session_id, m.max_width, m.max_height, m.max_samples,
                            m.max_frame_bytes, m.max_queued));
  return finish(b, MessageType::Welcome, id);
}

Decoded<Welcome> decode_welcome(const Frame& f, const Limits&) {
  Decoded<Welcome> out;
  auto r = verified<w::Welcome>(f, MessageType::Welcome);
  const w::Welcome* h;
  if (!unwrap(r, out, h)) return out;
  Welcome m;
  m.version = h->version();
  m.server_name = str(h->server_name());
  m.session_id = h->session_id();
  m.max_width = h->max_width();
  m.max_height = h->max_height();
  m.max_samples = h->max_samples();
  m.max_frame_bytes = h->max_frame_bytes();
  m.max_queued = h->max_queued();
  out.v = std::move(m);
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const ProtocolError& m) {
  fb::FlatBufferBuilder b(256);
  auto msg = b.CreateString(m.message);
  b.Finish(w::CreateError(b, uint16_t(m.code), msg));
  return finish(b, MessageType::Error, id);
}

Decoded<ProtocolError> decode_error(const Frame& f, const Limits&) {
  Decoded<ProtocolError> out;
  auto r = verified<w::Error>(f, MessageType::Error);
  const w::Error* h;
  if (!unwrap(r, out, h)) return out;
  // Unknown codes from a newer peer are kept as numbers; the caller can print them.
  out.v.template emplace<0>(ProtocolError{ErrorCode(h->code()), str(h->message())});
  return out;
}

// ---- Scene info --------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const SceneInfoRequest&) {
  return encode_empty(id, MessageType::SceneInfoRequest, [](fb::FlatBufferBuilder& b) { return w::CreateSceneInfoRequest(b); });
}

Decoded<SceneInfoRequest> decode_scene_info_request(const Frame& f, const Limits&) {
  return decode_empty<w::SceneInfoRequest, SceneInfoRequest>(f, MessageType::SceneInfoRequest);
}

std::vector<uint8_t> encode(uint64_t id, const SceneInfo& m) {
  fb::FlatBufferBuilder b(1024);
  std::vector<fb::Offset<w::ObjectEntry>> objs;
  objs.reserve(m.objects.size());
  for (const ObjectEntry& o : m.objects) {
    auto name = b.CreateString(o.name);
    auto kind = b.CreateString(o.kind);
    w::Vec3 mn = to_wire(o.bounds_min), mx = to_wire(o.bounds_max);
    auto xf = b.CreateVector(o.transform.data(), o.transform.size());
    objs.push_back(w::CreateObjectEntry(b, o.id, name, kind, o.triangles, &mn, &mx, xf));
  }
  auto vec = b.CreateVector(objs);
  auto dir = b.CreateString(m.scene_dir);
  w::Vec3 mn = to_wire(m.bounds_min), mx = to_wire(m.bounds_max);
  b.Finish(w::CreateSceneInfo(b, vec, m.chunks, m.triangles, &mn, &mx, dir));
  return finish(b, MessageType::SceneInfo, id);
}

Decoded<SceneInfo> decode_scene_info(const Frame& f, const Limits&) {
  Decoded<SceneInfo> out;
  auto r = verified<w::SceneInfo>(f, MessageType::SceneInfo);
  const w::SceneInfo* h;
  if (!unwrap(r, out, h)) return out;
  SceneInfo m;
  if (h->objects())
    for (const w::ObjectEntry* o : *h->objects()) {
      if (!o) return {ProtocolError{ErrorCode::VerifierFailed, "scene_info: null object entry"}};
      ObjectEntry e{o->id(), str(o->name()), str(o->kind()), o->triangles(),
                    from_wire(o->bounds_min()), from_wire(o->bounds_max())};
      if (o->transform()) {  // absent (an older server): identity
        if (o->transform()->size() != 16)
          return {invalid("scene_info.objects.transform: needs 16 floats, got " +
                          std::to_string(o->transform()->size()))};
        for (size_t i = 0; i < 16; ++i) e.transform[i] = o->transform()->Get(fb::uoffset_t(i));
      }
      m.objects.push_back(std::move(e));
    }
  m.chunks = h->chunks();
  m.triangles = h->triangles();
  m.bounds_min = from_wire(h->bounds_min());
  m.bounds_max = from_wire(h->bounds_max());
  m.scene_dir = str(h->scene_dir());
  out.v = std::move(m);
  return out;
}

// ---- Render --------------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const RenderRequest& m) {
  fb::FlatBufferBuilder b(512);
  w::Vec3 pos = to_wire(m.camera.position), tgt = to_wire(m.camera.target), up = to_wire(m.camera.up);
  auto cam = w::CreateCamera(b, &pos, &tgt, &up, m.camera.fov_y_deg, m.camera.near, m.camera.far, m.camera.width,
                             m.camera.height);
  auto kernel = b.CreateString(m.kernel);
  auto q = b.CreateVector(m.query_set);
  auto e = b.CreateVector(m.environment_set);
  auto ab = b.CreateString(m.abuffer);
  b.Finish(w::CreateRenderRequest(b, cam, kernel, m.samples, m.radius_m, q, e, m.outputs, m.refine, m.progressive,
                                  m.deadline_ms, ab, m.frames, m.guard_px, m.threshold_m, m.directed_cone,
                                  m.cone_half_angle_deg, m.subpixel));
  return finish(b, MessageType::RenderRequest, id);
}

Decoded<RenderRequest> decode_render_request(const Frame& f, const Limits& limits) {
  Decoded<RenderRequest> out;
  auto r = verified<w::RenderRequest>(f, MessageType::RenderRequest);
  const w::RenderRequest* h;
  if (!unwrap(r, out, h)) return out;
  RenderRequest m;
  const w::Camera* c = h->camera();
  if (!c) return {invalid("render.camera: missing")};
  if (!c->position() || !c->target()) return {invalid("render.camera: position and target are required")};
  m.camera.position = from_wire(c->position());
  m.camera.target = from_wire(c->target());
  m.camera.up = c->up() ? from_wire(c->up()) : Vec3{0, 1, 0};
  m.camera.fov_y_deg = c->fov_y_deg();
  m.camera.near = c->near();
  m.camera.far = c->far();
  m.camera.width = c->width();
  m.camera.height = c->height();
  if (ProtocolError e = validate_camera(m.camera, limits); e.code != ErrorCode::None) return {e};
  m.kernel = h->kernel() ? h->kernel()->str() : std::string("grid");
  if (!is_known_kernel(m.kernel)) return {invalid("render.kernel: unknown kernel \"" + m.kernel.substr(0, 64) + "\"")};
  m.samples = h->samples();
  if (m.samples < 1 || m.samples > limits.max_samples)
    return {invalid("render.samples: " + std::to_string(m.samples) + " is outside [1, " +
                    std::to_string(limits.max_samples) + "]")};
  m.radius_m = h->radius_m();
  if (!(std::isfinite(m.radius_m) && m.radius_m > 0.0f)) return {invalid("render.radius_m: must be a positive number")};
  m.query_set = ids(h->query_set());
  m.environment_set = ids(h->environment_set());
  if (ProtocolError e = check_ids("render.query_set", m.query_set, limits); e.code != ErrorCode::None) return {e};
  if (ProtocolError e = check_ids("render.environment_set", m.environment_set, limits); e.code != ErrorCode::None)
    return {e};
  m.outputs = h->outputs();
  if (m.outputs & ~uint32_t(kOutAll)) return {invalid("render.outputs: unknown output bits")};
  m.refine = h->refine();
  m.progressive = h->progressive();
  m.deadline_ms = h->deadline_ms();
  m.abuffer = str(h->abuffer());
  if (!is_known_abuffer(m.abuffer)) return {invalid("render.abuffer: unknown mode \"" + m.abuffer.substr(0, 64) + "\"")};
  m.frames = h->frames();
  if (m.frames < 1 || m.frames > limits.max_frames)
    return {invalid("render.frames: " + std::to_string(m.frames) + " is outside [1, " +
                    std::to_string(limits.max_frames) + "]")};
  m.guard_px = h->guard_px();
  if (m.guard_px < 0 || m.guard_px > limits.max_guard_px)
    return {invalid("render.guard_px: " + std::to_string(m.guard_px) + " is outside [0, " +
                    std::to_string(limits.max_guard_px) + "]")};
  m.threshold_m = h->threshold_m();
  if (!(std::isfinite(m.threshold_m) && m.threshold_m >= 0.0f)) return {invalid("render.threshold_m: must be >= 0")};
  m.directed_cone = h->directed_cone();
  m.cone_half_angle_deg = h->cone_half_angle_deg();
  m.subpixel = h->subpixel();
  if (!(m.cone_half_angle_deg > 0.0f && m.cone_half_angle_deg < 90.0f))
    return {invalid("render.cone_half_angle_deg: must be in (0, 90)")};
  out.v = std::move(m);
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const RenderResult& m) {
  fb::FlatBufferBuilder b(1024 + m.stats_json.size());
  auto stats = b.CreateString(m.stats_json);
  b.Finish(w::CreateRenderResult(b, m.width, m.height, m.color_height, m.complete, m.refined, m.frames_accumulated,
                                 m.accumulated_samples, m.queue_ms, m.render_ms, stats, m.outputs));
  std::vector<uint8_t> d, n;
  if (m.outputs & kOutDistance) d = to_le_bytes(m.distance);
  if (m.outputs & kOutNearestId) n = to_le_bytes(m.nearest_id);
  std::span<const uint8_t> c;
  if (m.outputs & kOutColor) c = m.color_png;
  const std::span<const uint8_t> blobs[kMaxBlobs] = {d, n, c};
  return finish(b, MessageType::RenderResult, id, blobs);
}

Decoded<RenderResult> decode_render_result(const Frame& f, const Limits& limits) {
  Decoded<RenderResult> out;
  auto r = verified<w::RenderResult>(f, MessageType::RenderResult);
  const w::RenderResult* h;
  if (!unwrap(r, out, h)) return out;
  RenderResult m;
  m.width = h->width();
  m.height = h->height();
  m.color_height = h->color_height();
  m.complete = h->complete();
  m.refined = h->refined();
  m.frames_accumulated = h->frames_accumulated();
  m.accumulated_samples = h->accumulated_samples();
  m.queue_ms = h->queue_ms();
  m.render_ms = h->render_ms();
  m.stats_json = str(h->stats_json());
  m.outputs = h->outputs();
  if (m.width < 1 || m.width > limits.max_width || m.height < 1 || m.height > limits.max_height)
    return {invalid("render_result: size " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                    " is outside the limits")};
  if (m.outputs & ~uint32_t(kOutAll)) return {invalid("render_result.outputs: unknown output bits")};
  const uint64_t plane = uint64_t(m.width) * uint64_t(m.height) * 4;
  auto check_plane = [&](int blob, uint32_t bit, const char* what) -> ProtocolError {
    const uint64_t want = (m.outputs & bit) ? plane : 0;
    if (f.blobs[blob].size() != want)
      return invalid(std::string("render_result: ") + what + " blob has " + std::to_string(f.blobs[blob].size()) +
                     " bytes, expected " + std::to_string(want));
    return {};
  };
  if (ProtocolError e = check_plane(kBlobDistance, kOutDistance, "distance"); e.code != ErrorCode::None) return {e};
  if (ProtocolError e = check_plane(kBlobNearestId, kOutNearestId, "nearest id"); e.code != ErrorCode::None)
    return {e};
  if (bool(m.outputs & kOutColor) != !f.blobs[kBlobColorPng].empty())
    return {invalid("render_result: colour blob presence does not match outputs")};
  static const uint8_t kPngSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if ((m.outputs & kOutColor) &&
      (f.blobs[kBlobColorPng].size() < 8 || std::memcmp(f.blobs[kBlobColorPng].data(), kPngSig, 8) != 0))
    return {invalid("render_result: colour blob is not a PNG")};
  m.distance = from_le_bytes<float>(f.blobs[kBlobDistance]);
  m.nearest_id = from_le_bytes<uint32_t>(f.blobs[kBlobNearestId]);
  m.color_png = f.blobs[kBlobColorPng];
  out.v = std::move(m);
  return out;
}

// ---- Dynamic scene state ---------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const SetObjectTransform& m) {
  fb::FlatBufferBuilder b(256);
  fb::Offset<fb::Vector<float>> mat;
  if (!m.reset) mat = b.CreateVector(m.matrix.data(), m.matrix.size());
  b.Finish(w::CreateSetObjectTransform(b, m.object_id, mat));
  return finish(b, MessageType::SetObjectTransform, id);
}

Decoded<SetObjectTransform> decode_set_object_transform(const Frame& f, const Limits&) {
  Decoded<SetObjectTransform> out;
  auto r = verified<w::SetObjectTransform>(f, MessageType::SetObjectTransform);
  const w::SetObjectTransform* h;
  if (!unwrap(r, out, h)) return out;
  SetObjectTransform m;
  m.object_id = h->object_id();
  if (m.object_id == 0) return {invalid("set_object_transform.object_id: 0 is reserved")};
  if (!h->matrix() || h->matrix()->size() == 0) {
    m.reset = true;  // no matrix: back to the scene's own pose
    out.v = m;
    return out;
  }
  if (h->matrix()->size() != 16)
    return {invalid("set_object_transform.matrix: needs 16 floats (or none to reset), got " +
                    std::to_string(h->matrix()->size()))};
  for (size_t i = 0; i < 16; ++i) {
    m.matrix[i] = h->matrix()->Get(fb::uoffset_t(i));
    if (!std::isfinite(m.matrix[i])) return {invalid("set_object_transform.matrix: must be finite")};
  }
  // Column-major: the last row is elements 3, 7, 11, 15. A projective or
  // singular matrix would turn culling bounds and distances into nonsense.
  if (m.matrix[3] != 0.0f || m.matrix[7] != 0.0f || m.matrix[11] != 0.0f || m.matrix[15] != 1.0f)
    return {invalid("set_object_transform.matrix: must be affine (last row 0 0 0 1)")};
  const auto& a = m.matrix;
  const double det = double(a[0]) * (double(a[5]) * a[10] - double(a[9]) * a[6]) -
                     double(a[4]) * (double(a[1]) * a[10] - double(a[9]) * a[2]) +
                     double(a[8]) * (double(a[1]) * a[6] - double(a[5]) * a[2]);
  if (!(std::abs(det) > 1e-12)) return {invalid("set_object_transform.matrix: the 3x3 part is singular")};
  out.v = m;
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const SetAnimationTime& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateSetAnimationTime(b, m.time_s));
  return finish(b, MessageType::SetAnimationTime, id);
}

Decoded<SetAnimationTime> decode_set_animation_time(const Frame& f, const Limits&) {
  Decoded<SetAnimationTime> out;
  auto r = verified<w::SetAnimationTime>(f, MessageType::SetAnimationTime);
  const w::SetAnimationTime* h;
  if (!unwrap(r, out, h)) return out;
  if (!std::isfinite(h->time_s())) return {invalid("set_animation_time.time_s: must be finite")};
  out.v = SetAnimationTime{h->time_s()};
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const Ack&) {
  return encode_empty(id, MessageType::Ack, [](fb::FlatBufferBuilder& b) { return w::CreateAck(b); });
}

Decoded<Ack> decode_ack(const Frame& f, const Limits&) {
  return decode_empty<w::Ack, Ack>(f, MessageType::Ack);
}

// ---- Point query ------------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const PointQuery& m) {
  fb::FlatBufferBuilder b(256 + m.points.size() * 12);
  std::vector<w::Vec3> pts;
  pts.reserve(m.points.size());
  for (const Vec3& p : m.points) pts.push_back(to_wire(p));
  auto pv = b.CreateVectorOfStructs(pts);
  auto env = b.CreateVector(m.environment_set);
  b.Finish(w::CreatePointQuery(b, pv, m.max_distance_m, m.exclude_object, env));
  return finish(b, MessageType::PointQuery, id);
}

Decoded<PointQuery> decode_point_query(const Frame& f, const Limits& limits) {
  Decoded<PointQuery> out;
  auto r = verified<w::PointQuery>(f, MessageType::PointQuery);
  const w::PointQuery* h;
  if (!unwrap(r, out, h)) return out;
  PointQuery m;
  if (!h->points() || h->points()->size() == 0) return {invalid("point_query.points: at least one point")};
  if (h->points()->size() > limits.max_points)
    return {invalid("point_query.points: " + std::to_string(h->points()->size()) + " points exceed the limit of " +
                    std::to_string(limits.max_points))};
  m.points.reserve(h->points()->size());
  for (const w::Vec3* p : *h->points()) {
    Vec3 v = from_wire(p);
    if (!finite3(v)) return {invalid("point_query.points: must be finite")};
    m.points.push_back(v);
  }
  m.max_distance_m = h->max_distance_m();
  if (!(m.max_distance_m > 0.0f)) return {invalid("point_query.max_distance_m: must be > 0 (inf = unbounded)")};
  m.exclude_object = h->exclude_object();
  m.environment_set = ids(h->environment_set());
  if (ProtocolError e = check_ids("point_query.environment_set", m.environment_set, limits); e.code != ErrorCode::None)
    return {e};
  out.v = std::move(m);
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const PointQueryResult& m) {
  fb::FlatBufferBuilder b(256 + m.distance.size() * 20);
  auto d = b.CreateVector(m.distance);
  auto o = b.CreateVector(m.object_id);
  std::vector<w::Vec3> pts;
  for (const Vec3& p : m.closest) pts.push_back(to_wire(p));
  auto c = b.CreateVectorOfStructs(pts);
  b.Finish(w::CreatePointQueryResult(b, d, o, c));
  return finish(b, MessageType::PointQueryResult, id);
}

Decoded<PointQueryResult> decode_point_query_result(const Frame& f, const Limits&) {
  Decoded<PointQueryResult> out;
  auto r = verified<w::PointQueryResult>(f, MessageType::PointQueryResult);
  const w::PointQueryResult* h;
  if (!unwrap(r, out, h)) return out;
  PointQueryResult m;
  if (h->distance()) m.distance.assign(h->distance()->begin(), h->distance()->end());
  if (h->object_id()) m.object_id.assign(h->object_id()->begin(), h->object_id()->end());
  if (h->closest())
    for (const w::Vec3* p : *h->closest()) m.closest.push_back(from_wire(p));
  if (m.object_id.size() != m.distance.size() || m.closest.size() != m.distance.size())
    return {invalid("point_query_result: arrays differ in length")};
  out.v = std::move(m);
  return out;
}

// ---- Cancel / Stats ------------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const Cancel& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateCancel(b, m.target_request_id));
  return finish(b, MessageType::Cancel, id);
}

Decoded<Cancel> decode_cancel(const Frame& f, const Limits&) {
  Decoded<Cancel> out;
  auto r = verified<w::Cancel>(f, MessageType::Cancel);
  const w::Cancel* h;
  if (!unwrap(r, out, h)) return out;
  out.v = Cancel{h->target_request_id()};
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const CancelResult& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateCancelResult(b, m.target_request_id, m.cancelled));
  return finish(b, MessageType::CancelResult, id);
}

Decoded<CancelResult> decode_cancel_result(const Frame& f, const Limits&) {
  Decoded<CancelResult> out;
  auto r = verified<w::CancelResult>(f, MessageType::CancelResult);
  const w::CancelResult* h;
  if (!unwrap(r, out, h)) return out;
  out.v = CancelResult{h->target_request_id(), h->cancelled()};
  return out;
}

std::vector<uint8_t> encode(uint64_t id, const StatsRequest&) {
  return encode_empty(id, MessageType::StatsRequest, [](fb::FlatBufferBuilder& b) { return w::CreateStatsRequest(b); });
}

Decoded<StatsRequest> decode_stats_request(const Frame& f, const Limits&) {
  return decode_empty<w::StatsRequest, StatsRequest>(f, MessageType::StatsRequest);
}

std::vector<uint8_t> encode(uint64_t id, const Stats& m) {
  fb::FlatBufferBuilder b(512 + m.json.size());
  auto j = b.CreateString(m.json);
  b.Finish(w::CreateStats(b, m.sessions, m.sessions_total, m.queue_depth, m.renders, m.frame_ms_last, m.frame_ms_mean,
                          m.frame_ms_max, m.resident_bytes, m.uptime_s, j));
  return finish(b, MessageType::Stats, id);
}

Decoded<Stats> decode_stats(const Frame& f, const Limits&) {
  Decoded<Stats> out;
  auto r = verified<w::Stats>(f, MessageType::Stats);
  const w::Stats* h;
  if (!unwrap(r, out, h)) return out;
  Stats m;
  m.sessions = h->sessions();
  m.sessions_total = h->sessions_total();
  m.queue_depth = h->queue_depth();
  m.renders = h->renders();
  m.frame_ms_last = h->frame_ms_last();
  m.frame_ms_mean = h->frame_ms_mean();
  m.frame_ms_max = h->frame_ms_max();
  m.resident_bytes = h->resident_bytes();
  m.uptime_s = h->uptime_s();
  m.json = str(h->json());
  out.v = std::move(m);
  return out;
}

// ---- any ------------------------------------------------------------------------------
ProtocolError decode_any(const Frame& f, const Limits& limits) {
  auto e = [](const auto& d) { return d.ok() ? ProtocolError{} : d.error(); };
  switch (f.type()) {
    case MessageType::Hello: return e(decode_hello(f, limits));
    case MessageType::Welcome: return e(decode_welcome(f, limits));
    case MessageType::Error: return e(decode_error(f, limits));
    case MessageType::SceneInfoRequest: return e(decode_scene_info_request(f, limits));
    case MessageType::SceneInfo: return e(decode_scene_info(f, limits));
    case MessageType::RenderRequest: return e(decode_render_request(f, limits));
    case MessageType::RenderResult: return e(decode_render_result(f, limits));
    case MessageType::SetObjectTransform: return e(decode_set_object_transform(f, limits));
    case MessageType::SetAnimationTime: return e(decode_set_animation_time(f, limits));
    case MessageType::Ack: return e(decode_ack(f, limits));
    case MessageType::PointQuery: return e(decode_point_query(f, limits));
    case MessageType::PointQueryResult: return e(decode_point_query_result(f, limits));
    case MessageType::Cancel: return e(decode_cancel(f, limits));
    case MessageType::CancelResult: return e(decode_cancel_result(f, limits));
    case MessageType::StatsRequest: return e(decode_stats_request(f, limits));
    case MessageType::Stats: return e(decode_stats(f, limits));
  }
  return ProtocolError{ErrorCode::UnknownMessage, "unknown message type " + std::to_string(f.header.type)};
}

}  // namespace protocol
