// Messages: encode/decode round trips and the value checks of every decoder.
#include <protocol/frame.hpp>
#include <protocol/messages.hpp>

#include <gtest/gtest.h>

#include <tuple>

#include <cmath>
#include <limits>

using namespace protocol;

namespace {

Frame to_frame(const std::vector<uint8_t>& bytes, bool blobs = true) {
  FrameDecoder dec(FrameLimits{1 << 24, 1 << 26, blobs});
  dec.feed(bytes);
  auto f = dec.next();
  EXPECT_TRUE(f.has_value()) << (dec.error() ? dec.error()->message : "incomplete");
  return f ? std::move(*f) : Frame{};
}

RenderRequest good_request() {
  RenderRequest r;
  r.camera.position = {0, 1, 6};
  r.camera.target = {0, 0, 0};
  r.camera.width = 64;
  r.camera.height = 64;
  r.kernel = "grid";
  r.radius_m = 0.5f;
  return r;
}

ErrorCode render_error(const RenderRequest& r, const Limits& limits = {}) {
  auto d = decode_render_request(to_frame(encode(1, r)), limits);
  return d.ok() ? ErrorCode::None : d.error().code;
}

}  // namespace

TEST(Messages, HelloWelcomeRoundTrip) {
  auto h = decode_hello(to_frame(encode(5, Hello{1, 3, "tok", "me"})));
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(h.value().min_version, 1);
  EXPECT_EQ(h.value().max_version, 3);
  EXPECT_EQ(h.value().token, "tok");
  Welcome w;
  w.session_id = 77;
  w.max_width = 1024;
  w.server_name = "ssdfd";
  auto wd = decode_welcome(to_frame(encode(5, w)));
  ASSERT_TRUE(wd.ok());
  EXPECT_EQ(wd.value().session_id, 77u);
  EXPECT_EQ(wd.value().max_width, 1024);
  EXPECT_EQ(wd.value().server_name, "ssdfd");
}

TEST(Messages, HelloWithEmptyVersionRangeRejected) {
  auto h = decode_hello(to_frame(encode(5, Hello{3, 2, "", ""})));
  ASSERT_FALSE(h.ok());
  EXPECT_EQ(h.error().code, ErrorCode::InvalidValue);
}

TEST(Messages, ErrorRoundTrip) {
  auto e = decode_error(to_frame(encode(3, ProtocolError{ErrorCode::Superseded, "newer render 4"})));
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e.value().code, ErrorCode::Superseded);
  EXPECT_EQ(e.value().message, "newer render 4");
}

TEST(Messages, RenderRequestRoundTrip) {
  RenderRequest r = good_request();
  r.kernel = "directed";
  r.samples = 17;
  r.query_set = {4, 5};
  r.environment_set = {1};
  r.outputs = kOutDistance | kOutColor;
  r.refine = true;
  r.progressive = true;
  r.deadline_ms = 250;
  r.abuffer = "two-pass";
  r.frames = 3;
  r.guard_px = 8;
  r.threshold_m = 0.05f;
  r.directed_cone = true;
  r.cone_half_angle_deg = 20.0f;
  r.subpixel = false;
  EXPECT_TRUE(decode_render_request(to_frame(encode(11, good_request()))).value().subpixel);  // default on
  auto d = decode_render_request(to_frame(encode(11, r)));
  ASSERT_TRUE(d.ok()) << d.error().message;
  const RenderRequest& b = d.value();
  EXPECT_EQ(b.camera.position, r.camera.position);
  EXPECT_EQ(b.camera.width, 64);
  EXPECT_EQ(b.kernel, "directed");
  EXPECT_EQ(b.samples, 17);
  EXPECT_EQ(b.query_set, r.query_set);
  EXPECT_EQ(b.environment_set, r.environment_set);
  EXPECT_EQ(b.outputs, r.outputs);
  EXPECT_TRUE(b.refine);
  EXPECT_TRUE(b.progressive);
  EXPECT_EQ(b.deadline_ms, 250u);
  EXPECT_EQ(b.abuffer, "two-pass");
  EXPECT_EQ(b.frames, 3);
  EXPECT_FALSE(b.subpixel);
  EXPECT_EQ(b.guard_px, 8);
  EXPECT_FLOAT_EQ(b.threshold_m, 0.05f);
  EXPECT_TRUE(b.directed_cone);
  EXPECT_FLOAT_EQ(b.cone_half_angle_deg, 20.0f);
}

