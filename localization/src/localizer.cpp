#include "verge/localization/localizer.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include "coarse_stage.hpp"
#include "disambiguation.hpp"
#include "fine_stage.hpp"
#include "stage_context.hpp"
#include "verdict.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {

using internal::LocalizerContext;

const char* LocalizationStatusName(LocalizationStatus status) {
  switch (status) {
    case LocalizationStatus::kOk:
      return "OK";
    case LocalizationStatus::kDegraded:
      return "DEGRADED";
    case LocalizationStatus::kLost:
      return "LOST";
    case LocalizationStatus::kRejected:
      return "REJECTED";
  }
  return "?";
}

const char* FixStopName(FixStop stop) {
  switch (stop) {
    case FixStop::kJunctions:
      return "junctions";
    case FixStop::kAttempts:
      return "attempts";
    case FixStop::kNoCandidates:
      return "no_candidates";
    case FixStop::kTargetSigma:
      return "target_sigma";
    case FixStop::kHeadBudget:
      return "head_budget";
  }
  return "?";
}

std::string JunctionReport::StatusName() const {
  switch (outcome) {
    case JunctionOutcome::kUsed:
      return "used";
    case JunctionOutcome::kOutlier:
      return "outlier";
    case JunctionOutcome::kInvalid:
      return "invalid";
    case JunctionOutcome::kMeasured:
      break;
  }
  const char* prefix = stage == JunctionStage::kCoarse  ? "coarse_"
                       : stage == JunctionStage::kProbe ? "probe_"
                                                        : "";
  return std::string(prefix) + MeasureStatusName(measure_status);
}

Mat6 DiagonalCovariance(double sigma_translation_m, double sigma_rotation_rad) {
  Vec6 d;
  d << Vec3::Constant(sigma_translation_m * sigma_translation_m),
      Vec3::Constant(sigma_rotation_rad * sigma_rotation_rad);
  return d.asDiagonal();
}

void SearchWindowOptions::Validate() const {
  VERGE_THROW_IF(!(min_half_size_px > 0) || !(max_half_size_px >= min_half_size_px),
                 "SearchWindowOptions: need 0 < min_half_size_px <= max_half_size_px, got "
                     << min_half_size_px << " and " << max_half_size_px);
  VERGE_THROW_IF(!(coarse_half_size_px >= 1 && coarse_half_size_px <= 4096),
                 "SearchWindowOptions.coarse_half_size_px must be in [1, 4096] px, got "
                     << coarse_half_size_px);
}

