// The single-junction study: the head measures one CAD junction at a time by each method,
// against the truth. One code path places the robot (JunctionTarget), calibrates each
// method as its user does (CalibrateForStudy: the `verge calibrate` preset of
// user_calibration.hpp), measures the junction by every method (MeasureJunction) and scores
// it (error, range error from the cyclopean point, the 1-sigma depth limit). Two presets:
//  * the paper's section IV (RunPaper, `verge bench --paper`):
//    - Fig. 8: error against the initial misalignment (yaw) of the LEFT camera, -1.5..1.5
//      deg, all other imperfections off (the paper's theoretical case), for the verging loop
//      (section II.B absorbs the yaw into the vergence zero, then the camera mounts) and for
//      photogrammetry by formula (1) with calibrated intrinsics and pan/tilt zeros from the
//      hard stops; also the stronger baseline, cv::stereoCalibrate + triangulation.
//    - The table of section IV: error in % of the distance at about 1 m and >= 3 m (and
//      2 m), with the scene's realistic imperfections, against the paper's figures (verging
//      ~10 % at 1 m, ~5 % at >= 3 m; photogrammetry ~20 %) and the physical limit
//      (measurement::DepthSigmaLimit).
//    Junctions: those detectable from a few robot poses of the scene (the scene's robot pose
//    turned in steps of 45 deg), binned by range. The head's pose is known (the paper
//    measured it with a theodolite), so the loop starts from the true prediction. Each
//    setting (misalignment, or repeat of the table) gets its own rig and the seed
//    DeriveSeed(seed, setting): the result does not depend on the thread count.
//  * the sweep (RunSweep, `verge measure`): a junction and a robot pose inside the model's
//    box that sees it at a given range are drawn (detectable by the localiser's selection
//    rules), the robot's pose guess 1 cm / 0.3 deg off; sweeps over the range and over an
//    extra left-camera yaw added AFTER a first calibration (verging-stale keeps that one),
//    on the synthetic observer, and over the range on rendered images.
// Ranges are from the cyclopean point (midway between the optical centres at the zero
// setting), where the depth limit of docs/method.md is taken.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/log.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

// ---------------------------------------------------------------------------------------
// The building blocks.

enum class JunctionMethod {
  kVerging,         // closed loop (paper III), M from the head model, calibrated head
  kVergingProbe,    // closed loop, M from probing moves, calibrated head
  kVergingIib,      // closed loop, head calibrated by section II.B alone (stereo gate off)
  kVergingStale,    // closed loop, the calibration made before the extra misalignment
  kPhotogrammetry,  // one shot at the parallel setting, formula (1)
  kTriangulation,   // the same shot, cv::stereoCalibrate + triangulation
};
// "verging", "verging-probe", "verging-iib", "verging-stale", "photogrammetry",
// "triangulation".
const char* JunctionMethodName(JunctionMethod method);

// Which experiment a measurement belongs to.
enum class StudyExperiment {
  kFig8,          // paper: error against the left camera's yaw
  kTable,         // paper: the table of section IV
  kDistance,      // sweep: error against the range
  kMisalignment,  // sweep: error against an extra left-camera yaw after calibration
};
// "fig8", "table", "distance", "misalignment".
const char* StudyExperimentName(StudyExperiment experiment);

// The outcome of one measurement.
enum class JunctionStatus {
  kOk,
  // The verging loop's statuses (measurement::VergeStatus) other than converged.
  kNotConverged,
  kJunctionNotFound,  // also a photogrammetry shot that found no junction
  kJointLimit,
  kHeadFault,
  kNoFixation,
  kStereoMismatch,
  // The stereo shot's.
  kNoDisparity,          // formula (1) has no disparity
  kTriangulationFailed,  // the triangulation is not finite
  kNoStereoCalibration,  // cv::stereoCalibrate failed: no triangulation
  kNotFinite,            // a method reported a point that is not finite
  // Not measured: the method's calibration failed (FixStatusName(kCalibrationFailed)).
  kCalibrationFailed,
};
// "OK", the VergeStatusName of the loop's statuses, "NO_DISPARITY", "TRIANGULATION_FAILED",
// "NO_STEREO_CALIBRATION", "NOT_FINITE", "CALIBRATION_FAILED".
const char* JunctionStatusName(JunctionStatus status);
// The study status of a loop that ended with `status` (kConverged: kOk).
JunctionStatus JunctionStatusFromVerge(measurement::VergeStatus status);

