// FlatBuffers frames -> messages (docs/architecture.md §7). Every decode
// verifies first (flatbuffers::Verifier), then validates values; nothing
// here asserts on peer bytes (CONTRIBUTING.md).
#include "messages_internal.hpp"

namespace protocol {

using namespace messages_detail;

// ---- Hello / Welcome / Error -------------------------------------------------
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
Decoded<SceneInfoRequest> decode_scene_info_request(const Frame& f, const Limits&) {
  return decode_empty<w::SceneInfoRequest, SceneInfoRequest>(f, MessageType::SceneInfoRequest);
}

Decoded<SceneInfo> decode_scene_info(const Frame& f, const Limits& limits) {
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
      e.source_id = str(o->source_id());
      e.source_class = str(o->source_class());
      e.source_path = str(o->source_path());
      m.objects.push_back(std::move(e));
    }
  m.chunks = h->chunks();
  m.triangles = h->triangles();
  m.bounds_min = from_wire(h->bounds_min());
  m.bounds_max = from_wire(h->bounds_max());
  m.scene_dir = str(h->scene_dir());
  m.source_format = str(h->source_format());
  if (h->up_axis_conversion()) m.up_axis_conversion = str(h->up_axis_conversion());
  m.tessellation_error_m = h->tessellation_error_m();
  if (const w::Camera* c = h->default_camera()) {  // absent: an older server
    if (!c->position() || !c->target()) return {invalid("scene_info.default_camera: position and target are required")};
    CameraMsg& d = m.default_camera;
    d.position = from_wire(c->position());
    d.target = from_wire(c->target());
    d.up = c->up() ? from_wire(c->up()) : Vec3{0, 1, 0};
    d.fov_y_deg = c->fov_y_deg();
    d.near = c->near();
    d.far = c->far();
    d.width = c->width();
    d.height = c->height();
    if (ProtocolError e = validate_camera(d, limits); e.code != ErrorCode::None)
      return {ProtocolError{e.code, "scene_info.default_camera: " + e.message}};
    m.default_camera_source = h->default_camera_source() ? h->default_camera_source()->str() : "package";
  }
  out.v = std::move(m);
  return out;
}

// ---- Render --------------------------------------------------------------------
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
  if (m.outputs & ~uint32_t(kOutKnown)) return {invalid("render.outputs: unknown output bits")};
  m.refine = h->refine();
  m.progressive = h->progressive();
  m.deadline_ms = h->deadline_ms();
  m.abuffer = str(h->abuffer());
  if (!is_known_abuffer(m.abuffer)) return {invalid("render.abuffer: unknown mode \"" + m.abuffer.substr(0, 64) + "\"")};
  m.capture = str(h->capture());
  if (!is_known_capture(m.capture))
    return {invalid("render.capture: unknown backend \"" + m.capture.substr(0, 64) + "\" (raster, rays or auto)")};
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
  if (m.outputs & ~uint32_t(kOutKnown)) return {invalid("render_result.outputs: unknown output bits")};
  m.error_bound_m = h->error_bound_m();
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
  // The blob table: exactly the entries the output bits name, each a plane
  // (three for the witness), no kind twice.
  const struct {
    uint32_t bit;
    BlobKind kind;
    uint64_t planes;
    const char* what;
  } table_outputs[] = {{kOutVisibleId, BlobKind::VisibleId, 1, "visible id"},
                       {kOutDepth, BlobKind::Depth, 1, "depth"},
                       {kOutWitness, BlobKind::Witness, 3, "witness"},
                       {kOutErrorBound, BlobKind::ErrorBound, 1, "error bound"}};
  size_t expected_entries = 0;
  for (const auto& t : table_outputs) {
    if (!(m.outputs & t.bit)) continue;
    ++expected_entries;
    size_t found = 0;
    for (const TableBlob& b : f.table) {
      if (b.kind != t.kind) continue;
      ++found;
      if (b.bytes.size() != plane * t.planes)
        return {invalid(std::string("render_result: ") + t.what + " blob has " + std::to_string(b.bytes.size()) +
                        " bytes, expected " + std::to_string(plane * t.planes))};
    }
    if (found != 1)
      return {invalid(std::string("render_result: ") + std::to_string(found) + " " + t.what +
                      " blobs for one requested")};
  }
  if (f.table.size() != expected_entries)
    return {invalid("render_result: the blob table has " + std::to_string(f.table.size()) + " entries for " +
                    std::to_string(expected_entries) + " requested outputs")};
  m.distance = from_le_bytes<float>(f.blobs[kBlobDistance]);
  m.nearest_id = from_le_bytes<uint32_t>(f.blobs[kBlobNearestId]);
  m.color_png = f.blobs[kBlobColorPng];
  for (const TableBlob& b : f.table) {
    switch (b.kind) {
      case BlobKind::VisibleId: m.visible_id = from_le_bytes<uint32_t>(b.bytes); break;
      case BlobKind::Depth: m.depth = from_le_bytes<float>(b.bytes); break;
      case BlobKind::Witness: m.witness = from_le_bytes<float>(b.bytes); break;
      case BlobKind::ErrorBound: m.error_bound = from_le_bytes<float>(b.bytes); break;
    }
  }
  out.v = std::move(m);
  return out;
}

// ---- Dynamic scene state ---------------------------------------------------------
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

Decoded<SetAnimationTime> decode_set_animation_time(const Frame& f, const Limits&) {
  Decoded<SetAnimationTime> out;
  auto r = verified<w::SetAnimationTime>(f, MessageType::SetAnimationTime);
  const w::SetAnimationTime* h;
  if (!unwrap(r, out, h)) return out;
  if (!std::isfinite(h->time_s())) return {invalid("set_animation_time.time_s: must be finite")};
  out.v = SetAnimationTime{h->time_s()};
  return out;
}