void LocalizerOptions::Validate() const {
  model_tolerance.Validate();
  VERGE_THROW_IF(max_junctions < 1,
                 "LocalizerOptions.max_junctions must be >= 1, got " << max_junctions);
  VERGE_THROW_IF(max_attempts < max_junctions,
                 "LocalizerOptions.max_attempts must be >= max_junctions, got " << max_attempts);
  VERGE_THROW_IF(
      min_junctions < 2 || min_junctions > max_junctions,
      "LocalizerOptions.min_junctions must be in [2, max_junctions], got " << min_junctions);
  VERGE_THROW_IF(initial_batch < 2,
                 "LocalizerOptions.initial_batch must be >= 2, got " << initial_batch);
  VERGE_THROW_IF(batch < 1, "LocalizerOptions.batch must be >= 1, got " << batch);
  VERGE_THROW_IF(
      !(part_test_probability > 0.5 && part_test_probability < 1),
      "LocalizerOptions.part_test_probability must be in (0.5, 1), got " << part_test_probability);
  VERGE_THROW_IF(!(gate_probability > 0.5 && gate_probability < 1),
                 "LocalizerOptions.gate_probability must be in (0.5, 1), got " << gate_probability);
  VERGE_THROW_IF(!(consistency_probability > 0.5 && consistency_probability < 1),
                 "LocalizerOptions.consistency_probability must be in (0.5, 1), got "
                     << consistency_probability);
  VERGE_THROW_IF(!(max_outlier_fraction >= 0 && max_outlier_fraction < 1),
                 "LocalizerOptions.max_outlier_fraction must be in [0, 1)");
  VERGE_THROW_IF(!(guess_sigma_translation_m > 0) || !(guess_sigma_rotation_rad > 0),
                 "LocalizerOptions.guess_sigma_* must be positive");
  VERGE_THROW_IF(!(target_sigma_translation_m >= 0) || !std::isfinite(target_sigma_translation_m),
                 "LocalizerOptions.target_sigma_translation_m must be finite and >= 0, got "
                     << target_sigma_translation_m);
  VERGE_THROW_IF(!(target_sigma_rotation_rad >= 0) || !std::isfinite(target_sigma_rotation_rad),
                 "LocalizerOptions.target_sigma_rotation_rad must be finite and >= 0, got "
                     << target_sigma_rotation_rad);
  VERGE_THROW_IF(!(lost_sigma_translation_m >= 0) || !std::isfinite(lost_sigma_translation_m) ||
                     !(lost_sigma_rotation_rad >= 0) || !std::isfinite(lost_sigma_rotation_rad) ||
                     !(lost_sigma_tilt_rad >= 0) || !std::isfinite(lost_sigma_tilt_rad),
                 "LocalizerOptions.lost_sigma_translation_m / lost_sigma_rotation_rad / "
                 "lost_sigma_tilt_rad must be finite and >= 0, got "
                     << lost_sigma_translation_m << ", " << lost_sigma_rotation_rad << ", "
                     << lost_sigma_tilt_rad);
  VERGE_THROW_IF(plan != VisitPlan::kDOptimal && plan != VisitPlan::kPerSecond,
                 "LocalizerOptions.plan: unknown value " << static_cast<int>(plan));
  VERGE_THROW_IF(
      !(miss_prior_visits > 0) || !std::isfinite(miss_prior_visits),
      "LocalizerOptions.miss_prior_visits must be finite and > 0, got " << miss_prior_visits);
  VERGE_THROW_IF(!(head_budget_s >= 0) || !std::isfinite(head_budget_s),
                 "LocalizerOptions.head_budget_s must be finite and >= 0, got " << head_budget_s);
  search_window.Validate();
  solver.Validate();
  selection.Validate();
  coarse.Validate();
}

const char* VisitPlanName(VisitPlan plan) {
  switch (plan) {
    case VisitPlan::kDOptimal:
      return "d-optimal";
    case VisitPlan::kPerSecond:
      return "per-second";
  }
  return "?";
}

VisitPlan ParseVisitPlan(const std::string& name) {
  for (VisitPlan p : {VisitPlan::kDOptimal, VisitPlan::kPerSecond})
    if (name == VisitPlanName(p)) return p;
  throw Error("unknown visit plan '" + name + "' (d-optimal, per-second)");
}

std::string LocalizationSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  const double st = std::sqrt(std::max(0.0, covariance.topLeftCorner<3, 3>().trace()));
  const double sr = std::sqrt(std::max(0.0, covariance.bottomRightCorner<3, 3>().trace()));
  os << LocalizationStatusName(status) << " (" << MethodName(method)
     << "): " << junctions_used.size() << " junctions used, " << junctions_rejected.size()
     << " rejected, " << junctions.size() << " tried; sigma " << st * 1e3 << " mm, " << RadToDeg(sr)
     << " deg; head " << head_time_s << " s, compute " << compute_time_s * 1e3 << " ms";
  if (!reason.empty()) os << "; " << reason;
  return os.str();
}

struct Localizer::Impl {
  LocalizerContext context;
  bool has_estimate = false;
  Pose3 estimate = Pose3::Identity();
  Mat6 estimate_covariance = Mat6::Identity();
};

