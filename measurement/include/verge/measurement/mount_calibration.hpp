// Camera mount calibration (hand-eye): where each camera sits on its vergence axis.
//
// Section II.B of the paper finds the vergence zeros with the three-crosses plate, taking
// each optical centre to lie on its vergence axis. A real camera's centre is a millimetre
// or so off that axis, and the triangle reads a depth offset of the centres as a lateral
// offset of the cross: about 0.5 deg of vergence zero per mm at 0.7 m, which biases every
// verged range by ~Z^2 / b * error. This step measures the mounts instead of assuming them:
// a checkerboard stands still in front of the head while the head moves pan, tilt and both
// vergence joints through a set of settings; the board corners seen by both cameras at
// every setting, the encoder readings and the kinematic chain of kinematics.hpp give, by
// bundle adjustment, each camera's
//   - vergence zero change (its mount yaw is the same rotation and is absorbed into it),
//   - mount pitch and roll,
//   - optical-centre offset from the nominal point of its vergence axis (verge frame),
// and corrections of its intrinsics (principal point, focal scale, k1, k2, p1, p2), with the
// board's pose at each placement as a nuisance parameter. Initial values come from cv::solvePnP per
// view and cv::calibrateHandEye per camera; Ceres refines the reprojection error of every corner,
// with one joint-angle correction per view held by a prior of the encoder quantisation (sigma =
// resolution / sqrt(12): the shaft lies anywhere inside its count), so that the covariance is
// honest. The corner noise is re-estimated from the residuals and the problem solved again with it.
// Preconditions: the pan and tilt zeros are known (hard stops: they are not observable
// against a board whose pose is free), the intrinsics are calibrated (their principal point
// error is absorbed into the mounts consistently), the board is fixed relative to the head
// and seen by both cameras with the head aimed straight ahead at each placement's distance.
// Angles in radians, distances in metres, pixels in the calibrated images.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "verge/common/log.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::measurement {

// Finds the board's inner corners in one image of a stereo frame, in the order of the
// board points (PlanarTarget::FeaturePoints: row-major). False with a reason.
class BoardDetector {
 public:
  virtual ~BoardDetector() = default;
  virtual bool Detect(const StereoFrame& frame, Side side, std::vector<Vec2>* corners,
                      std::string* reason) = 0;
};

// On real (or rendered) images: OpenCV's checkerboard finder with sub-pixel refinement
// (photogrammetry.hpp DetectCheckerboard); rows x cols inner corners.
class ImageBoardDetector : public BoardDetector {
 public:
  ImageBoardDetector(int rows, int cols) : rows_(rows), cols_(cols) {}
  bool Detect(const StereoFrame& frame, Side side, std::vector<Vec2>* corners,
              std::string* reason) override;

 private:
  int rows_, cols_;
};

// A simulation tool: the corners where the true cameras project them (`truth`, nullopt
// when the board is not wholly in view) plus Gaussian noise of sigma_px.
class SyntheticBoardDetector : public BoardDetector {
 public:
  using TruthPixels = std::function<std::optional<std::vector<Vec2>>(Side side)>;
  SyntheticBoardDetector(TruthPixels truth, double sigma_px, std::uint64_t seed);
  bool Detect(const StereoFrame& frame, Side side, std::vector<Vec2>* corners,
              std::string* reason) override;

 private:
  TruthPixels truth_;
  double sigma_px_;
  std::uint64_t seed_;
  std::uint64_t calls_ = 0;
};

