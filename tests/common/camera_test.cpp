#include "verge/common/camera.hpp"

#include <fstream>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"

namespace verge {
namespace {

CameraIntrinsics Distorted() {
  CameraIntrinsics c;
  c.distortion = {-0.2, 0.05, 0.001, -0.0005, 0.0};
  return c;
}

TEST(Camera, ProjectsCentreToPrincipalPoint) {
  const CameraIntrinsics c;
  const auto px = c.Project({0, 0, 2});
  ASSERT_TRUE(px);
  EXPECT_THAT(*px, test::IsNearVector(Vec2(c.cx, c.cy), 1e-12));
  EXPECT_FALSE(c.Project({0, 0, -1}));
}

TEST(Camera, UndistortInvertsDistort) {
  const CameraIntrinsics c = Distorted();
  for (double x = -0.35; x <= 0.35; x += 0.05) {
    for (double y = -0.3; y <= 0.3; y += 0.05) {
      const Vec2 xn(x, y);
      EXPECT_THAT(c.Undistort(c.Distort(xn)), test::IsNearVector(xn, 1e-10));
    }
  }
}

TEST(Camera, PixelRoundTrip) {
  const CameraIntrinsics c = Distorted();
  const Vec3 p(0.3, -0.2, 1.5);
  const Vec2 px = *c.Project(p);
  const Vec3 ray = c.RayFromPixel(px);
  EXPECT_THAT(ray, test::IsNearVector(Vec3(p.normalized()), 1e-9));
}

TEST(Camera, YamlRoundTrip) {
  const std::string dir = test::MakeTempDir("camera");
  CameraIntrinsics c = Distorted();
  c.width = 800;
  c.height = 600;
  c.fx = 812.5;
  c.fy = 810.25;
  c.cx = 401.5;
  c.cy = 299.0;
  WriteCameraYaml(dir + "/cam.yaml", c);
  const CameraIntrinsics r = ReadCameraYaml(dir + "/cam.yaml");
  EXPECT_EQ(r.width, 800);
  EXPECT_EQ(r.height, 600);
  EXPECT_DOUBLE_EQ(r.fx, c.fx);
  EXPECT_DOUBLE_EQ(r.cy, c.cy);
  EXPECT_DOUBLE_EQ(r.distortion[0], c.distortion[0]);
}

TEST(Camera, YamlErrorsNameFileAndField) {
  const std::string dir = test::MakeTempDir("camera_bad");
  const std::string path = dir + "/bad.yaml";
  std::ofstream(path) << "%YAML:1.0\nimage_width: 640\n";
  try {
    ReadCameraYaml(path);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr(path));
    EXPECT_THAT(e.what(), testing::HasSubstr("image_height"));
  }
  EXPECT_THROW(ReadCameraYaml(dir + "/missing.yaml"), Error);
  std::ofstream(dir + "/garbage.yaml") << "\x01\x02 not yaml {{{";
  EXPECT_THROW(ReadCameraYaml(dir + "/garbage.yaml"), Error);
}

TEST(Camera, YamlWithSeveralDirectivesIsRefusedBeforeOpenCvSeesIt) {
  // Fuzz finding 5: OpenCV 4.6's parser never returns on such a file; the reader must
  // refuse it at once, naming the file and the line.
  const std::string dir = test::MakeTempDir("camera_directives");
  const std::string path = dir + "/two.yaml";
  std::ofstream(path) << "%YAML:1.0\n---\n----i%YAML:1.0\nimage_width: 640\n";
  EXPECT_THAT([&] { ReadCameraYaml(path); },
              testing::ThrowsMessage<Error>(testing::HasSubstr(path + ":3: a %YAML directive")));
  std::ofstream(dir + "/markers.yaml") << "%YAML:1.0\n---\nimage_width: 640\n---\n";
  EXPECT_THAT([&] { ReadCameraYaml(dir + "/markers.yaml"); },
              testing::ThrowsMessage<Error>(testing::HasSubstr(":4: one '---' document marker")));
  // What OpenCV writes still reads (YamlRoundTrip), and so does a file without a header.
  CameraIntrinsics c;
  WriteCameraYaml(dir + "/ok.yaml", c);
  EXPECT_NO_THROW(ReadCameraYaml(dir + "/ok.yaml"));
}

TEST(Camera, ValidateRejectsNonsense) {
  CameraIntrinsics c;
  c.fx = -1;
  EXPECT_THROW(c.Validate(), Error);
  c = CameraIntrinsics();
  c.cx = 5000;
  EXPECT_THROW(c.Validate(), Error);
}

}  // namespace
}  // namespace verge
