// Pinhole camera with OpenCV's distortion model (k1, k2, p1, p2, k3), in the camera's
// optical frame (z forward, x right, y down). Pixels: origin at the centre of the top-left
// pixel, x to the right, y down (OpenCV convention).
#pragma once

#include <array>
#include <optional>
#include <string>

#include "verge/common/geometry.hpp"

namespace verge {

struct CameraIntrinsics {
  int width = 640;
  int height = 480;
  double fx = 800.0;  // focal length in pixels
  double fy = 800.0;
  double cx = 319.5;  // principal point, pixels
  double cy = 239.5;
  // OpenCV order: k1, k2, p1, p2, k3. All zero for an ideal pinhole.
  std::array<double, 5> distortion{0.0, 0.0, 0.0, 0.0, 0.0};

  // Throws verge::Error naming `what` when sizes or focal lengths are not positive,
  // the principal point is outside the image, or a number is not finite.
  void Validate(const std::string& what = "camera") const;
  bool HasDistortion() const;

  // Normalised image coordinates (x/z, y/z), undistorted -> distorted (OpenCV model).
  Vec2 Distort(const Vec2& xn) const;
  // Inverse of Distort by fixed-point iteration (as cv::undistortPoints); converges for
  // the moderate distortion of real lenses.
  Vec2 Undistort(const Vec2& xd) const;

  // Pixel of a point in the camera frame; nullopt when z <= 1e-9 (behind the camera).
  std::optional<Vec2> Project(const Vec3& p_in_cam) const;
  // Pixel of normalised undistorted coordinates.
  Vec2 PixelFromNormalized(const Vec2& xn) const;
  // Undistorted normalised coordinates of a pixel.
  Vec2 NormalizedFromPixel(const Vec2& pixel) const;
  // Unit ray in the camera frame through a pixel.
  Vec3 RayFromPixel(const Vec2& pixel) const;
  bool InImage(const Vec2& pixel, double margin = 0.0) const;
  // Image centre as the paper uses it for verging: the principal point (cx, cy).
  Vec2 Center() const { return {cx, cy}; }
};

// Camera files, two YAML layouts, told apart by content (the camera_matrix node):
//  * OpenCV FileStorage, the layout of OpenCV's calibration tools: image_width,
//    image_height, camera_matrix (!!opencv-matrix 3x3, with "dt"), distortion_coefficients
//    (1x5 or 5x1, also 4, 8, 12 or 14 long: terms past k3 must be zero here).
//  * ROS camera_info (camera_calibration_parsers): image_width, image_height, camera_name,
//    camera_matrix {rows: 3, cols: 3, data: [9]}, distortion_model (plumb_bob, or
//    rational_polynomial with terms past k3 zero), distortion_coefficients {rows, cols,
//    data}, rectification_matrix {3x3}, projection_matrix {3x4}. The intrinsics come from
//    camera_matrix and distortion_coefficients (the raw, unrectified camera);
//    rectification and projection are checked for shape and finiteness only.
enum class CameraFileLayout { kOpenCv, kRosCameraInfo };
// Throws verge::Error naming the file and the missing or malformed field.
CameraIntrinsics ReadCameraYaml(const std::string& path, CameraFileLayout* layout = nullptr);
// Writes the OpenCV FileStorage layout.
void WriteCameraYaml(const std::string& path, const CameraIntrinsics& camera);

// Writes the ROS camera_info layout. `projection` is the 3x4 projection matrix P (row-major);
// rectification R is the identity (verge's cameras are not rectified).
void WriteRosCameraInfoYaml(const std::string& path, const CameraIntrinsics& camera,
                            const std::string& camera_name,
                            const Eigen::Matrix<double, 3, 4>& projection);
// Both cameras of a stereo head as ROS camera_info files, with the stereo extrinsics in the
// projection matrices (the unrectified form of ROS' stereo convention, the left camera's
// optical frame as the stereo frame): P_left = K_left [I | 0], P_right = K_right [R | t]
// with (R, t) = right_T_left, mapping left optical coordinates to right optical ones.
void WriteStereoCameraInfoYaml(const std::string& left_path, const std::string& right_path,
                               const CameraIntrinsics& left, const CameraIntrinsics& right,
                               const Pose3& right_T_left, const std::string& camera_name);

}  // namespace verge