// What each method believes after its user calibrated the head (CalibrateAsUser with the
// stereo baseline and the camera mounts).
struct StudyCalibration {
  bool ok = false;
  std::string message;                   // why not ok
  measurement::HeadCalibration verging;  // intrinsics + section II.B + mounts
  measurement::HeadCalibration ii_b;     // intrinsics + section II.B alone (no mount step)
  // Photogrammetry: the calibrated intrinsics and baseline, pan/tilt zeros from the hard
  // stops; the vergence encoders at zero are taken as parallel (where the cameras were
  // calibrated, `stereo`).
  measurement::HeadCalibration photogrammetry;
  bool stereo_ok = false;
  measurement::StereoCalibrationResult stereo;  // cv::stereoCalibrate at encoders zero
};

// Calibrates `rig` (moves its head, advances its streams). `truth`: every belief is the
// true head (separates the calibration's error from the measurement's); the cameras are
// still calibrated for the triangulation. Streams: DeriveSeed(seed, 2) and (seed, 3).
StudyCalibration CalibrateForStudy(simulation::SimulationRig& rig, const simulation::Scene& scene,
                                   bool truth, std::uint64_t seed, const Logger& logger);

// Where the robot stands to measure one junction.
struct JunctionTarget {
  Pose3 world_T_robot = Pose3::Identity();
  int junction_id = -1;
  Vec3 p_in_world = Vec3::Zero();
};

// Range of `p_in_head` from the cyclopean point of `head` (metres).
double CyclopeanRange(const measurement::HeadCalibration& head, const Vec3& p_in_head);

// One single-junction measurement by one method.
struct JunctionMeasurement {
  StudyExperiment experiment = StudyExperiment::kTable;
  simulation::Observer observer = simulation::Observer::kSynthetic;
  int setting = 0;                  // paper: misalignment index (fig8) or repeat (table)
  int trial = 0;                    // sweep: trial of the cell
  double misalignment_deg = 0.0;    // extra left-camera yaw (fig8, misalignment sweep)
  double nominal_distance_m = 0.0;  // sweep: the cell's distance
  JunctionMethod method = JunctionMethod::kVerging;
  int junction_id = -1;
  double distance_m = 0.0;  // true range from the cyclopean point
  JunctionStatus status = JunctionStatus::kCalibrationFailed;
  std::string message;  // why, when not ok
  bool ok() const { return status == JunctionStatus::kOk; }
  int iterations = 0, frames = 0;
  double head_time_s = 0.0;
  double error_m = 0.0;        // |p_est - p_true| (head frame); 0 when not ok
  double range_error_m = 0.0;  // range(p_est) - range(p_true) (signed); 0 when not ok
  double sigma_m = 0.0;        // the method's 1-sigma along the line of sight; 0 when not ok
  double limit_m = 0.0;        // the 1-sigma depth limit at distance_m (DepthSigmaLimit)
  double error_percent() const { return 100.0 * error_m / distance_m; }
};

struct MeasureJunctionOptions {
  std::vector<JunctionMethod> methods;
  // The robot's pose guess about the true head pose: 1-sigma per axis (0: the true pose).
  double guess_sigma_m = 0.0, guess_sigma_rad = 0.0;
};

// Places the robot at `target` and measures the junction by each method, scored against the
// truth; `base` gives the study fields (experiment, setting, ...). `stale` is needed for
// kVergingStale only. A calibration that is not ok gives CALIBRATION_FAILED
// (FixStatus::kCalibrationFailed) measurements.
std::vector<JunctionMeasurement> MeasureJunction(
    simulation::SimulationRig& rig, const simulation::Scene& scene, const StudyCalibration& current,
    const StudyCalibration* stale, const JunctionTarget& target,
    const MeasureJunctionOptions& options, const JunctionMeasurement& base, std::uint64_t seed);

