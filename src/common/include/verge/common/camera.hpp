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

// OpenCV FileStorage YAML, the layout of OpenCV's calibration tools:
//   image_width, image_height, camera_matrix (3x3), distortion_coefficients (1x5 or 5x1,
//   also 4, 8, 12 or 14 long: terms past k3 must be zero here).
// Throws verge::Error naming the file and the missing or malformed field.
CameraIntrinsics ReadCameraYaml(const std::string& path);
void WriteCameraYaml(const std::string& path, const CameraIntrinsics& camera);

}  // namespace verge
