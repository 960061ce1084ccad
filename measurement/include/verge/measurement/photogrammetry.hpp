// The photogrammetry baseline of the paper (sections I and IV): cameras calibrated as a
// user would (checkerboard views, OpenCV's calibrateCamera, after Heikkila and Silven
// 1997), then formula (1), which assumes parallel cameras perpendicular to the baseline;
// and a stronger baseline: full stereo calibration (cv::stereoCalibrate) and
// triangulation (cv::triangulatePoints). OpenCV stays out of this header.
// Pixels: distorted, as the camera sees them. Metres, radians.
#pragma once

#include <string>
#include <vector>

#include "verge/common/camera.hpp"
#include "verge/common/image.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/observation.hpp"

namespace verge::measurement {

// Inner corners of a rows x cols checkerboard (OpenCV pattern size (cols, rows)), refined
// to sub-pixel accuracy (cv::findChessboardCorners + cv::cornerSubPix), in OpenCV's order.
// False when the board is not found.
bool DetectCheckerboard(const Image& image, int rows, int cols, std::vector<Vec2>* corners);

struct CameraCalibrationResult {
  bool ok = false;
  CameraIntrinsics intrinsics;
  double rms_px = 0.0;  // reprojection RMS
  int views = 0;
  std::string message;
};
// cv::calibrateCamera on `views` (corner pixels of each view; board_points in the board
// frame, z = 0). k3 is fixed at zero (too few views to separate it from k1, k2).
CameraCalibrationResult CalibrateCamera(const std::vector<std::vector<Vec2>>& views,
                                        const std::vector<Vec3>& board_points, int width,
                                        int height);

struct StereoCalibrationResult {
  bool ok = false;
  CameraIntrinsics left, right;
  Pose3 right_T_left = Pose3::Identity();  // maps left-camera points to the right camera
  double rms_px = 0.0;
  int views = 0;
  std::string message;
};
// cv::stereoCalibrate with the per-camera intrinsics fixed (left/right from
// CalibrateCamera), on simultaneous views of the board.
StereoCalibrationResult CalibrateStereo(const std::vector<std::vector<Vec2>>& left_views,
                                        const std::vector<std::vector<Vec2>>& right_views,
                                        const std::vector<Vec3>& board_points,
                                        const CameraIntrinsics& left,
                                        const CameraIntrinsics& right);

// Formula (1): with undistorted normalised coordinates (calibrated intrinsics) and cameras
// assumed parallel, Z = d / (xl - xr), X = xl Z, Y = (yl + yr) / 2 Z in the left camera,
// moved to the head frame by head_T_cam_left (the kinematics at the head's encoders with the
// vergence at its "parallel" setting). Covariance by first-order propagation of sigma_px
// in the four pixel coordinates. Invalid (covariance infinite) when the disparity is <= 0.
PointObservation ParallelStereoPoint(const Vec2& pixel_left, const Vec2& pixel_right,
                                     const CameraIntrinsics& left, const CameraIntrinsics& right,
                                     double baseline_m, const Pose3& head_T_cam_left,
                                     double sigma_px);

// Linear triangulation (cv::triangulatePoints on undistorted normalised points) with the
// stereo calibration, then to the head frame by head_T_cam_left. Covariance as above.
PointObservation TriangulateStereoPoint(const Vec2& pixel_left, const Vec2& pixel_right,
                                        const StereoCalibrationResult& stereo,
                                        const Pose3& head_T_cam_left, double sigma_px);

// The bearings of a photogrammetry shot for the localisation solver: undistorted
// normalised coordinates of the junction in both cameras at `encoders`, covariance
// (sigma_px / f)^2 (the joint angles are quantised too: res^2/12 through dr/dq is added
// when resolution_rad is non-zero, as for verging).
BearingObservation PhotogrammetryBearing(const HeadCalibration& calibration,
                                         const JointVector& encoders,
                                         const JointVector& resolution_rad, const Vec2& pixel_left,
                                         const Vec2& pixel_right, double sigma_px);

}  // namespace verge::measurement