struct MountCalibrationOptions {
  // The board's corners in its own frame (m), at least 6, not all collinear.
  std::vector<Vec3> board_points;
  // One placement of the board per entry: straight ahead, roughly this far. Seen at one
  // distance only, a lateral offset of a camera and a turn of it (or a principal point
  // error) look alike; two distances tell them apart. Each placement has its own board pose.
  std::vector<double> board_distances_guess_m = {0.7, 1.6};
  // Head settings per placement (the first is the centred one). The encoder quantisation
  // of each view averages out as 1/sqrt(views): 2 x 16 give the sum of the vergence zeros
  // to ~0.005 deg (a third of one fixation's noise) for ~10 s of head time.
  int views = 16;
  // Pan, tilt and each vergence joint are moved up to this far from the setting that
  // centres the board (uniform, seeded); every predicted corner must stay margin_px inside
  // both images, settings that would not are redrawn. rad (8 deg).
  double spread_rad = DegToRad(8.0);
  double margin_px = 12.0;
  double initial_corner_sigma_px = 0.1;  // weight of the first solve; then re-estimated
  // Mechanical tolerances (1 sigma priors, they keep weakly observed directions sane):
  double offset_prior_m = 0.005;  // optical centre from the nominal point on its axis
  // Mount pitch, roll and the vergence zero change: rad (5 deg).
  double angle_prior_rad = DegToRad(5.0);
  // The fit also corrects the calibrated intrinsics (the loop centres targets on the
  // principal point; an error there is not a camera turn over the whole image). Priors of
  // the corrections: principal point (px), focal scale (fraction), k1 and k2.
  double principal_point_prior_px = 5.0;
  double focal_scale_prior = 0.01;
  double distortion_prior = 0.05;
  // p1 and p2: near the image centre their error shifts the image as a principal point
  // error does, so the board alone barely tells them from cx, cy and the zeros; the prior
  // is the accuracy of a checkerboard calibration's p1, p2 (OpenCV's
  // stdDeviationsIntrinsics: 1e-4 to 3e-4 for a dozen views).
  double tangential_prior = 3e-4;
  double max_rms_px = 1.0;  // a larger corner RMS after the fit fails the step
  std::uint64_t seed = 1;   // the head settings drawn
  Logger logger;
  void Validate() const;  // throws verge::Error naming the option
};

struct CameraMountEstimate {
  double zero_change_rad = 0.0;  // added to the camera's vergence joint zero
  double pitch_rad = 0.0, roll_rad = 0.0;
  Vec3 offset_m = Vec3::Zero();  // optical centre offset in the verge frame
  // 1 sigma from ceres::Covariance (corner noise re-estimated, encoders quantised).
  double sigma_zero_rad = 0.0, sigma_pitch_rad = 0.0, sigma_roll_rad = 0.0;
  Vec3 sigma_offset_m = Vec3::Zero();
  // The hand-eye start (cv::calibrateHandEye on the solvePnP poses), for the report.
  double hand_eye_zero_change_rad = 0.0;
  Vec3 hand_eye_offset_m = Vec3::Zero();
  double rms_px = 0.0;  // corner reprojection RMS after the fit
  // Corrections of the input intrinsics (added to cx, cy; fx and fy times 1 + scale; added
  // to k1, k2 and p1, p2), already applied in MountCalibrationSummary::calibrated.
  Vec2 principal_point_change_px = Vec2::Zero();
  Vec2 sigma_principal_point_px = Vec2::Zero();
  double focal_scale_change = 0.0;
  Vec2 distortion_change = Vec2::Zero();
  Vec2 tangential_change = Vec2::Zero();  // added to p1, p2
};

struct MountCalibrationSummary {
  bool ok = false;
  CameraMountEstimate left, right;
  // The input calibration with the vergence zeros changed, the mount yaws zero (absorbed),
  // the mount pitch, roll and offsets estimated and the intrinsics corrected. Unchanged when
  // !ok.
  HeadCalibration calibrated;
  std::vector<Pose3> head_T_board;  // per placement
  // 1 sigma of the sum of the two vergence zeros (it sets the verged range) and of their
  // difference (it turns every verged point about the head: a lateral error, and the same
  // as a pan zero error), from the joint covariance.
  double sigma_zero_sum_rad = 0.0, sigma_zero_difference_rad = 0.0;
  double corner_sigma_px = 0.0;  // re-estimated from the residuals
  int views = 0;                 // settings with the board found in both cameras
  int frames = 0;                // frames grabbed
  int ceres_iterations = 0;
  std::string message;
  std::string BriefReport() const;
};

// `place_board(k)` is called before placement k (k = 0, 1, ...): the board must then stand
// still at board_distances_guess_m[k] until the next call; returning false aborts (the
// summary says so). Without a callback there must be one placement, already in place.
using PlaceBoard = std::function<bool(int placement)>;
MountCalibrationSummary CalibrateCameraMounts(HeadDriver& head, BoardDetector& detector,
                                              const HeadCalibration& calibration,
                                              const MountCalibrationOptions& options,
                                              const PlaceBoard& place_board = {});

}  // namespace verge::measurement
