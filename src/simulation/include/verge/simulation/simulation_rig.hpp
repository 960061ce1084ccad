// Calibration and measurement set-ups on a simulated head, for `verge measure`,
// `verge calibrate` and benchmarks: either rendered (SimulatedHead: images of the mockup and
// of the planar targets, detected by the junction tracker, the cross detector and OpenCV's
// checkerboard finder) or synthetic (GeometricHead: no images; the detectors project the
// truth and add the scene's noise). Both run the same calibration and verging code.
// The targets are placed relative to the TRUE head (a person puts a plate "in front of the
// head"); everything the methods estimate comes from the images (or their synthetic
// stand-ins) and the encoders.
#pragma once

#include <memory>
#include <vector>

#include "verge/cad/model.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/as_built.hpp"
#include "verge/simulation/geometric_head.hpp"
#include "verge/simulation/scene.hpp"
#include "verge/simulation/simulated_head.hpp"

namespace verge::simulation {

enum class Observer { kRendered, kSynthetic };
const char* ObserverName(Observer observer);

struct CameraCalibrationSet {
  bool ok = false;
  measurement::CameraCalibrationResult left, right;
  measurement::StereoCalibrationResult stereo;
  measurement::JointVector encoders =
      measurement::JointVector::Zero();  // head setting of the stereo calibration
  std::string message;
};

struct RigOptions {
  int board_views = 12;            // checkerboard poses for the camera calibration
  double board_distance_m = 0.75;  // mean distance of the board
  double corner_sigma_px = 0.05;   // synthetic corner noise (rendered: what cornerSubPix gets)
  double cross_sigma_px = 0.05;    // synthetic cross-centre noise
  double plate_distance_m = 0.7;   // three-crosses plate in front of the head
  double plate_offset_m = 0.03;    // lateral offset ("roughly in front")
  void Validate() const;
};

class SimulationRig {
 public:
  // `world`: the structure as built (as_built.hpp), rendered and measured instead of the
  // CAD model when given; the CAD tracker still predicts from `model`.
  SimulationRig(std::shared_ptr<const cad::Model> model, const Scene& scene, Observer observer,
                std::uint64_t seed, RigOptions options = {},
                std::shared_ptr<const AsBuiltWorld> world = nullptr);

  measurement::HeadDriver& head();
  Observer observer() const { return observer_; }
  const Scene& scene() const { return scene_; }
  void SetRobotPose(const Pose3& world_T_robot);
  // Ground truth.
  Pose3 WorldTHeadTrue() const;
  measurement::JointVector TrueJointAngles() const;

  // Checkerboard views in front of the head at pan = tilt = 0 with the vergence encoders at
  // `vergence_encoders` (the setting the photogrammetry will use), then calibrateCamera per
  // camera and stereoCalibrate. `believed` only supplies the joint zeros for the pointing.
  CameraCalibrationSet CalibrateCameras(const measurement::HeadCalibration& believed,
                                        const Vec2& vergence_encoders, std::uint64_t seed);
  // Hard stops and the three-crosses plate (section II.B) with the intrinsics of `believed`.
  measurement::HeadCalibrationSummary CalibrateHead(
      const measurement::HeadCalibration& believed,
      const measurement::VergenceCalibrationOptions& options);
  // Section II.B, then the camera mounts (mount_calibration.hpp) with a checkerboard fixed
  // mount_options.board_distance_guess_m in front of the head (board_points empty: the
  // rig's board). The summary's `calibrated` is the mount calibration's when it succeeds;
  // when it fails, the section II.B result with summary.ok false and the reason.
  measurement::HeadCalibrationSummary CalibrateHead(
      const measurement::HeadCalibration& believed,
      const measurement::VergenceCalibrationOptions& options,
      const measurement::MountCalibrationOptions& mount_options);
  // Only the mount step, from `believed` (pan/tilt zeros and intrinsics calibrated).
  measurement::MountCalibrationSummary CalibrateMounts(
      const measurement::HeadCalibration& believed, measurement::MountCalibrationOptions options);
  // A detector of junction `junction_id` (world position `p_in_world`): the CAD tracker on
  // rendered images (prediction from world_T_head_believed and `believed`), or the truth
  // projection plus the scene's centring noise.
  std::unique_ptr<measurement::JunctionDetector> MakeJunctionDetector(
      int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_believed,
      const measurement::HeadCalibration& believed, std::uint64_t seed);
  // Pointing for photogrammetry (measurement::ShootParallelStereo on the rig's head):
  // pan/tilt aimed at p_in_head (believed kinematics) with the vergence encoders at
  // `vergence_encoders`, one frame, the junction detected in both images. False (and the
  // reason) when the move, the grab, the prediction or a detection fails.
  bool ShootParallel(measurement::JunctionDetector& detector,
                     const measurement::HeadCalibration& believed, const Vec3& p_in_head,
                     const Vec2& vergence_encoders, Vec2* pixel_left, Vec2* pixel_right,
                     measurement::JointVector* encoders, std::string* message);

 private:
  void PlaceTargets(const std::vector<PlanarTarget>& targets_in_head);
  std::shared_ptr<const cad::Model> model_;
  std::shared_ptr<const AsBuiltWorld> world_;
  Scene scene_;
  Observer observer_;
  RigOptions options_;
  std::uint64_t seed_;
  std::unique_ptr<SimulatedHead> sim_;
  std::unique_ptr<GeometricHead> geo_;
  Pose3 world_T_robot_;
  std::vector<PlanarTarget> targets_in_head_;
  Rng rng_;
};

}  // namespace verge::simulation