TEST(Messages, RenderRequestValuesValidated) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  RenderRequest r = good_request();
  EXPECT_EQ(render_error(r), ErrorCode::None);
  r.camera.position[1] = nan;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.target[2] = inf;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.target = r.camera.position;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.up = {0, 0, -1};  // parallel to the view direction... not quite: view dir is (0,-1,-6)
  EXPECT_EQ(render_error(r), ErrorCode::None);
  r.camera.position = {0, 5, 0};
  r.camera.up = {0, 1, 0};  // looking straight down with up = Y
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.width = 0;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.height = 100000;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.width = -5;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.fov_y_deg = 180.0f;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.near = 0.0f;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.camera.far = r.camera.near;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.samples = 0;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r.samples = 5000;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  Limits tight;
  tight.max_samples = 16;
  r.samples = 17;
  EXPECT_EQ(render_error(r, tight), ErrorCode::InvalidValue);
  r = good_request();
  r.radius_m = nan;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r.radius_m = -1;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.kernel = "teapot";
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.abuffer = "deep";
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.query_set = {0};
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.outputs = 128;  // bits 8..64 are the version-2 outputs
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.frames = 0;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
  r = good_request();
  r.guard_px = -1;
  EXPECT_EQ(render_error(r), ErrorCode::InvalidValue);
}

TEST(Messages, RenderRequestMissingCameraRejected) {
  // A RenderRequest table without a camera: built by hand (a SceneInfoRequest
  // payload is a valid, empty table of another type).
  auto f = to_frame(encode(1, SceneInfoRequest{}));
  f.header.type = uint16_t(MessageType::RenderRequest);
  auto d = decode_render_request(f);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::InvalidValue);
}

TEST(Messages, PayloadThatFailsTheVerifierRejected) {
  auto bytes = encode(1, good_request());
  // Point the root offset far outside the buffer.
  bytes[kHeaderSize + 0] = 0xF0;
  bytes[kHeaderSize + 1] = 0xFF;
  bytes[kHeaderSize + 2] = 0xFF;
  bytes[kHeaderSize + 3] = 0x7F;
  auto d = decode_render_request(to_frame(bytes));
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::VerifierFailed);
  // Random bytes as payload.
  std::vector<uint8_t> junk(64);
  for (size_t i = 0; i < junk.size(); ++i) junk[i] = uint8_t(i * 37 + 11);
  auto jf = to_frame(encode_frame(MessageType::RenderRequest, 2, junk));
  auto jd = decode_render_request(jf);
  ASSERT_FALSE(jd.ok());
  EXPECT_EQ(jd.error().code, ErrorCode::VerifierFailed);
  // Empty payload.
  auto ef = to_frame(encode_frame(MessageType::StatsRequest, 3, {}));
  EXPECT_EQ(decode_stats_request(ef).error().code, ErrorCode::VerifierFailed);
}

TEST(Messages, DecoderForTheWrongTypeRejects) {
  auto f = to_frame(encode(1, StatsRequest{}));
  auto d = decode_render_request(f);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::UnknownMessage);
}

