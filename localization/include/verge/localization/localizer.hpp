// The Localizer: the embeddable API of verge. From a pose guess it chooses
// CAD junctions, has the head measure them one after another, and fuses them into the
// robot's 6-DOF pose with a covariance.
//
//   auto map = std::make_shared<ModelJunctionMap>(model);
//   Localizer localizer(map, measurer, calibration, spec, options);
//   LocalizationSummary s = localizer.Localize(world_T_robot_guess, guess_covariance);
//   if (s.usable()) use(s.world_T_robot, s.covariance_xyzrpy);
//
// The procedure (sequential, after the paper's one-junction-at-a-time measurement):
//  1. predict the candidates from the guess (selection.hpp), choose an initial batch by
//     greedy D-optimality, order it to keep head travel short, and measure it;
//  2. solve (pose_solver.hpp) with the guess as a Gaussian prior and a robust loss;
//     remove the worst measurement while its normalised residual fails the chi-square
//     gate (data snooping), re-solve;
//  3. re-predict from the new estimate and continue in smaller batches; each new
//     measurement is gated BEFORE it joins by the Mahalanobis distance of its innovation
//     (measurement covariance plus the pose uncertainty mapped through its Jacobian)
//     against the chi-square quantile with 4 (or 3) degrees of freedom;
//  4. status: LOST when fewer than min_junctions could be measured and kept; REJECTED when
//     the fix is inconsistent (too many outliers, or the chi-square test of the whole
//     solution fails); DEGRADED when the pose is poorly determined (rank-deficient or wide
//     covariance); OK otherwise.
//  5. when the guess is too poor for the fine windows, or the fine stage found no usable fix:
//     the coarse stage (coarse.hpp), the fine stage from each of its hypotheses (and, once
//     a fix counts, from the ties beyond its cap that may explain as much), active
//     probing of the junctions that tell the fixes apart, and the verdict (a fix is OK only
//     when clearly better than every distinct alternative).
// The stages live in localization/src (stage_context.hpp, fine_stage.hpp, coarse_stage.hpp,
// disambiguation.hpp, verdict.hpp); docs/localization.md describes them.
// Frames: world = CAD frame; world_T_robot maps robot (REP-103 base) coordinates to the
// CAD frame. Covariances: `covariance` over the world-frame tangent (dt, dtheta) of
// pose_solver.hpp; `covariance_xyzrpy` over (x, y, z, roll, pitch, yaw), row-major, the
// layout of ROS geometry_msgs/PoseWithCovariance.
// Thread safety: a Localizer drives one head: call Localize from one thread at a time.
// Separate Localizers (with separate heads) may run concurrently. No global state. The
// library never prints; it logs through options.logger.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "verge/common/log.hpp"
#include "verge/localization/coarse.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/localization/measurer.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/localization/selection.hpp"
#include "verge/measurement/head_driver.hpp"

