// The walk Monte Carlo of `verge bench`: of whole localisation fixes against ground truth.
//
// A trial is one walk of the robot through the mockup with its own draw of
//  * head imperfections (camera mount yaw/pitch/roll up to max_misalignment_rad, focal
//    mismatch, principal point offset, radial distortion, joint zeros), applied with
//    Scene::WithImperfections, so the simulated head differs from what the software knows;
//  * the pose guess of the first stop (guess_translation_m / guess_rotation_rad off);
//  * the odometry drift between stops (each later fix starts from the previous estimate
//    composed with the drifting odometry, as on the robot).
// Every method (verging, photogrammetry) runs the same trial draw (paired comparison). A
// trial builds its own head, measurer and Localizer (nothing mutable is shared) and draws
// every random number from DeriveSeed(seed, trial), so the results do not depend on the
// number of threads. Timing fields (compute time) are wall-clock measurements and are the
// only fields that vary between runs.
// Errors, NEES and the false-accept rule: metrics.hpp.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/json.hpp"
#include "verge/common/log.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/metrics.hpp"
#include "verge/evaluation/survey_score.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

struct BenchOptions {
  std::string scene_path;
  std::string sequence_path;
  std::vector<localization::Method> methods{localization::Method::kVerging,
                                            localization::Method::kPhotogrammetry};
  // Measurement engine: "geometric" (GeometricMeasurer: exact noise model, no images) or
  // one of the engines that run the real verging loop / photogrammetry code (see
  // EngineNames()).
  std::string engine = "geometric";
  int trials = 20;
  std::uint64_t seed = 1;
  int threads = 0;    // 0 = std::thread::hardware_concurrency()
  int max_stops = 0;  // 0 = every stop of the walk
  // Pose guess of the first stop: translation error magnitude in [0.5, 1] x this, in a
  // random direction; yaw error of +-[0.5, 1] x guess_rotation_rad, roll/pitch 1 deg sigma.
  double guess_translation_m = 0.3;
  double guess_rotation_rad = DegToRad(10.0);  // rad (10 deg)
  // Imperfections drawn per trial and per camera: mount yaw, pitch, roll uniform in
  // +-max_misalignment_rad; focal scale 1 + U(-max_focal_mismatch, +max_focal_mismatch);
  // principal point offset U(+-max_principal_offset_px); k1 in [-max_k1, 0], k2 = -0.2 k1;
  // joint zeros U(+-max_joint_zero_rad). Mount angles and joint zeros are drawn in degrees,
  // within +-RadToDecimalDeg of these bounds (CameraImperfection::mount_ypr_deg is in degrees).
  double max_misalignment_rad = DegToRad(1.5);  // rad (1.5 deg)
  double max_focal_mismatch = 0.01;
  double max_principal_offset_px = 4.0;
  double max_k1 = 0.06;
  double max_joint_zero_rad = DegToRad(0.3);  // rad (0.3 deg)
  // What the software believes about the head: "rig" = calibrated before the walk by the
  // section II.B procedure (hard stops + three-crosses plate) on the synthetic rig, which
  // finds the joint zeros and absorbs the mount yaws; "truth" = a perfect calibration;
  // "nominal" = uncalibrated; "given" = `given_belief` (a head file from verge calibrate,
  // calibrated on the scene's own head): every trial's head is then the scene's truth as
  // written (no drawn imperfections or joint zeros), and trials differ in the first guess,
  // the odometry and the measurement noise.
  // A trial whose "rig" calibration fails is not walked: each of its fixes is recorded as
  // CALIBRATION_FAILED with the reason (never a walk on a fallback head).
  std::string head_calibration = "rig";
  // Where the calibration rig puts its checkerboard and three-crosses plate ("rig").
  simulation::RigOptions rig;
  measurement::HeadCalibration given_belief;
  std::string given_belief_path;  // where given_belief came from (reports only)
  // Refine the head calibration along each trial's walk (LocalizerOptions::
  // refine_calibration); needs head_calibration "rig", the only belief with an error
  // covariance.
  bool refine_calibration = false;
  // How each fix plans its visits (LocalizerOptions::plan).
  localization::VisitPlan plan = localization::VisitPlan::kDOptimal;
  // Recovery after an unusable fix (LocalizerOptions::lost_sigma_*, the stop tried again
  // at once: recover_in_place); translation and rotation 0 = off.
  double lost_sigma_translation_m = 0.0;
  double lost_sigma_rotation_rad = 0.0;
  double lost_sigma_tilt_rad = 0.0349;  // 2 deg, as LocalizerOptions
  // The coarse stage's line test (CoarseOptions::check_lines).
  bool check_lines = false;
  // The structure as built (simulation/as_built.hpp); unset: the scene's "as_built". Each
  // trial draws its own world from it (the spec's seed replaced by the trial's stream).
  std::optional<simulation::AsBuiltSpec> as_built;
  // What the localiser is told of the CAD's accuracy; unset: the scene's "model_tolerance".
  std::optional<localization::ModelTolerance> model_tolerance;
  // The survey's score (survey_score.hpp), when the world is as built and the localiser
  // carries a tolerance: a part truly shifted by this much or more should be flagged.
  double survey_displaced_m = 0.005;
  // Absolute gate of the false-accept test.
  double gate_translation_m = 0.05;
  double gate_rotation_rad = DegToRad(1.0);  // rad (1 deg)
  // Probability whose chi2_6 quantile is the Mahalanobis gate (3 sigma in 1-D).
  double false_accept_probability = 0.9973;
  // The K-th (0-based) of `shard_count` disjoint slices of the trials: trials
  // [K * trials / N, (K + 1) * trials / N). Every trial keeps the seed DeriveSeed(seed, trial)
  // it has in the unsharded run, so merged shards equal the unsharded run.
  int shard_index = 0;
  int shard_count = 1;
  FalseAcceptRule false_accept_rule() const {
    return {gate_translation_m, gate_rotation_rad, false_accept_probability};
  }
  ProgressCallback progress;  // (trials done, trials, "bench")
  Logger logger;
  void Validate() const;  // throws verge::Error naming the option
};