TEST(Messages, RenderResultRoundTripWithBlobs) {
  RenderResult r;
  r.width = 3;
  r.height = 2;
  r.color_height = 2;
  r.outputs = kOutAll;
  r.distance = {0.1f, std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN(), 0.0f, 2.5f,
                1e-7f};
  r.nearest_id = {1, 0, 0, 2, 0xFFFFFFFFu, 7};
  r.color_png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 1, 2, 3};
  r.refined = true;
  r.frames_accumulated = 4;
  r.accumulated_samples = 512;
  r.stats_json = "{\"x\":1}";
  auto bytes = encode(42, r);
  Frame f = to_frame(bytes);
  EXPECT_EQ(f.header.blob_length[kBlobDistance], 24u);
  EXPECT_EQ(f.header.blob_length[kBlobNearestId], 24u);
  EXPECT_EQ(f.header.blob_length[kBlobColorPng], 11u);
  // float32 little-endian on the wire: 0.1f = 0x3DCCCCCD.
  const uint8_t* d0 = bytes.data() + kHeaderSize + f.header.payload_length;
  EXPECT_EQ(d0[0], 0xCD);
  EXPECT_EQ(d0[3], 0x3D);
  auto d = decode_render_result(f);
  ASSERT_TRUE(d.ok()) << d.error().message;
  const RenderResult& b = d.value();
  ASSERT_EQ(b.distance.size(), 6u);
  EXPECT_EQ(b.distance[0], 0.1f);
  EXPECT_TRUE(std::isinf(b.distance[1]));
  EXPECT_TRUE(std::isnan(b.distance[2]));
  EXPECT_EQ(b.nearest_id, r.nearest_id);
  EXPECT_EQ(b.color_png, r.color_png);
  EXPECT_TRUE(b.refined);
  EXPECT_EQ(b.frames_accumulated, 4);
  EXPECT_EQ(b.accumulated_samples, 512u);
  EXPECT_EQ(b.stats_json, r.stats_json);
}

TEST(Messages, RenderResultCarriesThePerPixelTruthInTheBlobTable) {
  RenderResult r;
  r.width = 2;
  r.height = 1;
  r.outputs = kOutDistance | kOutTruth | kOutErrorBound;
  r.distance = {0.5f, INFINITY};
  r.visible_id = {3, 0};
  r.depth = {2.0f, INFINITY};
  r.witness = {1, 2, 3, NAN, NAN, NAN};
  r.error_bound = {0.01f, NAN};
  r.error_bound_m = 0.01f;
  const auto bytes = encode(6, r);
  const Frame f = to_frame(bytes);
  EXPECT_EQ(f.header.flags, kFlagBlobTable);
  ASSERT_EQ(f.table.size(), 4u);
  auto d = decode_render_result(f);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d.value().visible_id, r.visible_id);
  EXPECT_EQ(d.value().depth[0], 2.0f);
  EXPECT_EQ(d.value().witness[2], 3.0f);
  EXPECT_TRUE(std::isnan(d.value().witness[3]));
  EXPECT_EQ(d.value().error_bound[0], 0.01f);
  EXPECT_EQ(d.value().error_bound_m, 0.01f);
  // A plane of the wrong size, or an entry the outputs do not name, is refused.
  RenderResult bad = r;
  bad.witness.pop_back();
  EXPECT_EQ(decode_render_result(to_frame(encode(6, bad))).error().code, ErrorCode::InvalidValue);
  Frame extra = f;
  extra.table.push_back({BlobKind::Depth, std::vector<uint8_t>(8, 0)});
  EXPECT_EQ(decode_render_result(extra).error().code, ErrorCode::InvalidValue);
  // Without the new bits nothing changes: no table, version-1 compatible.
  RenderResult plain = r;
  plain.outputs = kOutDistance;
  EXPECT_EQ(to_frame(encode(6, plain)).header.flags, 0u);
}

TEST(Messages, RenderResultBlobSizesChecked) {
  RenderResult r;
  r.width = 3;
  r.height = 2;
  r.outputs = kOutDistance;
  r.distance.assign(5, 1.0f);  // one short
  auto d = decode_render_result(to_frame(encode(1, r)));
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::InvalidValue);
  r.distance.assign(6, 1.0f);
  r.outputs = kOutDistance | kOutColor;
  r.color_png = {1, 2, 3, 4, 5, 6, 7, 8, 9};  // not a PNG
  EXPECT_FALSE(decode_render_result(to_frame(encode(1, r))).ok());
}