Decoded<Ack> decode_ack(const Frame& f, const Limits&) {
  return decode_empty<w::Ack, Ack>(f, MessageType::Ack);
}

// ---- Point query ------------------------------------------------------------------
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
Decoded<Cancel> decode_cancel(const Frame& f, const Limits&) {
  Decoded<Cancel> out;
  auto r = verified<w::Cancel>(f, MessageType::Cancel);
  const w::Cancel* h;
  if (!unwrap(r, out, h)) return out;
  out.v = Cancel{h->target_request_id()};
  return out;
}

Decoded<CancelResult> decode_cancel_result(const Frame& f, const Limits&) {
  Decoded<CancelResult> out;
  auto r = verified<w::CancelResult>(f, MessageType::CancelResult);
  const w::CancelResult* h;
  if (!unwrap(r, out, h)) return out;
  out.v = CancelResult{h->target_request_id(), h->cancelled()};
  return out;
}

Decoded<StatsRequest> decode_stats_request(const Frame& f, const Limits&) {
  return decode_empty<w::StatsRequest, StatsRequest>(f, MessageType::StatsRequest);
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
  if (const auto* bv = h->budgets())
    for (const w::MemoryBudget* x : *bv) {
      if (!x) continue;
      m.budgets.push_back({str(x->name()), x->budget_bytes(), x->used_bytes(), str(x->source())});
    }
  m.memory_limit_bytes = h->memory_limit_bytes();
  m.memory_limit_source = str(h->memory_limit_source());
  out.v = std::move(m);
  return out;
}

// ---- Clearance ---------------------------------------------------------------------
Decoded<ClearanceRequest> decode_clearance_request(const Frame& f, const Limits& limits) {
  Decoded<ClearanceRequest> out;
  auto r = verified<w::ClearanceRequest>(f, MessageType::ClearanceRequest);
  const w::ClearanceRequest* h;
  if (!unwrap(r, out, h)) return out;
  ClearanceRequest m;
  m.threshold_m = h->threshold_m();
  m.touching_m = h->touching_m();
  if (!std::isfinite(m.threshold_m) || m.threshold_m < 0.0f)
    return {invalid("clearance.threshold_m: must be finite and >= 0")};
  if (!std::isfinite(m.touching_m) || m.touching_m < 0.0f)
    return {invalid("clearance.touching_m: must be finite and >= 0")};
  m.set_a = ids(h->set_a());
  m.set_b = ids(h->set_b());
  if (ProtocolError e = check_ids("clearance.set_a", m.set_a, limits); e.code != ErrorCode::None) return {e};
  if (ProtocolError e = check_ids("clearance.set_b", m.set_b, limits); e.code != ErrorCode::None) return {e};
  m.include_touching = h->include_touching();
  m.max_pairs = h->max_pairs();
  if (m.max_pairs == 0 || m.max_pairs > limits.max_clearance_pairs)
    return {invalid("clearance.max_pairs: " + std::to_string(m.max_pairs) + " is outside 1.." +
                    std::to_string(limits.max_clearance_pairs))};
  out.v = std::move(m);
  return out;
}

Decoded<ClearanceProgress> decode_clearance_progress(const Frame& f, const Limits&) {
  Decoded<ClearanceProgress> out;
  auto r = verified<w::ClearanceProgress>(f, MessageType::ClearanceProgress);
  const w::ClearanceProgress* h;
  if (!unwrap(r, out, h)) return out;
  out.v = ClearanceProgress{h->chunk_pairs_done(), h->chunk_pairs_total(), h->chunks_decoded(), h->pairs_found(),
                            h->elapsed_ms()};
  return out;
}

Decoded<ClearanceResult> decode_clearance_result(const Frame& f, const Limits& limits) {
  Decoded<ClearanceResult> out;
  auto r = verified<w::ClearanceResult>(f, MessageType::ClearanceResult);
  const w::ClearanceResult* h;
  if (!unwrap(r, out, h)) return out;
  ClearanceResult m;
  m.threshold_m = h->threshold_m();
  m.touching_m = h->touching_m();
  m.complete = h->complete();
  m.cancelled = h->cancelled();
  m.error_bound_m = h->error_bound_m();
  m.stats_json = str(h->stats_json());
  if (h->pairs()) {
    if (h->pairs()->size() > limits.max_clearance_pairs)
      return {invalid("clearance_result.pairs: " + std::to_string(h->pairs()->size()) + " exceed the limit of " +
                      std::to_string(limits.max_clearance_pairs))};
    m.pairs.reserve(h->pairs()->size());
    for (const w::ClearancePair* p : *h->pairs()) {
      ClearancePairMsg c;
      c.a = p->a();
      c.b = p->b();
      c.distance_m = p->distance_m();
      c.witness_a = from_wire(&p->witness_a());
      c.witness_b = from_wire(&p->witness_b());
      if (p->kind() > uint8_t(ClearanceKind::Hard)) return {invalid("clearance_result.pairs: unknown kind")};
      c.kind = ClearanceKind(p->kind());
      if (c.a == 0 || c.b <= c.a || !std::isfinite(c.distance_m) || !finite3(c.witness_a) || !finite3(c.witness_b))
        return {invalid("clearance_result.pairs: ids must be 0 < a < b and values finite")};
      m.pairs.push_back(c);
    }
  }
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
    case MessageType::ClearanceRequest: return e(decode_clearance_request(f, limits));
    case MessageType::ClearanceProgress: return e(decode_clearance_progress(f, limits));
    case MessageType::ClearanceResult: return e(decode_clearance_result(f, limits));
  }
  return ProtocolError{ErrorCode::UnknownMessage, "unknown message type " + std::to_string(f.header.type)};
}

}  // namespace protocol
