#include "verge/common/camera.hpp"

#include <fstream>
#include <sstream>
#include <vector>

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

// A camera_info file as camera_calibration_parsers writes it (ROS' camera_calibration).
constexpr const char* kRosCameraInfo =
    "image_width: 640\n"
    "image_height: 480\n"
    "camera_name: narrow_stereo/left\n"
    "camera_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [812.5, 0, 321.25, 0, 810.75, 238.5, 0, 0, 1]\n"
    "distortion_model: plumb_bob\n"
    "distortion_coefficients:\n"
    "  rows: 1\n"
    "  cols: 5\n"
    "  data: [-0.2, 0.05, 0.001, -0.0005, 0]\n"
    "rectification_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    "projection_matrix:\n"
    "  rows: 3\n"
    "  cols: 4\n"
    "  data: [812.5, 0, 321.25, 0, 0, 810.75, 238.5, 0, 0, 0, 1, 0]\n";

TEST(Camera, ReadsRosCameraInfoYaml) {
  const std::string dir = test::MakeTempDir("camera_ros");
  const std::string path = dir + "/left.yaml";
  std::ofstream(path) << kRosCameraInfo;
  CameraFileLayout layout = CameraFileLayout::kOpenCv;
  const CameraIntrinsics c = ReadCameraYaml(path, &layout);
  EXPECT_EQ(layout, CameraFileLayout::kRosCameraInfo);
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_DOUBLE_EQ(c.fx, 812.5);
  EXPECT_DOUBLE_EQ(c.fy, 810.75);
  EXPECT_DOUBLE_EQ(c.cx, 321.25);
  EXPECT_DOUBLE_EQ(c.cy, 238.5);
  EXPECT_DOUBLE_EQ(c.distortion[0], -0.2);
  EXPECT_DOUBLE_EQ(c.distortion[3], -0.0005);
  // The OpenCV layout is still told apart by its "dt" fields.
  WriteCameraYaml(dir + "/opencv.yaml", c);
  ReadCameraYaml(dir + "/opencv.yaml", &layout);
  EXPECT_EQ(layout, CameraFileLayout::kOpenCv);
}

TEST(Camera, RosCameraInfoErrorsNameFileAndField) {
  const std::string dir = test::MakeTempDir("camera_ros_bad");
  struct Case {
    std::string from, to, field;
  };
  const std::string good = kRosCameraInfo;
  for (const Case& k : std::vector<Case>{
           {"  data: [812.5, 0, 321.25, 0, 810.75, 238.5, 0, 0, 1]", "  data: [812.5, 0, 321.25]",
            "camera_matrix/data"},
           {"distortion_model: plumb_bob", "distortion_model: equidistant", "distortion_model"},
           {"  cols: 4", "  cols: 3", "projection_matrix"},
           {"  data: [-0.2, 0.05, 0.001, -0.0005, 0]", "  data: [-0.2, 0.05, x, -0.0005, 0]",
            "distortion_coefficients/data"},
           {"  rows: 1\n  cols: 5", "  rows: 100000\n  cols: 100000", "distortion_coefficients"}}) {
    std::string text = good;
    const size_t at = text.find(k.from);
    ASSERT_NE(at, std::string::npos) << k.from;
    text.replace(at, k.from.size(), k.to);
    const std::string path = dir + "/bad.yaml";
    std::ofstream(path) << text;
    try {
      ReadCameraYaml(path);
      FAIL() << "expected an error for " << k.field;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), testing::HasSubstr(path));
      EXPECT_THAT(e.what(), testing::HasSubstr(k.field));
    }
  }
}

TEST(Camera, StereoCameraInfoCarriesTheExtrinsicsInTheProjection) {
  const std::string dir = test::MakeTempDir("camera_ros_stereo");
  CameraIntrinsics left = Distorted(), right;
  right.fx = right.fy = 790.0;
  right.cx = 330.0;
  // The right camera 0.2 m to the left camera's right, verged 3 deg inwards.
  const Pose3 left_T_right = PoseFromXyzRpy(Vec3(0.2, 0.001, -0.002), Vec3(0.0, -0.0524, 0.0));
  const Pose3 right_T_left = left_T_right.inverse();
  WriteStereoCameraInfoYaml(dir + "/left.yaml", dir + "/right.yaml", left, right, right_T_left,
                            "head");
  CameraFileLayout layout = CameraFileLayout::kOpenCv;
  const CameraIntrinsics l = ReadCameraYaml(dir + "/left.yaml", &layout);
  EXPECT_EQ(layout, CameraFileLayout::kRosCameraInfo);
  const CameraIntrinsics r = ReadCameraYaml(dir + "/right.yaml");
  EXPECT_DOUBLE_EQ(l.distortion[1], left.distortion[1]);
  EXPECT_DOUBLE_EQ(r.fx, 790.0);
  // P_right applied to a point in the left optical frame gives its (undistorted) pixel in
  // the right camera: read P back from the file and compare with the intrinsics' projection.
  std::ifstream in(dir + "/right.yaml");
  std::string line;
  while (std::getline(in, line) && line != "projection_matrix:") {
  }
  while (std::getline(in, line) && line.rfind("  data: [", 0) != 0) {
  }
  std::istringstream numbers(line.substr(9));
  std::vector<double> p;
  for (double x; numbers >> x; numbers.ignore(1)) p.push_back(x);
  ASSERT_EQ(p.size(), 12u);
  const Vec3 x_left(0.3, -0.1, 2.0);
  const Vec3 x_right = right_T_left * x_left;
  const Vec3 h(p[0] * x_left.x() + p[1] * x_left.y() + p[2] * x_left.z() + p[3],
               p[4] * x_left.x() + p[5] * x_left.y() + p[6] * x_left.z() + p[7],
               p[8] * x_left.x() + p[9] * x_left.y() + p[10] * x_left.z() + p[11]);
  const Vec2 expected =
      r.PixelFromNormalized(Vec2(x_right.x() / x_right.z(), x_right.y() / x_right.z()));
  // %.17g keeps every digit: agreement to 1e-9 px.
  EXPECT_NEAR(h.x() / h.z(), expected.x(), 1e-9);
  EXPECT_NEAR(h.y() / h.z(), expected.y(), 1e-9);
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
