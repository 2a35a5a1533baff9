// Messages -> FlatBuffers frames (docs/architecture.md §7), one encode()
// overload per message.
#include "messages_internal.hpp"

namespace protocol {

using namespace messages_detail;

// ---- Hello / Welcome / Error -------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const Hello& m) {
  fb::FlatBufferBuilder b(256);
  auto tok = b.CreateString(m.token);
  auto name = b.CreateString(m.client_name);
  b.Finish(w::CreateHello(b, m.min_version, m.max_version, tok, name));
  return finish(b, MessageType::Hello, id);
}

std::vector<uint8_t> encode(uint64_t id, const Welcome& m) {
  fb::FlatBufferBuilder b(256);
  auto name = b.CreateString(m.server_name);
  b.Finish(w::CreateWelcome(b, m.version, name, m.session_id, m.max_width, m.max_height, m.max_samples,
                            m.max_frame_bytes, m.max_queued));
  return finish(b, MessageType::Welcome, id);
}

std::vector<uint8_t> encode(uint64_t id, const ProtocolError& m) {
  fb::FlatBufferBuilder b(256);
  auto msg = b.CreateString(m.message);
  b.Finish(w::CreateError(b, uint16_t(m.code), msg));
  return finish(b, MessageType::Error, id);
}

// ---- Scene info --------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const SceneInfoRequest&) {
  return encode_empty(id, MessageType::SceneInfoRequest, [](fb::FlatBufferBuilder& b) { return w::CreateSceneInfoRequest(b); });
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
    auto sid = b.CreateString(o.source_id);
    auto scl = b.CreateString(o.source_class);
    auto spa = b.CreateString(o.source_path);
    objs.push_back(w::CreateObjectEntry(b, o.id, name, kind, o.triangles, &mn, &mx, xf, sid, scl, spa));
  }
  auto vec = b.CreateVector(objs);
  auto dir = b.CreateString(m.scene_dir);
  auto fmt = b.CreateString(m.source_format);
  auto up = b.CreateString(m.up_axis_conversion);
  w::Vec3 mn = to_wire(m.bounds_min), mx = to_wire(m.bounds_max);
  fb::Offset<w::Camera> cam = 0;
  fb::Offset<fb::String> cam_source = 0;
  if (!m.default_camera_source.empty()) {
    const CameraMsg& c = m.default_camera;
    w::Vec3 pos = to_wire(c.position), tgt = to_wire(c.target), cup = to_wire(c.up);
    cam = w::CreateCamera(b, &pos, &tgt, &cup, c.fov_y_deg, c.near, c.far, c.width, c.height);
    cam_source = b.CreateString(m.default_camera_source);
  }
  b.Finish(w::CreateSceneInfo(b, vec, m.chunks, m.triangles, &mn, &mx, dir, fmt, up, m.tessellation_error_m, cam,
                              cam_source));
  return finish(b, MessageType::SceneInfo, id);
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
  auto capture = m.capture.empty() ? fb::Offset<fb::String>() : b.CreateString(m.capture);
  b.Finish(w::CreateRenderRequest(b, cam, kernel, m.samples, m.radius_m, q, e, m.outputs, m.refine, m.progressive,
                                  m.deadline_ms, ab, m.frames, m.guard_px, m.threshold_m, m.directed_cone,
                                  m.cone_half_angle_deg, m.subpixel, capture));
  return finish(b, MessageType::RenderRequest, id);
}

std::vector<uint8_t> encode(uint64_t id, const RenderResult& m) {
  fb::FlatBufferBuilder b(1024 + m.stats_json.size());
  auto stats = b.CreateString(m.stats_json);
  b.Finish(w::CreateRenderResult(b, m.width, m.height, m.color_height, m.complete, m.refined, m.frames_accumulated,
                                 m.accumulated_samples, m.queue_ms, m.render_ms, stats, m.outputs, m.error_bound_m));
  std::vector<uint8_t> d, n;
  if (m.outputs & kOutDistance) d = to_le_bytes(m.distance);
  if (m.outputs & kOutNearestId) n = to_le_bytes(m.nearest_id);
  std::span<const uint8_t> c;
  if (m.outputs & kOutColor) c = m.color_png;
  const std::span<const uint8_t> blobs[kMaxBlobs] = {d, n, c};
  // The per-pixel truth (version 2) in the blob table, in BlobKind order.
  std::vector<uint8_t> vis, dep, wit, bnd;
  std::vector<TableBlobRef> table;
  if (m.outputs & kOutVisibleId) table.push_back({BlobKind::VisibleId, vis = to_le_bytes(m.visible_id)});
  if (m.outputs & kOutDepth) table.push_back({BlobKind::Depth, dep = to_le_bytes(m.depth)});
  if (m.outputs & kOutWitness) table.push_back({BlobKind::Witness, wit = to_le_bytes(m.witness)});
  if (m.outputs & kOutErrorBound) table.push_back({BlobKind::ErrorBound, bnd = to_le_bytes(m.error_bound)});
  return encode_frame(MessageType::RenderResult, id, std::span<const uint8_t>(b.GetBufferPointer(), b.GetSize()),
                      blobs, table);
}