TEST(Messages, SceneInfoRoundTrip) {
  SceneInfo s;
  s.objects.push_back(ObjectEntry{1, "floor", "static", 2, {-1, 0, -1}, {1, 0, 1}});
  s.objects.push_back(ObjectEntry{2, "robot", "dynamic", 1000, {0, 0, 0}, {1, 2, 1}});
  s.chunks = 3;
  s.triangles = 1002;
  s.bounds_min = {-1, 0, -1};
  s.bounds_max = {1, 2, 1};
  s.scene_dir = "/tmp/x";
  s.objects[1].source_id = "2O2Fr$t4X7Zf8NOew3FLOH";
  s.objects[1].source_class = "IfcWall";
  s.objects[1].source_path = "Site/Hall 1/Level 0";
  s.source_format = "IFC4";
  s.up_axis_conversion = "z_up_to_y_up";
  s.tessellation_error_m = 1e-4f;
  auto d = decode_scene_info(to_frame(encode(1, s)));
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d.value().objects.size(), 2u);
  EXPECT_EQ(d.value().objects[1].name, "robot");
  EXPECT_EQ(d.value().objects[1].bounds_max, (Vec3{1, 2, 1}));
  EXPECT_EQ(d.value().triangles, 1002u);
  // The source model's identifiers (STEP / IFC imports) travel with it.
  EXPECT_EQ(d.value().objects[1].source_id, "2O2Fr$t4X7Zf8NOew3FLOH");
  EXPECT_EQ(d.value().objects[1].source_class, "IfcWall");
  EXPECT_EQ(d.value().objects[1].source_path, "Site/Hall 1/Level 0");
  EXPECT_TRUE(d.value().objects[0].source_id.empty());
  EXPECT_EQ(d.value().source_format, "IFC4");
  EXPECT_EQ(d.value().up_axis_conversion, "z_up_to_y_up");
  EXPECT_EQ(d.value().tessellation_error_m, 1e-4f);
  // Without a default camera (an older server) none comes back.
  EXPECT_TRUE(d.value().default_camera_source.empty());
}

TEST(Messages, SceneInfoDefaultCamera) {
  SceneInfo s;
  s.default_camera.position = {3, 4, 5};
  s.default_camera.target = {0, 1, 0};
  s.default_camera.fov_y_deg = 45;
  s.default_camera.width = 640;
  s.default_camera.height = 480;
  s.default_camera_source = "bounds";
  auto d = decode_scene_info(to_frame(encode(1, s)));
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d.value().default_camera_source, "bounds");
  EXPECT_EQ(d.value().default_camera.position, (Vec3{3, 4, 5}));
  EXPECT_EQ(d.value().default_camera.target, (Vec3{0, 1, 0}));
  EXPECT_EQ(d.value().default_camera.fov_y_deg, 45.0f);
  EXPECT_EQ(d.value().default_camera.width, 640);
  // A default camera that is no camera is refused like a render's.
  s.default_camera.position = s.default_camera.target;
  auto bad = decode_scene_info(to_frame(encode(1, s)));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("default_camera"), std::string::npos);
}

