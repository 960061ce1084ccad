// Head calibration (paper section II.B):
//  1. pan and tilt zeros from the mechanical hard stops: the encoder midpoint of the two
//     stops of each axis is its zero (the stops are symmetric about the true zero);
//  2. vergence zeros from the three-crosses plate (Fig. 3): the plate stands roughly in
//     front of the head, on the horizontal plane of the cameras, its three equally spaced
//     crosses along a horizontal line. Each camera centres the central cross (closed loop on
//     its vergence joint, using only the image centre) and estimates its distance to it
//     from the three crosses and their known spacing. The head pans until the two distances
//     are equal; the virtual triangle (left camera, right camera, central cross; sides b,
//     d_left, d_right) then gives the true vergence angle of each camera, and the encoder
//     readings minus those angles are the vergence zeros. Each camera's yaw misalignment on
//     its vergence axis is absorbed into its zero (the calibrated geometry has zero mount
//     yaw): after calibration it no longer biases the verging measurement.
// Angles in radians; distances in metres.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>

#include "verge/common/image.hpp"
#include "verge/common/log.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/mount_calibration.hpp"

namespace verge::measurement {

// Finds the three crosses (left, centre, right as seen in the image: increasing x) of the
// calibration plate in one image of a stereo frame. Returns false with a reason.
class CrossDetector {
 public:
  virtual ~CrossDetector() = default;
  virtual bool Detect(const StereoFrame& frame, Side side, std::array<Vec2, 3>* pixels,
                      std::string* reason) = 0;
};

// On real (or rendered) images: a bright plate with three dark crosses. The plate is the
// largest bright region (Otsu threshold); the crosses are the three largest dark regions
// inside it, of similar size; each centre is the darkness-weighted centroid of its region
// (a symmetric cross's centroid is its centre).
class ImageCrossDetector : public CrossDetector {
 public:
  bool Detect(const StereoFrame& frame, Side side, std::array<Vec2, 3>* pixels,
              std::string* reason) override;
};

// A simulation tool: the crosses where the true cameras project them (`truth`), plus
// Gaussian noise of sigma_px.
class SyntheticCrossDetector : public CrossDetector {
 public:
  using TruthPixels = std::function<std::optional<std::array<Vec2, 3>>(Side side)>;
  SyntheticCrossDetector(TruthPixels truth, double sigma_px, std::uint64_t seed);
  bool Detect(const StereoFrame& frame, Side side, std::array<Vec2, 3>* pixels,
              std::string* reason) override;

 private:
  TruthPixels truth_;
  double sigma_px_;
  Rng rng_;
};

// Distance (m) from a camera's optical centre to the central one of three collinear,
// equally spaced points (spacing_m), from the unit rays to them (camera frame): the
// rays fix the ratios of the three depths (A + C = 2 B), the spacing the scale. nullopt
// when the rays are degenerate.
std::optional<double> DistanceToCentralCross(const std::array<Vec3, 3>& rays, double spacing_m);

struct HardStopSummary {
  bool ok = false;
  JointVector joint_zero = JointVector::Zero();  // pan and tilt filled, vergence 0
  // Encoder readings at the stops: [joint][0] = negative, [joint][1] = positive.
  double stops[2][2] = {{0, 0}, {0, 0}};
  std::string message;
};
// Section II.B part 1. Moves pan and tilt to each hard stop and back to the midpoint.
HardStopSummary CalibratePanTiltZeros(HeadDriver& head);

struct VergenceCalibrationOptions {
  double cross_spacing_m = 0.2;  // distance between neighbouring crosses on the plate
  // Rough distance of the plate: the cameras start verged on a point this far ahead.
  double plate_distance_guess_m = 0.7;
  // A camera that does not see all three crosses when the centring starts (the plate put off
  // the middle, a mount yaw, a pan step) turns its own vergence by +-1, +-2, ...
  // +-plate_search_steps times plate_search_step_rad, the other camera staying, until it
  // does, as a person turns a camera towards the plate. Once per centring; 0 steps: none.
  double plate_search_step_rad = DegToRad(1.5);
  int plate_search_steps = 4;
  int max_centring_iterations = 30;
  int equalise_iterations = 4;      // pan corrections to make the distances equal
  double equal_tolerance_m = 2e-4;  // |d_left - d_right| accepted as equal
  // Frames averaged for each distance measurement: the lateral position of the cross, and
  // with it the difference of the two zeros, comes from d_left - d_right through 1/b, so
  // cross noise sigma gives a zero error of about sqrt(2) sigma_d / b per frame.
  int averaging_frames = 8;
  Logger logger;
  void Validate() const;  // throws verge::Error naming the option
};

struct VergenceCalibrationSummary {
  bool ok = false;
  double zero_left_rad = 0.0, zero_right_rad = 0.0;          // vergence encoder zeros
  double distance_left_m = 0.0, distance_right_m = 0.0;      // to the central cross, at the end
  double vergence_left_rad = 0.0, vergence_right_rad = 0.0;  // true angles from the triangle
  JointVector encoders = JointVector::Zero();                // at the final centring
  int frames = 0;
  std::string message;
};
// Section II.B part 2. `calibration` supplies the intrinsics (only to turn pixels into
// rays), the baseline and the pan/tilt zeros (run CalibratePanTiltZeros first); the head
// is moved to pan = tilt = 0 (true angles) and the vergence loops start verged on a point
// plate_distance_guess_m ahead. The plate must be seen by both cameras.
VergenceCalibrationSummary CalibrateVergenceZeros(HeadDriver& head, CrossDetector& detector,
                                                  const HeadCalibration& calibration,
                                                  const VergenceCalibrationOptions& options);

struct HeadCalibrationSummary {
  bool ok = false;
  HardStopSummary hard_stops;
  VergenceCalibrationSummary vergence;
  // The calibrated head: `nominal` with joint_zero from the calibration and the mount yaws
  // set to zero (absorbed into the vergence zeros).
  HeadCalibration calibrated;
  // The camera mounts (mount_calibration.hpp), when that step ran after section II.B
  // (SimulationRig::CalibrateHead with a MountCalibrationOptions, `verge calibrate`); then
  // `calibrated` is mounts.calibrated. mounts.views == 0 and an empty message: not run.
  MountCalibrationSummary mounts;
  double head_time_s = 0.0;
  std::string message;
  std::string BriefReport() const;
};
// Both parts in order.
HeadCalibrationSummary CalibrateHead(HeadDriver& head, CrossDetector& detector,
                                     const HeadCalibration& nominal,
                                     const VergenceCalibrationOptions& options);

// Calibrated-head file (JSON, docs/measurement.md "Calibrated head file"): the geometry
// with joint zeros in degrees, robot_T_head, and the two camera YAMLs by path (relative
// to the file). Write throws verge::Error when a file cannot be written; Read names the
// file and field on any error.
void WriteHeadCalibration(const std::string& path, const HeadCalibration& calibration,
                          const std::string& left_yaml, const std::string& right_yaml);
HeadCalibration ReadHeadCalibration(const std::string& path);

}  // namespace verge::measurement