namespace verge::localization {

// The search windows the localiser asks of the measurer (half sizes, px; the measurer's
// own window options apply only when it is driven directly). The one place their sizes
// are set.
struct SearchWindowOptions {
  // The fine stage and the probes: 3 sigma of the predicted pixel under the current pose
  // uncertainty, clamped to [min_half_size_px, max_half_size_px]; wider windows alias in
  // periodic structures. The coarse stage runs when the median 3-sigma radius from the
  // guess exceeds max_half_size_px.
  double min_half_size_px = 24.0;
  double max_half_size_px = 48.0;
  // The coarse stage: it takes whatever junction the window holds (AlignPoints matches the
  // points to the CAD, not by identity). Wider windows gather more points from a poor guess
  // but also more of a periodic copy's, which may then explain every point.
  double coarse_half_size_px = 48.0;
  void Validate() const;  // throws verge::Error naming the field
};

// How the fine stage chooses and orders the junctions it visits.
enum class VisitPlan {
  // The batch with the largest gain of log det of the pose information (SelectDOptimal),
  // ordered to keep head travel short (OrderVisits): the most information per junction.
  kDOptimal = 0,
  // The most information per second of head time, with three parts:
  //  * each next junction is the one with the largest D-optimal gain per second of its
  //    visit: the motion from the last one plus the mean time spent at a junction of this
  //    fix (SelectPerSecond);
  //  * look before slewing: once the stage has visited a junction, each next one is first
  //    looked for in the view the head already has (JunctionMeasurer::Look: no motion, no
  //    frame while the last one serves); one predicted there and not seen is not visited
  //    (reported NOT_SEEN);
  //  * the miss rate is learned per junction along the localiser's life: each visit or look
  //    that found or missed it updates a Beta prior (mean: the measurer's miss probability,
  //    weight: miss_prior_visits), and a candidate's information is weighed by its learned
  //    chance of being found over the measurer's. Each new fix halves what earlier fixes
  //    saw (from other viewpoints).
  kPerSecond,
};
const char* VisitPlanName(VisitPlan plan);  // "d-optimal", "per-second"
// The plan named by `name` (VisitPlanName); throws verge::Error naming the valid names.
VisitPlan ParseVisitPlan(const std::string& name);

struct LocalizerOptions {
  int max_junctions = 12;  // stop once this many junctions were measured (kept or outliers)
  int max_attempts = 24;   // junctions tried at most (failed measurements included)
  int min_junctions = 4;   // kept measurements below this: LOST
  int initial_batch = 5;   // measured before the first solve
  int batch = 3;           // measured between later solves
  // Probability of the chi-square gate on each measurement (4 dof for a bearing).
  double gate_probability = 0.999;
  // Probability of the chi-square test of the whole fix (dof = dims - 6 + prior dims).
  double consistency_probability = 0.9999;
  // More than this fraction of the measured junctions rejected: REJECTED.
  double max_outlier_fraction = 0.34;
  // Use the guess as a Gaussian prior in the solver (odometry prediction).
  bool use_prior = true;
  // Default guess uncertainty (1 sigma) for Localize(guess): per axis.
  double guess_sigma_translation_m = 0.3;
  double guess_sigma_rotation_rad = 0.1745;  // 10 deg
  // Anytime localisation: the fine stage stops measuring once the fix is good enough or
  // the head's time is spent, and the fix is the best one so far, with its covariance.
  // Target: the predicted 1-sigma radius of the translation (m) and of the rotation (rad),
  // the square root of the trace of each 3x3 block of the covariance (the sigma the reports
  // print; it bounds every axis); both that are set (> 0) must be met. 0 = no target.
  double target_sigma_translation_m = 0.0;
  double target_sigma_rotation_rad = 0.0;
  // Budget of head time (s) of each run of the fine stage (from the guess; from each coarse
  // hypothesis of a poor guess): a junction is not visited when the stage's head time plus
  // the junction's predicted time (the minimal motion time to its fixation plus the mean
  // time the head spent at each junction of this run so far, one frame before any) would
  // exceed it. The prediction is not a promise: the last junction may overrun by the error
  // of its prediction. The coarse stage and the probes are not budgeted. 0 = no budget.
  double head_budget_s = 0.0;
  // Recovery along a walk: after a tracked fix (LocalizeTracked) that is not usable, the
  // tracked estimate's covariance is widened by these sigmas, added in quadrature on the
  // world tangent: lost_sigma_translation_m on x and y, lost_sigma_rotation_rad on the yaw
  // (a robot slips or is carried over its floor), lost_sigma_tilt_rad on the roll and pitch
  // (set down again, the robot stands on its legs at a new posture: its height follows from
  // them, its tilt only within a few degrees). The fine windows then no longer cover the
  // prior and the coarse stage searches that region. Recovery is on when
  // lost_sigma_translation_m or lost_sigma_rotation_rad is > 0; lost_sigma_tilt_rad alone
  // does not turn it on. 0, 0: the covariance is the odometry's alone, and a robot carried
  // while the odometry saw nothing stays LOST.
  double lost_sigma_translation_m = 0.0;
  double lost_sigma_rotation_rad = 0.0;
  double lost_sigma_tilt_rad = 0.0349;  // 2 deg
  // With recovery on, a stop whose fix is not usable is localised once more at once from
  // the widened estimate (the robot has not moved): the stop's summary is that second
  // attempt's, with both attempts' junctions and head time (LocalizationSummary::attempts).
  // Off: the widened estimate waits for the next stop. Either way the estimate is widened
  // once per stop.
  bool recover_in_place = true;
  // How the fine stage plans its visits (VisitPlan); kDOptimal unless set.
  VisitPlan plan = VisitPlan::kDOptimal;
  // kPerSecond's learned miss rate: the weight, in visits, of the prior whose mean is the
  // measurer's JunctionMeasurer::miss_probability().
  double miss_prior_visits = 2.0;
  SearchWindowOptions search_window;
  PoseSolverOptions solver;
  SelectionOptions selection;
  // The coarse stage for a guess too poor for the fine windows (coarse.hpp).
  CoarseOptions coarse;
  // Along a walk (the successive Localize / LocalizeTracked calls of one localiser), refine
  // the head calibration shared by every fix, as
  // bundle adjustment refines cameras, in its recursive form: when the calibration carries
  // its error covariance, every OK fix estimates the calibration error with the pose
  // (PoseSolution::calibration_error), and the localiser adopts the posterior (the estimate
  // applied with measurement::PerturbedCalibration, its covariance as the new
  // error_covariance) for the next fix; later bearings are read again from their pixels
  // through the refined intrinsics (RereadBearing). The measurer keeps driving the head
  // with the calibration it was given. Off: every fix starts from the given calibration.
  bool refine_calibration = false;
  // How far the structure may stand from the CAD (model_tolerance.hpp): when not exact,
  // every junction's CAD position carries its parts' offsets, estimated with the pose and
  // marginalised (PoseMeasurement::model_error), and the fix reports each part's offset
  // (LocalizationSummary::parts).
  ModelTolerance model_tolerance;
  // The part test, on the finished fix when the model carries a tolerance: a part measured
  // at two junctions or more whose departure test (PoseSolution::PartOffset) exceeds its
  // quantile at this probability is displaced (PartReport::displaced) and the fix solved
  // again. Looser than the junction gate: a displaced part that holds most of a fix's
  // junctions drags the pose with it, which leaves its departure barely above its gate,
  // while a part wrongly displaced only loses its junctions' weight on the pose.
  double part_test_probability = 0.95;
  Logger logger;              // default: silent
  ProgressCallback progress;  // (tried, max_attempts, "localize"); may be empty
  void Validate() const;      // throws verge::Error naming the field
};

enum class LocalizationStatus { kOk = 0, kDegraded, kLost, kRejected };
const char* LocalizationStatusName(LocalizationStatus status);

// Why the fine stage that produced a fix stopped measuring: max_junctions measured,
// max_attempts tried, no candidate junction left, the target sigma met, or the head budget
// spent (LocalizerOptions).
enum class FixStop { kJunctions = 0, kAttempts, kNoCandidates, kTargetSigma, kHeadBudget };
const char* FixStopName(FixStop stop);  // "junctions", "attempts", "no_candidates", ...

// The stage that tried a junction: the fine stage (from the guess or from a coarse
// hypothesis), the coarse stage, or active probing between rival fixes.
enum class JunctionStage { kFine = 0, kCoarse, kProbe };
// What became of a junction the fine stage tried: used in the fix, rejected as an outlier
// (at the gate or by leave-one-out), measured with a covariance that is not positive
// definite, or the measurement's own status (JunctionReport::measure_status: a failure in
// the fine stage, any status in the coarse stage and the probes).
enum class JunctionOutcome { kUsed = 0, kOutlier, kInvalid, kMeasured };

// What happened to one junction the localiser tried.
struct JunctionReport {
  int junction_id = -1;
  JunctionStage stage = JunctionStage::kFine;
  JunctionOutcome outcome = JunctionOutcome::kMeasured;
  MeasureStatus measure_status = MeasureStatus::kOk;
  // The status as printed and written to JSON: "used", "outlier", "invalid", a MeasureStatus
  // name (e.g. "NOT_FOUND"), or for the coarse stage and the probes that name prefixed with
  // "coarse_" or "probe_".
  std::string StatusName() const;
  bool used() const { return outcome == JunctionOutcome::kUsed; }
  bool outlier() const { return outcome == JunctionOutcome::kOutlier; }
  // A fine-stage search that found nothing where the junction was predicted: a visit that
  // ended NOT_FOUND, or a look (VisitPlan::kPerSecond) that did not see it (NOT_SEEN).
  bool missed() const {
    return stage == JunctionStage::kFine && outcome == JunctionOutcome::kMeasured &&
           (measure_status == MeasureStatus::kNotFound ||
            measure_status == MeasureStatus::kNotSeen);
  }
  double mahalanobis2 = 0.0;  // squared Mahalanobis distance at the gate (or final residual)
  double head_time_s = 0.0;
  // The motion bound of this visit (s): the minimal trapezoidal time of the slowest joint
  // (HeadSpec::MotionTime) from the encoders before the visit to the predicted fixation,
  // plus one stereo frame (HeadSpec::frame_time_s); 0 for a visit that took no head time
  // (refused before the head moved). No head can do the visit faster.
  double motion_bound_s = 0.0;
  double distance_m = 0.0;  // predicted distance from the head
  std::string message;
};

// The fix after one solve of the fine stage: the anytime curve (error and predicted sigma
// against head time).
struct FixProgress {
  // Head time of the fine stage that made the fix (from the guess, or from the coarse
  // hypothesis that won) when the solve was made.
  double head_time_s = 0.0;
  int junctions_used = 0;
  Pose3 world_T_robot = Pose3::Identity();
  Mat6 covariance = Mat6::Identity();  // tangent (dt, dtheta), world frame
};

// A CAD part as the fix measured it (LocalizerOptions::model_tolerance not exact): its
// estimated offset from the design position and whether it departs from its tolerance.
struct PartReport {
  int part = -1;                     // cad::ModelPart::id
  int junctions = 0;                 // junctions of the fix on this part
  Vec3 shift_m = Vec3::Zero();       // estimated shift, world frame, metres
  Vec3 rotation_rad = Vec3::Zero();  // estimated rotation vector about its centroid, world
  // Posterior covariance of (shift, rotation), metres and radians.
  Mat6 covariance = Mat6::Identity();
  // The 1-sigma of the prior the fix put on (shift, rotation): the model tolerance's, the
  // shift widened by ModelTolerance::kDisplacedShiftScale when displaced.
  Vec6 prior_sigma = Vec6::Zero();
  // The departure test (PoseSolution::PartOffset): chi2 over dof, and significant when
  // chi2 exceeds its LocalizerOptions::part_test_probability quantile or the part is
  // displaced.
  double chi2 = 0.0;
  int dof = 0;
  bool significant = false;
  // The part test found it beyond its tolerance (LocalizerOptions::part_test_probability;
  // its departure more significant than any single junction's error): its offset was then
  // estimated with the wide shift prior (prior_sigma), so that its junctions follow the
  // part and do not drag the pose; chi2 and dof are then against that wide prior.
  bool displaced = false;
};

struct LocalizationSummary {
  LocalizationStatus status = LocalizationStatus::kLost;
  std::string reason;
  Pose3 world_T_robot = Pose3::Identity();    // the estimate (the guess when LOST)
  Mat6 covariance = Mat6::Identity();         // tangent (dt, dtheta), world frame
  Mat6 covariance_xyzrpy = Mat6::Identity();  // ROS PoseWithCovariance layout
  std::vector<int> junctions_used;
  std::vector<int> junctions_rejected;    // outliers
  std::vector<JunctionReport> junctions;  // every junction tried, in visiting order
  Method method = Method::kVerging;       // the measurer's
  double head_time_s = 0.0;
  // Sum of the junctions' motion bounds (JunctionReport::motion_bound_s): the head time the
  // same visits would take at the joints' limits with one frame each.
  double motion_bound_s = 0.0;
  FixStop stop = FixStop::kJunctions;  // why the fine stage that made this fix stopped
  // After every solve of that fine stage, in order (empty when it never solved).
  std::vector<FixProgress> progress;
  double compute_time_s = 0.0;  // selection + solving (wall clock, excluding the head)
  int solver_iterations = 0;    // summed over the solves
  int solves = 0;
  double chi2 = 0.0;  // final whitened residual sum of squares
  int dof = 0;
  // The calibration error the final solve estimated with its posterior covariance
  // (PoseSolution::calibration_error); empty when the calibration has no error covariance.
  Eigen::VectorXd calibration_error;
  Eigen::MatrixXd calibration_error_covariance;
  // The parts the final solve measured, when the model carries a tolerance.
  std::vector<PartReport> parts;
  // How many times LocalizeTracked localised this stop: 2 when the first fix was not usable
  // and recovery tried again from the widened estimate (LocalizerOptions::recover_in_place).
  // junctions, head_time_s, motion_bound_s and compute_time_s then hold both attempts';
  // everything else is the second's.
  int attempts = 1;
  bool usable() const {
    return status == LocalizationStatus::kOk || status == LocalizationStatus::kDegraded;
  }
  std::string BriefReport() const;  // one line
};

class Localizer {
 public:
  // `calibration` and `spec`: the head as the software believes it is. Throws verge::Error
  // on invalid options or null pointers.
  Localizer(std::shared_ptr<const JunctionMap> map, std::shared_ptr<JunctionMeasurer> measurer,
            measurement::HeadCalibration calibration, measurement::HeadSpec spec,
            LocalizerOptions options = {});
  ~Localizer();
  Localizer(Localizer&&) noexcept;
  Localizer& operator=(Localizer&&) noexcept;