// Engines `engine` may name.
std::vector<std::string> EngineNames();

struct BenchResult {
  BenchOptions options;
  std::vector<FixRecord> fixes;  // ordered by (trial, method, stop)
  std::vector<MethodSummary> summaries;
  // Each trial's as-built survey against its world (empty without an as-built world and a
  // model tolerance), ordered by trial then method, and its score per method.
  std::vector<SurveyRecord> survey;
  std::vector<SurveyScore> survey_scores;
  double wall_time_s = 0.0;
  int threads_used = 1;
};

// The survey score of every method of result.options over result.survey (empty when
// there are no records).
std::vector<SurveyScore> ScoreSurveys(const BenchResult& result);

// Runs the Monte Carlo. Throws verge::Error on bad options or input files.
BenchResult RunBench(const BenchOptions& options);
// Same on a walk given in code (options.sequence_path is then only a label); for tests.
BenchResult RunBenchOnWalk(const BenchOptions& options, const localization::Sequence& walk);

// MethodName of each of `methods`, in order (what the bench's JSON and shard files hold).
std::vector<std::string> MethodNames(const std::vector<localization::Method>& methods);

// Orders fixes by (trial, method in `methods` order, stop).
void SortFixes(const std::vector<localization::Method>& methods, std::vector<FixRecord>* fixes);

// ScoreFix with the options' false-accept rule.
inline void ScoreFix(const BenchOptions& options, FixRecord* fix) {
  ScoreFix(options.false_accept_rule(), fix);
}

// Output.
extern const char* const kCsvColumns[];
int CsvColumnCount();
void WriteFixesCsv(const std::string& path, const std::vector<FixRecord>& fixes);
void WriteSummaryCsv(const std::string& path, const std::vector<MethodSummary>& summaries);
Json ResultToJson(const BenchResult& result);

}  // namespace verge::evaluation
