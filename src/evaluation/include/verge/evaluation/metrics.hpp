// Metrics of localisation fixes against ground truth.
//
// Errors: translation error |t_est - t_true| (m); rotation error = angle of R_est^-1 R_true;
// e = TangentBetween(estimate, truth) (world-frame tangent (dt, dtheta) of pose_solver.hpp,
// the layout of the reported covariance); NEES = e^T P^-1 e, chi-square(6) when P is honest.
// A FALSE ACCEPT is a fix with status OK whose NEES exceeds the 6-D equivalent of 3 sigma
// (chi2_6 quantile at 0.9973, about 20.1) or whose error exceeds the absolute gate
// (FalseAcceptRule; the only definition).
#pragma once

#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/method.hpp"

namespace verge::evaluation {

// The false-accept rule.
struct FalseAcceptRule {
  double gate_translation_m = 0.05;
  double gate_rotation_rad = DegToRad(1.0);  // rad (1 deg)
  // Probability whose chi2_6 quantile is the Mahalanobis gate (3 sigma in 1-D).
  double probability = 0.9973;
};

// What the trial's draw was (for the CSV and the misalignment plot).
struct TrialConditions {
  int trial = 0;
  Vec3 left_ypr_deg = Vec3::Zero(), right_ypr_deg = Vec3::Zero();
  double left_focal_scale = 1.0, right_focal_scale = 1.0;
  double left_k1 = 0.0, right_k1 = 0.0;
  Vec6 guess_error = Vec6::Zero();  // tangent of the first guess w.r.t. the truth
  // Largest |yaw|, |pitch|, |roll| of the two cameras (deg); the left yaw alone (Fig. 8).
  double max_misalignment_deg() const;
};

// The outcome of one fix: the localiser's status (LocalizationStatus), or kCalibrationFailed
// for every fix of a trial whose head calibration failed (no walk was run).
enum class FixStatus { kOk, kDegraded, kLost, kRejected, kCalibrationFailed };
// "OK", "DEGRADED", "LOST", "REJECTED", "CALIBRATION_FAILED": the names of the CSV, JSON and
// shard files (the first four are LocalizationStatusName's).
const char* FixStatusName(FixStatus status);
// The inverse of FixStatusName; throws verge::Error naming the value and the known names.
FixStatus ParseFixStatus(const std::string& name);

// One fix of one method at one stop of one trial.
struct FixRecord {
  int trial = 0;
  localization::Method method = localization::Method::kVerging;
  int stop = 0;
  double timestamp_s = 0.0;
  FixStatus status = FixStatus::kLost;
  std::string reason;
  Pose3 truth = Pose3::Identity();
  Pose3 estimate = Pose3::Identity();
  Mat6 covariance = Mat6::Identity();  // tangent (dt, dtheta), world frame
  double translation_error_m = 0.0;
  double rotation_error_deg = 0.0;
  Vec6 error_tangent = Vec6::Zero();  // TangentBetween(estimate, truth)
  // Predicted 1-sigma radii: sqrt(trace) of the translation and rotation blocks.
  double sigma_translation_m = 0.0;
  double sigma_rotation_deg = 0.0;
  double nees = 0.0;
  int junctions_used = 0, junctions_rejected = 0, junctions_tried = 0;
  double head_time_s = 0.0;
  // The motion bound of the junctions the fix visited (LocalizationSummary::motion_bound_s).
  double motion_bound_s = 0.0;
  double compute_time_s = 0.0;
  // Distances (m) from the head of the junctions used (0 when none).
  double distance_mean_m = 0.0, distance_min_m = 0.0, distance_max_m = 0.0;
  TrialConditions conditions;
  bool false_accept_mahalanobis = false;
  bool false_accept_gate = false;
  bool ok() const { return status == FixStatus::kOk; }
  bool usable() const { return status == FixStatus::kOk || status == FixStatus::kDegraded; }
  bool false_accept() const { return false_accept_mahalanobis || false_accept_gate; }
};

// Statistics of one method over a set of fixes.
struct MethodSummary {
  localization::Method method = localization::Method::kVerging;
  int fixes = 0, ok = 0, degraded = 0, lost = 0, rejected = 0;
  int calibration_failed = 0;  // fixes of trials whose head calibration failed
  double success_rate = 0.0;   // ok / fixes
  double usable_rate = 0.0;    // (ok + degraded) / fixes
  // Over OK fixes: percentiles (linear interpolation, Percentile()) and maxima.
  double translation_p50_m = 0, translation_p95_m = 0, translation_max_m = 0;
  double rotation_p50_deg = 0, rotation_p95_deg = 0, rotation_max_deg = 0;
  // Walks (OK fixes): ATE = RMS of the translation errors (no alignment: the CAD frame is
  // absolute); RPE = RMS of the relative pose errors between consecutive OK stops.
  double ate_m = 0, ate_rotation_deg = 0;
  double rpe_translation_m = 0, rpe_rotation_deg = 0;
  int rpe_pairs = 0;
  // NEES over OK fixes: mean, the two-sided 95 % bounds of that mean for this many fixes
  // (chi2_{6N} quantiles / N), the fraction of fixes under chi2_6(0.95).
  double nees_mean = 0, nees_mean_lo = 0, nees_mean_hi = 0, nees_in_bound_fraction = 0;
  double sigma_translation_mean_m = 0;
  double head_time_mean_s = 0, compute_time_mean_s = 0;  // per fix (every fix)
  double motion_bound_mean_s = 0;                        // per fix (every fix)
  double junctions_used_mean = 0;
  int false_accepts = 0, false_accepts_mahalanobis = 0, false_accepts_gate = 0;
};

// Whether a method's false accepts are more than chance: any OK fix beyond the absolute
// gate, or more OK fixes beyond the Mahalanobis gate than an honest covariance gives with
// probability `alpha` (each OK fix is beyond it with probability 1 - false_accept_probability,
// so 0.27 % of honest fixes are: one in 40 fixes happens one time in ten). The binomial
// upper tail P(X >= k), X ~ B(ok, 1 - false_accept_probability), is MahalanobisTail.
double MahalanobisTail(int beyond, int ok, double false_accept_probability);
bool FalseAcceptsBeyondChance(const MethodSummary& s, double false_accept_probability,
                              double alpha = 1e-3);

// Statistics (pure functions, tested on hand-made fixes).
double Percentile(std::vector<double> values, double p);  // p in [0, 100], linear
double Nees(const Vec6& error_tangent, const Mat6& covariance);
// ATE (RMS translation error, m) and RPE (translation m, rotation deg) over one walk's fixes
// in stop order; only OK fixes count, RPE pairs need consecutive stop indices.
double AbsoluteTrajectoryError(const std::vector<const FixRecord*>& walk);
struct RelativeError {
  double translation_m = 0, rotation_deg = 0;
  int pairs = 0;
};
RelativeError RelativePoseError(const std::vector<const FixRecord*>& walk);
// Fills errors, NEES and the false-accept flags of a record from truth/estimate/covariance.
void ScoreFix(const FalseAcceptRule& rule, FixRecord* fix);
std::vector<MethodSummary> Summarize(const std::vector<FixRecord>& fixes,
                                     const std::vector<localization::Method>& methods);

}  // namespace verge::evaluation
