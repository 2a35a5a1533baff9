// Camera paths (client/camera.hpp): keyframes, spline + slerp, object poses,
// and the messages of malformed paths. No server needed.
#include "client_fixture.hpp"

#ifdef SSDF_HAVE_SSDFD

using namespace client_test;

// parse_path must refuse `text` with a message containing `what`.
static void fails_with(const std::string& text, const std::string& what) {
  try {
    client::parse_path(text, "p.json");
  } catch (const client::Error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "accepted: " << text;
}

TEST(CameraPath, KeyframesSplineAndSlerp) {
  // Two keyframes: the camera orbits a quarter turn about +Y while moving.
  const std::string text = R"({"fps":4,"keyframes":[
    {"t":0,"camera":{"position":[0,0,5],"target":[0,0,0],"width":32,"height":24}},
    {"t":1,"camera":{"position":[5,0,0],"target":[0,0,0]}}]})";
  const auto frames = client::parse_path(text, "p.json");
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_EQ(frames[0].camera.width, 32);
  EXPECT_NEAR(frames[0].camera.position[2], 5.0f, 1e-5f);
  EXPECT_NEAR(frames[4].camera.position[0], 5.0f, 1e-5f);
  EXPECT_NEAR(frames[4].camera.target[0], 0.0f, 1e-4f);
  EXPECT_DOUBLE_EQ(frames[2].time, 0.5);
  // Midway: slerp gives the view direction rotated by 45 degrees.
  const auto& m = frames[2].camera;
  const float fx = m.target[0] - m.position[0], fz = m.target[2] - m.position[2];
  EXPECT_NEAR(std::atan2(-fx, -fz), float(M_PI) / 4.0f, 1e-4f);  // forward (-1,0,-1)/sqrt2
  // Two keyframes: the spline is the Hermite cubic with chord tangents, i.e.
  // the straight line here.
  EXPECT_NEAR(m.position[0], 2.5f, 1e-5f);
  EXPECT_NEAR(m.position[2], 2.5f, 1e-5f);

  fails_with("{\"fps\":30,", "p.json: not valid JSON");
  fails_with(R"({"keyframes":[]})", "p.json: fps: missing");
  fails_with(R"({"fps":30,"keyframes":[{"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]}},
                                        {"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]}}]})",
             "p.json: keyframes[1].t: must increase");
  fails_with(R"({"frames":[{"camera":{"position":[0,0,5],"target":[0,0,5]}}]})",
             "p.json: frames[0].camera.target: equals position");
  fails_with(R"({"frames":[{"time":0}]})", "p.json: frames[0].camera: missing");
}

TEST(CameraPath, ObjectPosesInFramesAndKeyframes) {
  // Keyframes: translation linear, rotation slerp (90 degrees about +Z over the segment).
  const float h = std::sqrt(0.5f);
  const std::string text = R"({"fps":2,"keyframes":[
    {"t":0,"camera":{"position":[0,0,5],"target":[0,0,0]},"objects":[{"id":2,"translation":[0,0,0]}]},
    {"t":1,"camera":{"position":[0,0,5],"target":[0,0,0]},
     "objects":[{"id":2,"translation":[1,2,0],"rotation":[)" + std::to_string(h) + ",0,0," + std::to_string(h) + R"(]}]}]})";
  const auto frames = client::parse_path(text, "p.json");
  ASSERT_EQ(frames.size(), 3u);
  ASSERT_EQ(frames[1].objects.size(), 1u);
  const std::array<float, 16>& m = frames[1].objects.at(2);
  EXPECT_NEAR(m[12], 0.5f, 1e-5f);  // translation column
  EXPECT_NEAR(m[13], 1.0f, 1e-5f);
  EXPECT_NEAR(m[14], 0.0f, 1e-6f);
  EXPECT_NEAR(m[0], std::cos(float(M_PI) / 4.0f), 1e-4f);  // 45 degrees about +Z midway
  EXPECT_NEAR(m[1], std::sin(float(M_PI) / 4.0f), 1e-4f);
  EXPECT_NEAR(m[10], 1.0f, 1e-5f);
  EXPECT_NEAR(m[15], 1.0f, 0.0f);
  EXPECT_NEAR(frames[2].objects.at(2)[0], 0.0f, 1e-4f);
  // Explicit frames take a matrix as given; a frame without "objects" lists none.
  const auto ex = client::parse_path(R"({"frames":[
    {"camera":{"position":[0,0,5],"target":[0,0,0]},"objects":[{"id":3,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,4,5,6,1]}]},
    {"camera":{"position":[0,0,5],"target":[0,0,0]}}]})", "p.json");
  ASSERT_EQ(ex.size(), 2u);
  EXPECT_EQ(ex[0].objects.at(3)[14], 6.0f);
  EXPECT_TRUE(ex[1].objects.empty());

  const std::string cam = R"("camera":{"position":[0,0,5],"target":[0,0,0]})";
  fails_with(R"({"fps":1,"keyframes":[{"t":0,)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0]}]},{"t":1,)" + cam + "}]}",
             "p.json: keyframes[1].objects: object 2 is in keyframes[0] but not here");
  fails_with(R"({"fps":1,"keyframes":[{"t":0,)" + cam + R"(,"objects":[{"id":2,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]}]}]})",
             "keyframes[0].objects[0].matrix: keyframes interpolate");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0],"rotation":[2,0,0,0]}]}]})",
             "frames[0].objects[0].rotation: must be a unit quaternion");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":2,"translation":[0,0,0]},{"id":2,"translation":[1,0,0]}]}]})",
             "frames[0].objects[1].id: object 2 listed twice");
  fails_with(R"({"frames":[{)" + cam + R"(,"objects":[{"id":0,"translation":[0,0,0]}]}]})", "frames[0].objects[0].id");
}

#endif  // SSDF_HAVE_SSDFD