// ---- Dynamic scene state ---------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const SetObjectTransform& m) {
  fb::FlatBufferBuilder b(256);
  fb::Offset<fb::Vector<float>> mat;
  if (!m.reset) mat = b.CreateVector(m.matrix.data(), m.matrix.size());
  b.Finish(w::CreateSetObjectTransform(b, m.object_id, mat));
  return finish(b, MessageType::SetObjectTransform, id);
}

std::vector<uint8_t> encode(uint64_t id, const SetAnimationTime& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateSetAnimationTime(b, m.time_s));
  return finish(b, MessageType::SetAnimationTime, id);
}

std::vector<uint8_t> encode(uint64_t id, const Ack&) {
  return encode_empty(id, MessageType::Ack, [](fb::FlatBufferBuilder& b) { return w::CreateAck(b); });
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

// ---- Cancel / Stats ------------------------------------------------------------------
std::vector<uint8_t> encode(uint64_t id, const Cancel& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateCancel(b, m.target_request_id));
  return finish(b, MessageType::Cancel, id);
}

std::vector<uint8_t> encode(uint64_t id, const CancelResult& m) {
  fb::FlatBufferBuilder b(64);
  b.Finish(w::CreateCancelResult(b, m.target_request_id, m.cancelled));
  return finish(b, MessageType::CancelResult, id);
}

std::vector<uint8_t> encode(uint64_t id, const StatsRequest&) {
  return encode_empty(id, MessageType::StatsRequest, [](fb::FlatBufferBuilder& b) { return w::CreateStatsRequest(b); });
}

std::vector<uint8_t> encode(uint64_t id, const Stats& m) {
  fb::FlatBufferBuilder b(512 + m.json.size() + 128 * m.budgets.size());
  auto j = b.CreateString(m.json);
  std::vector<fb::Offset<w::MemoryBudget>> budgets;
  budgets.reserve(m.budgets.size());
  for (const MemoryBudget& x : m.budgets)
    budgets.push_back(
        w::CreateMemoryBudget(b, b.CreateString(x.name), x.budget_bytes, x.used_bytes, b.CreateString(x.source)));
  auto bv = b.CreateVector(budgets);
  auto ls = b.CreateString(m.memory_limit_source);
  b.Finish(w::CreateStats(b, m.sessions, m.sessions_total, m.queue_depth, m.renders, m.frame_ms_last, m.frame_ms_mean,
                          m.frame_ms_max, m.resident_bytes, m.uptime_s, j, bv, m.memory_limit_bytes, ls));
  return finish(b, MessageType::Stats, id);
}

}  // namespace protocol

// ---- Clearance ------------------------------------------------------------------------
namespace protocol {

using namespace messages_detail;

const char* to_string(ClearanceKind kind) {
  switch (kind) {
    case ClearanceKind::Clearance: return "clearance";
    case ClearanceKind::Touching: return "touching";
    case ClearanceKind::Hard: return "hard";
  }
  return "clearance";
}

std::vector<uint8_t> encode(uint64_t id, const ClearanceRequest& m) {
  fb::FlatBufferBuilder b(256 + (m.set_a.size() + m.set_b.size()) * 4);
  auto a = b.CreateVector(m.set_a);
  auto s = b.CreateVector(m.set_b);
  b.Finish(w::CreateClearanceRequest(b, m.threshold_m, m.touching_m, a, s, m.include_touching, m.max_pairs));
  return finish(b, MessageType::ClearanceRequest, id);
}

std::vector<uint8_t> encode(uint64_t id, const ClearanceProgress& m) {
  fb::FlatBufferBuilder b(128);
  b.Finish(w::CreateClearanceProgress(b, m.chunk_pairs_done, m.chunk_pairs_total, m.chunks_decoded, m.pairs_found,
                                      m.elapsed_ms));
  return finish(b, MessageType::ClearanceProgress, id);
}

std::vector<uint8_t> encode(uint64_t id, const ClearanceResult& m) {
  fb::FlatBufferBuilder b(256 + m.pairs.size() * sizeof(w::ClearancePair) + m.stats_json.size());
  std::vector<w::ClearancePair> pairs;
  pairs.reserve(m.pairs.size());
  for (const ClearancePairMsg& p : m.pairs)
    pairs.emplace_back(p.a, p.b, p.distance_m, to_wire(p.witness_a), to_wire(p.witness_b), uint8_t(p.kind));
  auto pv = b.CreateVectorOfStructs(pairs);
  auto js = b.CreateString(m.stats_json);
  b.Finish(w::CreateClearanceResult(b, m.threshold_m, m.touching_m, pv, m.complete, m.cancelled, m.error_bound_m, js));
  return finish(b, MessageType::ClearanceResult, id);
}

}  // namespace protocol