// ---------------------------------------------------------------------------------------
// The paper's preset (section IV).

struct PaperOptions {
  std::string scene_path;
  std::uint64_t seed = 1;
  int threads = 0;  // 0 = all cores
  bool rendered =
      false;  // rendered images + CAD junction tracker instead of the synthetic detector
  // Left-camera yaws of Fig. 8, rad (-1.5 to 1.5 deg in steps of 0.25 deg).
  std::vector<double> misalignments_rad{
      DegToRad(-1.5),  DegToRad(-1.25), DegToRad(-1.0), DegToRad(-0.75), DegToRad(-0.5),
      DegToRad(-0.25), DegToRad(0.0),   DegToRad(0.25), DegToRad(0.5),   DegToRad(0.75),
      DegToRad(1.0),   DegToRad(1.25),  DegToRad(1.5)};
  int junctions_per_bin = 6;  // per distance bin (~1 m, ~2 m, >= 3 m)
  int table_repeats = 4;      // independent rigs (calibration + noise) for the table
  // "rig": each method calibrated as its user would (above); "truth": both given the true
  // head (separates the calibration's error from the measurement's). A setting whose "rig"
  // calibration fails is not measured: its measurements have status CALIBRATION_FAILED
  // (FixStatus::kCalibrationFailed).
  std::string head_calibration = "rig";
  // Where the calibration rig puts its checkerboard and three-crosses plate.
  simulation::RigOptions rig;
  ProgressCallback progress;
  Logger logger;
  void Validate() const;
};

using PaperMeasurement = JunctionMeasurement;

struct PaperBin {
  std::string label;  // "~1 m", "~2 m", ">=3 m"
  double lo_m = 0, hi_m = 0;
};

struct PaperResult {
  PaperOptions options;
  std::vector<PaperBin> bins;
  std::vector<PaperMeasurement> measurements;
  double baseline_m = 0.18, focal_px = 800, vergence_resolution_rad = 0, centring_px = 0.1;
  double wall_time_s = 0.0;
};

PaperResult RunPaper(const PaperOptions& options);
// Mean error (%) of `method` in `experiment` over the OK measurements matching the filter
// (misalignment index, or -1 for all; distance bin [lo, hi)); NaN when there are none.
double MeanErrorPercent(const PaperResult& r, StudyExperiment experiment, JunctionMethod method,
                        int setting, double lo_m, double hi_m, int* count = nullptr);
// The paper's figures (section IV) for a bin label; NaN where the paper gives none.
struct PaperClaim {
  double verging_percent, photogrammetry_percent;
};
PaperClaim ClaimFor(const std::string& label);
// The 1-sigma depth limit (encoder quantisation + centring noise, DepthSigmaLimit) at
// `distance_m`, in % of the distance, for the result's head.
double LimitPercent(const PaperResult& r, double distance_m);

// ---------------------------------------------------------------------------------------
// The sweep preset (`verge measure`).

struct SweepOptions {
  std::string scene_path;
  std::uint64_t seed = 1;
  std::vector<double> distances_m;           // synthetic distance sweep (>= 0.45 m)
  std::vector<double> misalignments_rad;     // synthetic misalignment sweep, rad (|m| <= 10 deg)
  double misalignment_distance_m = 2.0;      // distance of the misalignment sweep
  std::vector<double> rendered_distances_m;  // rendered distance sweep (may be empty)
  int trials = 4;                            // junctions per synthetic cell
  int rendered_trials = 1;                   // junctions per rendered distance
  ProgressCallback progress;
  Logger logger;
  void Validate() const;
};

struct SweepResult {
  SweepOptions options;
  std::vector<JunctionMeasurement> measurements;
  // The scene's head, for the limits of the report.
  double baseline_m = 0.18, focal_px = 800, vergence_resolution_rad = 0, centring_px = 0.1;
};

// The methods of the sweep, in report order.
std::vector<JunctionMethod> SweepMethods();

// The synthetic distance and misalignment sweeps, then the rendered distance sweep. Throws
// when the first calibration fails (nothing to compare with).
SweepResult RunSweep(const SweepOptions& options);

}  // namespace verge::evaluation