  // One fix from world_T_robot_guess with the 6x6 tangent covariance of the guess.
  LocalizationSummary Localize(const Pose3& world_T_robot_guess, const Mat6& guess_covariance);
  // Same, with the default guess uncertainty of the options.
  LocalizationSummary Localize(const Pose3& world_T_robot_guess);

  // Tracking, as a navigation stack uses it: the localiser keeps an estimate of
  // world_T_robot (map_T_base_link) with its 6x6 tangent covariance. SetEstimate starts or
  // resets it (a first guess); AddOdometry composes a motion measured by odometry
  // (previous_T_current: base_link at the last call to base_link now, as the odometry
  // frame gives it) with its covariance (see ComposeOdometry); LocalizeTracked fixes from
  // the tracked estimate and, when the fix is usable, replaces the estimate by it.
  // LocalizeTracked without an estimate is LOST with a reason, never an exception.
  void SetEstimate(const Pose3& world_T_robot, const Mat6& covariance);
  void AddOdometry(const Pose3& previous_T_current, const Mat6& odometry_covariance);
  LocalizationSummary LocalizeTracked();
  bool has_estimate() const;
  Pose3 estimate() const;  // Identity when there is none
  Mat6 estimate_covariance() const;

  const LocalizerOptions& options() const;
  // The calibration the next fix will use: the one given, or its refinement along the walk
  // (LocalizerOptions::refine_calibration).
  const measurement::HeadCalibration& calibration() const;

 private:
  // One fix, without adopting its calibration estimate (LocalizerOptions::refine_calibration).
  LocalizationSummary LocalizeOnce(const Pose3& guess, const Mat6& guess_covariance);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// world_T_current = world_T_previous * previous_T_current with first-order covariance in the
// tangent of pose_solver.hpp (world-frame dt, dtheta). `odometry_covariance` is over
// (dt in the previous robot frame, dtheta on the right, in the current robot frame), the
// order of nav_msgs/Odometry twist increments: previous_T_current perturbed as
// (R Exp(dtheta), t + dt).
void ComposeOdometry(const Pose3& world_T_previous, const Mat6& previous_covariance,
                     const Pose3& previous_T_current, const Mat6& odometry_covariance,
                     Pose3* world_T_current, Mat6* current_covariance);

// Diagonal tangent covariance from per-axis sigmas.
Mat6 DiagonalCovariance(double sigma_translation_m, double sigma_rotation_rad);

}  // namespace verge::localization