TEST(Messages, DynamicStateAndPointQueryRoundTrip) {
  // An affine matrix with a rotation/scale part and a translation.
  SetObjectTransform t{3, {0, 1, 0, 0, -2, 0, 0, 0, 0, 0, 1, 0, 4, 5, 6, 1}};
  auto td = decode_set_object_transform(to_frame(encode(1, t)));
  ASSERT_TRUE(td.ok());
  EXPECT_EQ(td.value().matrix, t.matrix);
  EXPECT_FALSE(td.value().reset);
  // No matrix = back to the scene's own pose.
  SetObjectTransform reset;
  reset.object_id = 3;
  reset.reset = true;
  auto rd = decode_set_object_transform(to_frame(encode(1, reset)));
  ASSERT_TRUE(rd.ok());
  EXPECT_TRUE(rd.value().reset);
  EXPECT_EQ(rd.value().object_id, 3u);
  for (auto [index, value, what] : {std::tuple{5, std::numeric_limits<float>::quiet_NaN(), "finite"},
                                    std::tuple{3, 0.5f, "affine"}, std::tuple{15, 2.0f, "affine"}}) {
    SetObjectTransform bad = t;
    bad.matrix[size_t(index)] = value;
    auto e = decode_set_object_transform(to_frame(encode(1, bad)));
    ASSERT_FALSE(e.ok()) << what;
    EXPECT_EQ(e.error().code, ErrorCode::InvalidValue);
    EXPECT_NE(e.error().message.find(what), std::string::npos) << e.error().message;
  }
  SetObjectTransform flat{3, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1}};  // z collapsed
  EXPECT_NE(decode_set_object_transform(to_frame(encode(1, flat))).error().message.find("singular"),
            std::string::npos);

  auto at = decode_set_animation_time(to_frame(encode(1, SetAnimationTime{2.25})));
  ASSERT_TRUE(at.ok());
  EXPECT_EQ(at.value().time_s, 2.25);
  EXPECT_FALSE(decode_set_animation_time(to_frame(encode(1, SetAnimationTime{INFINITY}))).ok());

  PointQuery q{{{1, 2, 3}, {4, 5, 6}}, 3.0f, 2, {1, 3}};
  auto qd = decode_point_query(to_frame(encode(1, q)));
  ASSERT_TRUE(qd.ok());
  EXPECT_EQ(qd.value().points.size(), 2u);
  EXPECT_EQ(qd.value().points[1], (Vec3{4, 5, 6}));
  EXPECT_EQ(qd.value().exclude_object, 2u);
  EXPECT_EQ(qd.value().environment_set, q.environment_set);
  PointQuery dflt;
  dflt.points = {{0, 0, 0}};
  auto dd = decode_point_query(to_frame(encode(1, dflt)));
  ASSERT_TRUE(dd.ok());
  EXPECT_TRUE(std::isinf(dd.value().max_distance_m));
  EXPECT_FALSE(decode_point_query(to_frame(encode(1, PointQuery{}))).ok());  // no points
  PointQuery nanp;
  nanp.points = {{0, NAN, 0}};
  EXPECT_EQ(decode_point_query(to_frame(encode(1, nanp))).error().code, ErrorCode::InvalidValue);

  PointQueryResult pr{{0.5f, INFINITY}, {2, 0}, {{1, 1, 1}, {NAN, NAN, NAN}}};
  auto prd = decode_point_query_result(to_frame(encode(1, pr)));
  ASSERT_TRUE(prd.ok());
  EXPECT_EQ(prd.value().object_id, pr.object_id);
}

