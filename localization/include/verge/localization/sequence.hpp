// Walks: the legged robot stops at a sequence of ground-truth poses; between stops the
// odometry (with drift) predicts the next pose; each fix starts from the previous estimate
// composed with that odometry, with the propagated covariance as its prior.
// File format: JSON, documented in docs/localization.md ("Sequence file").
// Degrees in the file, radians in the structs.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/log.hpp"
#include "verge/localization/localizer.hpp"

namespace verge::localization {

struct WalkStop {
  double timestamp_s = 0.0;
  Pose3 world_T_robot = Pose3::Identity();  // ground truth, CAD frame
  // The robot was carried (or slipped) to this stop from the last one: the odometry saw no
  // motion and reports none, with the noise of a robot standing still (a kidnap).
  bool carried = false;
};

// Odometry drift: 1-sigma errors that grow with the distance walked since the last stop.
struct OdometryNoise {
  double translation_sigma_per_m = 0.02;  // m of error per m walked (each horizontal axis)
  double yaw_sigma_rad_per_m = 0.0175;    // rad of heading error per m walked (1 deg/m)
  // Roll, pitch and height come from the legs and the IMU: a small fixed sigma per stop.
  double tilt_sigma_rad = 0.0017;  // 0.1 deg
  double height_sigma_m = 0.005;
  void Validate() const;
};

struct Sequence {
  std::string source;      // the sequence file
  std::string scene_path;  // resolved relative to the sequence file
  Method method = Method::kVerging;
  // Which head model the software uses: "truth" (a perfect calibration), "nominal"
  // (uncalibrated: the scene's nominal head) or a calibrated head file written by
  // `verge calibrate --out DIR` (DIR/head.json; in the file, relative to the sequence file).
  std::string head_calibration = "truth";
  std::uint64_t seed = 1;
  OdometryNoise odometry;
  Vec6 initial_guess_error = Vec6::Zero();  // tangent (dt, dtheta) applied to stop 0
  double initial_sigma_translation_m = 0.3;
  double initial_sigma_rotation_rad = 0.1745;
  int max_junctions = 12;
  std::vector<WalkStop> stops;
  void Validate() const;
};

// Throws verge::Error naming the file and field on a missing, malformed or unknown field.
Sequence LoadSequence(const std::string& path);

struct StopResult {
  WalkStop truth;
  Pose3 guess = Pose3::Identity();
  Mat6 guess_covariance = Mat6::Identity();
  LocalizationSummary fix;
  PoseError error;                    // of fix.world_T_robot against the truth
  Vec6 error_tangent = Vec6::Zero();  // TangentBetween(truth, estimate)
  double nees = 0.0;                  // error_tangent^T P^-1 error_tangent (usable fixes)
};

struct WalkSummary {
  std::vector<StopResult> stops;
  int ok = 0, degraded = 0, lost = 0, rejected = 0;
  // Over the usable (OK or DEGRADED) fixes:
  double rms_translation_m = 0.0;
  double rms_rotation_rad = 0.0;
  // RMS of the predicted sigma (sqrt of the trace of the translation / rotation block):
  // what the covariance promises for the error norm.
  double predicted_translation_m = 0.0;
  double predicted_rotation_rad = 0.0;
  double mean_nees = 0.0;  // expected 6 for an honest covariance
  double head_time_s = 0.0;
  double motion_bound_s = 0.0;  // sum of the fixes' LocalizationSummary::motion_bound_s
  double compute_time_s = 0.0;
  bool failed() const { return ok + degraded == 0; }
  std::string BriefReport() const;
};

// Runs the walk through the localiser's tracking API: SetEstimate with the first guess,
// then at each later stop AddOdometry with the true motion plus odometry noise drawn from
// the sequence's seed, and LocalizeTracked (a usable fix replaces the estimate; past the
// others the estimate dead-reckons). Before each fix, set_robot_pose(truth) moves the
// (simulated) robot. Logs through `logger`.
WalkSummary RunWalk(const Sequence& sequence, Localizer& localizer,
                    const std::function<void(const Pose3& world_T_robot)>& set_robot_pose,
                    const ProgressCallback& progress = {}, const Logger& logger = {});

// TUM trajectory line: "timestamp tx ty tz qx qy qz qw".
std::string TumLine(double timestamp_s, const Pose3& pose);

}  // namespace verge::localization