Localizer::Localizer(std::shared_ptr<const JunctionMap> map,
                     std::shared_ptr<JunctionMeasurer> measurer,
                     measurement::HeadCalibration calibration, measurement::HeadSpec spec,
                     LocalizerOptions options) {
  VERGE_THROW_IF(!map, "Localizer: null junction map");
  VERGE_THROW_IF(!measurer, "Localizer: null measurer");
  options.Validate();
  calibration.left.Validate("Localizer calibration.left");
  calibration.right.Validate("Localizer calibration.right");
  impl_ = std::make_unique<Impl>();
  LocalizerContext& c = impl_->context;
  c.map = std::move(map);
  c.measurer = std::move(measurer);
  c.calibration = std::move(calibration);
  c.spec = std::move(spec);
  c.options = std::move(options);
  c.measured_with = c.calibration;
}

Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;
void ComposeOdometry(const Pose3& world_T_previous, const Mat6& previous_covariance,
                     const Pose3& previous_T_current, const Mat6& odometry_covariance,
                     Pose3* world_T_current, Mat6* current_covariance) {
  VERGE_THROW_IF(!AllFinite(previous_T_current.matrix()) || !AllFinite(odometry_covariance),
                 "ComposeOdometry: odometry pose or covariance is not finite");
  const Pose3 current = world_T_previous * previous_T_current;
  // The previous error moves the end point by -[R t_delta]x dtheta; the odometry noise
  // rotates into the world by R_previous (translation) and R_current (rotation).
  Mat6 A = Mat6::Identity();
  A.block<3, 3>(0, 3) = -Skew(world_T_previous.linear() * previous_T_current.translation());
  Mat6 B = Mat6::Zero();
  B.block<3, 3>(0, 0) = world_T_previous.linear();
  B.block<3, 3>(3, 3) = current.linear();
  Mat6 P = A * previous_covariance * A.transpose() + B * odometry_covariance * B.transpose();
  *current_covariance = 0.5 * (P + P.transpose());
  *world_T_current = current;
}

void Localizer::SetEstimate(const Pose3& world_T_robot, const Mat6& covariance) {
  VERGE_THROW_IF(!AllFinite(world_T_robot.matrix()) || !AllFinite(covariance),
                 "Localizer::SetEstimate: pose or covariance is not finite");
  impl_->estimate = world_T_robot;
  impl_->estimate_covariance = 0.5 * (covariance + covariance.transpose());
  impl_->has_estimate = true;
}

void Localizer::AddOdometry(const Pose3& previous_T_current, const Mat6& odometry_covariance) {
  VERGE_THROW_IF(!impl_->has_estimate,
                 "Localizer::AddOdometry: no estimate yet (call SetEstimate first)");
  ComposeOdometry(impl_->estimate, impl_->estimate_covariance, previous_T_current,
                  odometry_covariance, &impl_->estimate, &impl_->estimate_covariance);
}

LocalizationSummary Localizer::LocalizeTracked() {
  if (!impl_->has_estimate) {
    LocalizationSummary out;
    out.status = LocalizationStatus::kLost;
    out.method = impl_->context.measurer->method();
    out.reason = "no estimate to start from: call SetEstimate with a first guess";
    return out;
  }
  LocalizationSummary out = Localize(impl_->estimate, impl_->estimate_covariance);
  const LocalizerOptions& o = impl_->context.options;
  if (out.usable()) {
    impl_->estimate = out.world_T_robot;
    impl_->estimate_covariance = out.covariance;
    return out;
  }
  if (!(o.lost_sigma_translation_m > 0 || o.lost_sigma_rotation_rad > 0)) return out;
  // World tangent (dt, dtheta): x, y, the rotation about the world's z, and about its x, y.
  Mat6& P = impl_->estimate_covariance;
  const double st2 = o.lost_sigma_translation_m * o.lost_sigma_translation_m;
  const double tilt2 = o.lost_sigma_tilt_rad * o.lost_sigma_tilt_rad;
  P(0, 0) += st2;
  P(1, 1) += st2;
  P(3, 3) += tilt2;
  P(4, 4) += tilt2;
  P(5, 5) += o.lost_sigma_rotation_rad * o.lost_sigma_rotation_rad;
  if (!o.recover_in_place) return out;
  LocalizationSummary again = Localize(impl_->estimate, impl_->estimate_covariance);
  again.attempts = 2;
  again.junctions.insert(again.junctions.begin(), out.junctions.begin(), out.junctions.end());
  again.head_time_s += out.head_time_s;
  again.motion_bound_s += out.motion_bound_s;
  again.compute_time_s += out.compute_time_s;
  std::ostringstream why;
  why << "tried again from the widened estimate after " << LocalizationStatusName(out.status);
  if (!out.reason.empty()) why << " (" << out.reason << ")";
  again.reason = again.reason.empty() ? why.str() : again.reason + "; " + why.str();
  if (again.usable()) {
    impl_->estimate = again.world_T_robot;
    impl_->estimate_covariance = again.covariance;
  }
  return again;
}