TEST(Messages, ClearanceRoundTripAndLimits) {
  ClearanceRequest q{0.05f, 0.002f, {3, 1}, {7}, false, 500};
  auto qd = decode_clearance_request(to_frame(encode(4, q)));
  ASSERT_TRUE(qd.ok()) << qd.error().message;
  EXPECT_EQ(qd.value().threshold_m, 0.05f);
  EXPECT_EQ(qd.value().touching_m, 0.002f);
  EXPECT_EQ(qd.value().set_a, q.set_a);
  EXPECT_EQ(qd.value().set_b, q.set_b);
  EXPECT_FALSE(qd.value().include_touching);
  EXPECT_EQ(qd.value().max_pairs, 500u);
  for (float bad : {NAN, INFINITY, -1.0f}) {
    ClearanceRequest b;
    b.threshold_m = bad;
    EXPECT_EQ(decode_clearance_request(to_frame(encode(4, b))).error().code, ErrorCode::InvalidValue) << bad;
    b.threshold_m = 0.1f;
    b.touching_m = bad;
    EXPECT_EQ(decode_clearance_request(to_frame(encode(4, b))).error().code, ErrorCode::InvalidValue) << bad;
  }
  ClearanceRequest zero;
  zero.max_pairs = 0;
  EXPECT_EQ(decode_clearance_request(to_frame(encode(4, zero))).error().code, ErrorCode::InvalidValue);
  ClearanceRequest reserved;
  reserved.set_a = {0};
  EXPECT_EQ(decode_clearance_request(to_frame(encode(4, reserved))).error().code, ErrorCode::InvalidValue);
  Limits small;
  small.max_id_list = 2;
  ClearanceRequest many;
  many.set_b = {1, 2, 3};
  EXPECT_EQ(decode_clearance_request(to_frame(encode(4, many)), small).error().code, ErrorCode::InvalidValue);

  auto pd = decode_clearance_progress(to_frame(encode(4, ClearanceProgress{5, 9, 2, 1, 3.5})));
  ASSERT_TRUE(pd.ok());
  EXPECT_EQ(pd.value().chunk_pairs_done, 5u);
  EXPECT_EQ(pd.value().chunk_pairs_total, 9u);
  EXPECT_EQ(pd.value().elapsed_ms, 3.5);

  ClearanceResult r{0.05f, 0.001f,
                    {{1, 2, 0.0f, {1, 2, 3}, {1, 2, 3}, ClearanceKind::Hard},
                     {2, 5, 0.02f, {0, 0, 0}, {0.02f, 0, 0}, ClearanceKind::Clearance}},
                    false, true, 2e-4f, "{\"x\":1}"};
  auto rd = decode_clearance_result(to_frame(encode(4, r)));
  ASSERT_TRUE(rd.ok()) << rd.error().message;
  ASSERT_EQ(rd.value().pairs.size(), 2u);
  EXPECT_EQ(rd.value().pairs[0].kind, ClearanceKind::Hard);
  EXPECT_EQ(rd.value().pairs[1].b, 5u);
  EXPECT_EQ(rd.value().pairs[1].witness_b, (Vec3{0.02f, 0, 0}));
  EXPECT_FALSE(rd.value().complete);
  EXPECT_TRUE(rd.value().cancelled);
  EXPECT_EQ(rd.value().stats_json, "{\"x\":1}");
  // A pair the decoder must refuse: a >= b, or non-finite figures.
  ClearanceResult bad = r;
  bad.pairs[1].a = 5;
  EXPECT_EQ(decode_clearance_result(to_frame(encode(4, bad))).error().code, ErrorCode::InvalidValue);
  bad = r;
  bad.pairs[0].witness_a[1] = NAN;
  EXPECT_EQ(decode_clearance_result(to_frame(encode(4, bad))).error().code, ErrorCode::InvalidValue);
  // A request is a request; its answers are not.
  EXPECT_TRUE(is_request(MessageType::ClearanceRequest));
  EXPECT_FALSE(is_request(MessageType::ClearanceResult));
  EXPECT_FALSE(is_request(MessageType::ClearanceProgress));
}

TEST(Messages, CancelAndStatsRoundTrip) {
  auto c = decode_cancel(to_frame(encode(9, Cancel{8})));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c.value().target_request_id, 8u);
  auto cr = decode_cancel_result(to_frame(encode(9, CancelResult{8, true})));
  ASSERT_TRUE(cr.ok());
  EXPECT_TRUE(cr.value().cancelled);
  Stats s;
  s.sessions = 3;
  s.queue_depth = 2;
  s.renders = 99;
  s.frame_ms_mean = 12.5;
  s.resident_bytes = 1 << 30;
  s.json = "{\"sessions\":3}";
  auto sd = decode_stats(to_frame(encode(1, s)));
  ASSERT_TRUE(sd.ok());
  EXPECT_EQ(sd.value().sessions, 3);
  EXPECT_EQ(sd.value().renders, 99u);
  EXPECT_EQ(sd.value().resident_bytes, uint64_t(1) << 30);
  EXPECT_EQ(sd.value().json, s.json);
  EXPECT_TRUE(sd.value().budgets.empty());
  EXPECT_EQ(sd.value().memory_limit_bytes, 0u);

  // The memory budgets appended to the table.
  s.budgets = {{"gpu", 2048ull << 20, 12345, "1/8 of physical memory 16.0 GiB"}, {"chunk_cache", 1ull << 30, 0, "--cache-budget-mb"}};
  s.memory_limit_bytes = 16ull << 30;
  s.memory_limit_source = "physical memory 16.0 GiB";
  auto sb = decode_stats(to_frame(encode(2, s)));
  ASSERT_TRUE(sb.ok());
  EXPECT_EQ(sb.value().budgets, s.budgets);
  EXPECT_EQ(sb.value().memory_limit_bytes, s.memory_limit_bytes);
  EXPECT_EQ(sb.value().memory_limit_source, s.memory_limit_source);
  EXPECT_EQ(sb.value().renders, 99u);
}
