// verge calibrate as a user runs it: the files it writes read back, the ROS camera_info pair
// carries the calibrated head's stereo extrinsics.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "run_command.hpp"
#include "support/test_support.hpp"
#include "verge/common/camera.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::cli {
namespace {

// The 12 numbers of `projection_matrix: ... data: [...]` in a camera_info YAML.
std::vector<double> ProjectionOf(const std::string& path) {
  std::ifstream f(path);
  std::stringstream text;
  text << f.rdbuf();
  const std::string s = text.str();
  const std::size_t key = s.find("projection_matrix:");
  EXPECT_NE(key, std::string::npos) << path;
  const std::size_t open = s.find('[', key), close = s.find(']', key);
  std::string numbers = s.substr(open + 1, close - open - 1);
  for (char& c : numbers)
    if (c == ',') c = ' ';
  std::istringstream in(numbers);
  std::vector<double> out;
  for (double v; in >> v;) out.push_back(v);
  return out;
}

TEST(CalibrateCommand, WritesOpenCvAndCameraInfoFilesThatAgree) {
  const std::string dir = test::MakeTempDir("calibrate_cli");
  int code = -1;
  // The synthetic observer (no images) with few views: seconds, and every file is written.
  RunSubcommand(
      "calibrate", SetupCalibrate,
      {"--simulation", "synthetic", "-q", "--views", "6", "--mount-views", "8", "--out", dir},
      &code);
  ASSERT_EQ(code, 0);
  const measurement::HeadCalibration head = measurement::ReadHeadCalibration(dir + "/head.json");
  for (const char* side : {"left", "right"}) {
    CameraFileLayout opencv_layout, ros_layout;
    const CameraIntrinsics a = ReadCameraYaml(dir + "/" + side + ".yaml", &opencv_layout);
    const CameraIntrinsics b = ReadCameraYaml(dir + "/" + side + "_camera_info.yaml", &ros_layout);
    EXPECT_EQ(opencv_layout, CameraFileLayout::kOpenCv);
    EXPECT_EQ(ros_layout, CameraFileLayout::kRosCameraInfo);
    // Both written with 17 significant digits from the same numbers.
    EXPECT_NEAR(a.fx, b.fx, 1e-9);
    EXPECT_NEAR(a.cy, b.cy, 1e-9);
    EXPECT_NEAR(a.distortion[0], b.distortion[0], 1e-12);
  }
  // P_right = K_right [R | t] with (R, t) = right_T_left of the calibrated head at zero
  // joint angles: t_x is minus the baseline (0.18 m in the mockup, moved by the mount
  // offsets of under a millimetre).
  const measurement::HeadKinematics k(head.geometry);
  const measurement::JointVector zero = measurement::JointVector::Zero();
  const Pose3 right_T_left = k.HeadTCamera(zero, measurement::Side::kRight).inverse() *
                             k.HeadTCamera(zero, measurement::Side::kLeft);
  const std::vector<double> p = ProjectionOf(dir + "/right_camera_info.yaml");
  ASSERT_EQ(p.size(), 12u);
  const Vec3 k_t = Vec3(p[3], p[7], p[11]);
  Mat3 kr;
  kr << head.right.fx, 0, head.right.cx, 0, head.right.fy, head.right.cy, 0, 0, 1;
  const Vec3 t = kr.inverse() * k_t;
  EXPECT_LT((t - right_T_left.translation()).norm(), 1e-9);
  EXPECT_NEAR(t.x(), -head.geometry.baseline_m, 2e-3);
  const std::vector<double> p_left = ProjectionOf(dir + "/left_camera_info.yaml");
  ASSERT_EQ(p_left.size(), 12u);
  EXPECT_EQ(p_left[3], 0.0);  // P_left = K_left [I | 0]
}

}  // namespace
}  // namespace verge::cli