bool Localizer::has_estimate() const { return impl_->has_estimate; }
Pose3 Localizer::estimate() const {
  return impl_->has_estimate ? impl_->estimate : Pose3::Identity();
}
Mat6 Localizer::estimate_covariance() const { return impl_->estimate_covariance; }

const LocalizerOptions& Localizer::options() const { return impl_->context.options; }
const measurement::HeadCalibration& Localizer::calibration() const {
  return impl_->context.calibration;
}

LocalizationSummary Localizer::Localize(const Pose3& world_T_robot_guess) {
  return Localize(world_T_robot_guess,
                  DiagonalCovariance(impl_->context.options.guess_sigma_translation_m,
                                     impl_->context.options.guess_sigma_rotation_rad));
}

LocalizationSummary Localizer::Localize(const Pose3& guess, const Mat6& guess_covariance) {
  LocalizationSummary out = LocalizeOnce(guess, guess_covariance);
  out.motion_bound_s = 0.0;
  for (const JunctionReport& rep : out.junctions) out.motion_bound_s += rep.motion_bound_s;
  // The calibration's posterior becomes the next fix's prior. Only OK fixes: a DEGRADED
  // one does not determine its pose, so its calibration estimate is not worth adopting.
  // The next fix's pose prior (this estimate composed with the odometry) is correlated
  // with this calibration estimate; the correlation is dropped, which is harmless while the
  // odometry's noise (centimetres per stop) dwarfs the fix's (sub-millimetre).
  if (impl_->context.options.refine_calibration && out.status == LocalizationStatus::kOk &&
      out.calibration_error.size() == measurement::kCalibrationErrorSize &&
      out.calibration_error_covariance.rows() == measurement::kCalibrationErrorSize) {
    measurement::HeadCalibration refined =
        measurement::PerturbedCalibration(impl_->context.calibration, out.calibration_error);
    refined.error_covariance = out.calibration_error_covariance;
    refined.vergence_zero_sigma_rad = Eigen::Vector2d(
        std::sqrt(refined.error_covariance(0, 0)),
        std::sqrt(refined.error_covariance(measurement::kCalibrationErrorPerCamera,
                                           measurement::kCalibrationErrorPerCamera)));
    if (measurement::CheckErrorCovariance(refined.error_covariance).empty()) {
      impl_->context.calibration = std::move(refined);
      impl_->context.refined = true;
    }
  }
  return out;
}

LocalizationSummary Localizer::LocalizeOnce(const Pose3& guess, const Mat6& guess_covariance) {
  const LocalizerContext& s = impl_->context;
  VERGE_THROW_IF(!AllFinite(guess.matrix()), "Localizer::Localize: non-finite guess");
  Eigen::MatrixXd check;
  VERGE_THROW_IF(!SqrtInformation(guess_covariance, &check),
                 "Localizer::Localize: the guess covariance is not symmetric positive definite");
  impl_->context.misses.Age(0.5);
  // The fine stage first: from a good guess it is all there is to do. Its measurements are
  // pooled: they are of real junctions, if not of the ones predicted.
  std::vector<internal::PooledObservation> pooled;
  const LocalizationSummary fine =
      internal::RunFineStage(s, guess, guess_covariance, {}, 0, &pooled);
  const size_t fine_pooled = pooled.size();
  if (!s.options.coarse.enabled) return fine;
  std::vector<Candidate> candidates;
  if (!internal::CoarseStageNeeded(s, guess, guess_covariance, fine, &candidates)) return fine;
  const internal::CoarseStageResult coarse =
      internal::RunCoarseStage(s, guess, guess_covariance, candidates, &pooled);
  if (std::optional<LocalizationSummary> early =
          internal::VerdictWithoutHypotheses(guess, guess_covariance, fine, coarse))
    return *early;
  const internal::Disambiguation d =
      internal::Disambiguate(s, guess, guess_covariance, fine, fine_pooled, coarse.coarse, &pooled);
  return internal::Verdict(s, guess, guess_covariance, fine, coarse, d, pooled);
}

}  // namespace verge::localization
