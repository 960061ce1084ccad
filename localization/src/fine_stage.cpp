#include "fine_stage.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "verge/common/error.hpp"

namespace verge::localization::internal {
namespace {

// The fix's parts in physical units: u scaled by the tolerance's sigmas.
std::vector<PartReport> PartReports(const PoseSolution& solution,
                                    const std::vector<PoseMeasurement>& kept,
                                    const LocalizerOptions& o) {
  std::vector<PartReport> out;
  Vec6 sigma;
  sigma << Vec3::Constant(o.model_tolerance.part_shift_sigma_m),
      Vec3::Constant(o.model_tolerance.part_rotation_sigma_rad);
  for (const PoseSolution::PartOffset& po : solution.part_offsets) {
    PartReport r;
    r.part = po.part;
    for (const PoseMeasurement& m : kept)
      for (const ModelErrorTerm& t : m.model_error) r.junctions += t.part == po.part ? 1 : 0;
    const Vec6 x = sigma.cwiseProduct(po.u);
    r.shift_m = x.head<3>();
    r.rotation_rad = x.tail<3>();
    r.covariance = sigma.asDiagonal() * po.covariance * sigma.asDiagonal();
    r.chi2 = po.chi2;
    r.dof = po.dof;
    r.significant = po.dof > 0 && po.chi2 > ChiSquareQuantile(o.gate_probability, po.dof);
    out.push_back(r);
  }
  return out;
}

}  // namespace

namespace {

// The state of one fine stage: the estimate, the measurements kept and gated, the summary
// being filled.
class FineStage {
 public:
  FineStage(const LocalizerContext& context, const Pose3& guess, const Mat6& guess_covariance,
            std::set<int> tried, int attempted, std::vector<PooledObservation>* observations,
            int max_attempts)
      : s_(context),
        o_(context.options),
        guess_(guess),
        guess_covariance_(guess_covariance),
        tried_(std::move(tried)),
        attempted_(attempted),
        observations_(observations),
        attempts_cap_(max_attempts > 0 ? std::min(max_attempts, o_.max_attempts)
                                       : o_.max_attempts) {}

  LocalizationSummary Run();

 private:
  double TotalChi2(const PoseSolution& sol, int* dof) const;
  PoseSolution SolveWith(const std::vector<PoseMeasurement>& ms);
  void Reject(size_t i, const std::string& why);
  void Solve();
  // Leave-one-out: the kept measurement whose removal drops the chi2 most, significantly;
  // -1 when none does.
  int WorstByLeaveOneOut(double chi2, double* best_drop);
  void MeasureBatch(const std::vector<Candidate>& candidates, const std::vector<int>& order,
                    int* gated_in_batch, int* measured_in_batch);
  void Readmit();
  LocalizationSummary Verdict();

  const LocalizerContext& s_;
  const LocalizerOptions& o_;
  const Pose3 guess_;
  const Mat6 guess_covariance_;
  std::set<int> tried_;
  int attempted_;
  std::vector<PooledObservation>* observations_;
  const int attempts_cap_;  // junctions tried at most (failed measurements included)

  LocalizationSummary out_;
  Mat6 prior_information_ = Mat6::Identity();
  Clock::time_point t_start_;
  Clock::duration measuring_{0};
  Pose3 estimate_ = Pose3::Identity();
  Mat6 P_ = Mat6::Identity();
  std::vector<PoseMeasurement> kept_;
  std::vector<size_t> kept_report_;     // index into out_.junctions
  std::vector<PoseMeasurement> gated_;  // rejected at the gate (may be re-examined)
  std::vector<size_t> gated_report_;
  bool solved_ = false;
  PoseSolution solution_;
  int measured_count_ = 0;  // kept or rejected as outliers
  // The head's time at the junctions of this fix (head time minus the minimal motion), for
  // the budget's prediction of the next visit.
  int visits_ = 0;
  double time_at_junctions_s_ = 0.0;
  bool budget_spent_ = false;
  // Whether the target sigma of the options is set and met by P_.
  bool TargetMet() const;
};

bool FineStage::TargetMet() const {
  if (o_.target_sigma_translation_m <= 0 && o_.target_sigma_rotation_rad <= 0) return false;
  const auto radius = [](const Eigen::Matrix3d& block) {
    return std::sqrt(std::max(0.0, block.trace()));
  };
  if (o_.target_sigma_translation_m > 0 &&
      !(radius(P_.topLeftCorner<3, 3>()) <= o_.target_sigma_translation_m))
    return false;
  if (o_.target_sigma_rotation_rad > 0 &&
      !(radius(P_.bottomRightCorner<3, 3>()) <= o_.target_sigma_rotation_rad))
    return false;
  return true;
}

// Chi-square of a solution: measurements plus the prior's residual; dof = dims (+6 - 6).
double FineStage::TotalChi2(const PoseSolution& sol, int* dof) const {
  double c = sol.chi2;
  *dof = 0;
  for (const PoseMeasurement& m : kept_) *dof += m.dimension();
  if (o_.use_prior) {
    const Vec6 d = TangentBetween(guess_, sol.world_T_robot);
    c += d.dot(prior_information_ * d);
  } else {
    *dof -= 6;
  }
  return c;
}

PoseSolution FineStage::SolveWith(const std::vector<PoseMeasurement>& ms) {
  const PosePrior prior{guess_, guess_covariance_};
  PoseSolution sol =
      SolvePose(ms, s_.calibration, estimate_, o_.use_prior ? &prior : nullptr, o_.solver);
  ++out_.solves;
  out_.solver_iterations += sol.iterations;
  return sol;
}

void FineStage::Reject(size_t i, const std::string& why) {
  JunctionReport& rep = out_.junctions[kept_report_[i]];
  rep.outcome = JunctionOutcome::kOutlier;
  rep.message = why;
  o_.logger.Debug("junction " + std::to_string(rep.junction_id) + " rejected: " + why);
  kept_.erase(kept_.begin() + static_cast<long>(i));
  kept_report_.erase(kept_report_.begin() + static_cast<long>(i));
}

int FineStage::WorstByLeaveOneOut(double chi2, double* best_drop) {
  int worst = -1;
  *best_drop = 0.0;
  for (size_t i = 0; i < kept_.size(); ++i) {
    std::vector<PoseMeasurement> others = kept_;
    others.erase(others.begin() + static_cast<long>(i));
    const PoseSolution sol_i = SolveWith(others);
    if (sol_i.status == SolveStatus::kNoSolution) continue;
    double chi2_i = sol_i.chi2;
    if (o_.use_prior) {
      const Vec6 d = TangentBetween(guess_, sol_i.world_T_robot);
      chi2_i += d.dot(prior_information_ * d);
    }
    const double drop = chi2 - chi2_i;
    if (drop > ChiSquareQuantile(o_.gate_probability, kept_[i].dimension()) && drop > *best_drop) {
      worst = static_cast<int>(i);
      *best_drop = drop;
    }
  }
  return worst;
}

void FineStage::Solve() {
  for (;;) {
    solution_ = SolveWith(kept_);
    if (solution_.status == SolveStatus::kNoSolution) return;
    for (size_t i = 0; i < kept_.size(); ++i) {
      Eigen::Matrix<double, Eigen::Dynamic, 6> H;
      const Eigen::VectorXd r =
          WhitenedResidual(kept_[i], s_.calibration, solution_.world_T_robot, &H);
      out_.junctions[kept_report_[i]].mahalanobis2 =
          Mahalanobis2(r, H, solution_.covariance, -1.0,
                       NuisanceSensitivity(kept_[i], s_.calibration, solution_.world_T_robot, H));
    }
    int dof = 0;
    const double chi2 = TotalChi2(solution_, &dof);
    if (kept_.size() <= 2 || dof < 1 || chi2 <= ChiSquareQuantile(o_.gate_probability, dof)) break;
    // Inconsistent: leave each measurement out in turn (robust to the masking a single
    // gross error causes in a small batch) and drop the one whose removal explains most
    // of the excess, if that drop is itself significant.
    double best_drop = 0.0;
    const int worst = WorstByLeaveOneOut(chi2, &best_drop);
    if (worst < 0) break;
    Reject(static_cast<size_t>(worst),
           "leaving it out removes a chi2 of " + std::to_string(best_drop) + " from the fix");
  }
  estimate_ = solution_.world_T_robot;
  P_ = solution_.covariance;
  solved_ = true;
  FixProgress progress;
  progress.head_time_s = out_.head_time_s;
  progress.junctions_used = static_cast<int>(kept_.size());
  progress.world_T_robot = estimate_;
  progress.covariance = P_;
  out_.progress.push_back(progress);
}

void FineStage::MeasureBatch(const std::vector<Candidate>& candidates,
                             const std::vector<int>& order, int* gated_in_batch,
                             int* measured_in_batch) {
  for (int idx : order) {
    const Candidate& c = candidates[idx];
    const double motion_bound_s = s_.MotionBound(c);
    if (o_.head_budget_s > 0) {
      // The head time this visit is predicted to take: the motion (without its frame) plus
      // the mean time spent at each junction of this fix so far (one frame before any).
      const double at_junction_s =
          visits_ > 0 ? std::max(s_.spec.frame_time_s, time_at_junctions_s_ / visits_)
                      : s_.spec.frame_time_s;
      const double predicted_s = motion_bound_s - s_.spec.frame_time_s + at_junction_s;
      if (out_.head_time_s + predicted_s > o_.head_budget_s) {
        budget_spent_ = true;
        return;
      }
    }
    tried_.insert(c.junction_id);
    ++attempted_;
    const auto t0 = Clock::now();
    const JunctionMeasurement m = s_.Read(
        s_.measurer->Measure(c.junction_id, c.p_in_world, estimate_ * s_.calibration.robot_T_head,
                             s_.SearchHalfSizePx(c, estimate_, P_)));
    measuring_ += Clock::now() - t0;
    JunctionReport rep;
    rep.junction_id = c.junction_id;
    rep.measure_status = m.status;
    rep.head_time_s = m.head_time_s;
    rep.motion_bound_s = m.head_time_s > 0 ? motion_bound_s : 0.0;
    rep.distance_m = c.distance_m;
    rep.message = m.message;
    out_.head_time_s += m.head_time_s;
    ++visits_;
    time_at_junctions_s_ += std::max(0.0, m.head_time_s - (motion_bound_s - s_.spec.frame_time_s));
    if (o_.progress) o_.progress(static_cast<size_t>(attempted_), attempts_cap_, "localize");
    if (m.status != MeasureStatus::kOk) {
      rep.outcome = JunctionOutcome::kMeasured;
      out_.junctions.push_back(rep);
      continue;
    }
    const PoseMeasurement pm = s_.ToPose(c, m);
    if (observations_) {
      Vec3 p_in_head = Vec3::Zero();
      if (s_.HeadPoint(m, c.p_in_head, &p_in_head)) observations_->push_back({pm, p_in_head});
    }
    Eigen::Matrix<double, Eigen::Dynamic, 6> H;
    const Eigen::VectorXd r = WhitenedResidual(pm, s_.calibration, estimate_, &H);
    if (!AllFinite(r)) {
      rep.outcome = JunctionOutcome::kInvalid;
      rep.message = "measurement covariance not positive definite";
      out_.junctions.push_back(rep);
      continue;
    }
    ++measured_count_;
    ++*measured_in_batch;
    rep.mahalanobis2 =
        Mahalanobis2(r, H, P_, +1.0, NuisanceSensitivity(pm, s_.calibration, estimate_, H));
    if (rep.mahalanobis2 > ChiSquareQuantile(o_.gate_probability, pm.dimension())) {
      rep.outcome = JunctionOutcome::kOutlier;
      rep.message = "innovation beyond the gate";
      out_.junctions.push_back(rep);
      gated_.push_back(pm);
      gated_report_.push_back(out_.junctions.size() - 1);
      ++*gated_in_batch;
      continue;
    }
    rep.outcome = JunctionOutcome::kUsed;
    out_.junctions.push_back(rep);
    kept_.push_back(pm);
    kept_report_.push_back(out_.junctions.size() - 1);
  }
}

// Most of a batch gated out: the estimate itself may be wrong (a gross error that a small
// first batch could not expose). Pool everything and let the leave-one-out snooping decide
// again, from the guess.
void FineStage::Readmit() {
  o_.logger.Debug("most of the batch gated out: re-examining all measurements together");
  for (size_t i = 0; i < gated_.size(); ++i) {
    out_.junctions[gated_report_[i]].outcome = JunctionOutcome::kUsed;
    out_.junctions[gated_report_[i]].message = "re-admitted";
    kept_.push_back(gated_[i]);
    kept_report_.push_back(gated_report_[i]);
  }
  gated_.clear();
  gated_report_.clear();
  estimate_ = guess_;
  P_ = guess_covariance_;
}

LocalizationSummary FineStage::Run() {
  out_.method = s_.measurer->method();
  out_.world_T_robot = guess_;
  out_.covariance = guess_covariance_;
  out_.covariance_xyzrpy = CovarianceXyzRpy(guess_, guess_covariance_);
  Eigen::MatrixXd prior_sqrt;
  VERGE_THROW_IF(!AllFinite(guess_.matrix()), "Localizer::Localize: non-finite guess");
  VERGE_THROW_IF(!SqrtInformation(guess_covariance_, &prior_sqrt),
                 "Localizer::Localize: the guess covariance is not symmetric positive definite");
  prior_information_ = prior_sqrt.transpose() * prior_sqrt;
  t_start_ = Clock::now();
  estimate_ = guess_;
  P_ = guess_covariance_;
  out_.stop = FixStop::kJunctions;
  for (;;) {
    if (measured_count_ >= o_.max_junctions) {
      out_.stop = FixStop::kJunctions;
      break;
    }
    if (attempted_ >= attempts_cap_) {
      out_.stop = FixStop::kAttempts;
      break;
    }
    const int want = std::min({solved_ ? o_.batch : o_.initial_batch,
                               o_.max_junctions - measured_count_, attempts_cap_ - attempted_});
    const std::vector<Candidate> candidates =
        PredictCandidates(*s_.map, s_.calibration, s_.spec, estimate_, o_.selection, tried_);
    if (candidates.empty()) {
      o_.logger.Debug("no more candidate junctions from the current estimate");
      out_.stop = FixStop::kNoCandidates;
      break;
    }
    Mat6 info = prior_information_;
    if (solved_) {
      Eigen::MatrixXd Ls;
      if (SqrtInformation(P_, &Ls)) info = Ls.transpose() * Ls;
    }
    const std::vector<int> order = OrderVisits(candidates, SelectDOptimal(candidates, info, want),
                                               s_.measurer->CurrentEncoders(), s_.spec);
    int gated_in_batch = 0, measured_in_batch = 0;
    MeasureBatch(candidates, order, &gated_in_batch, &measured_in_batch);
    if (solved_ && gated_in_batch > 0 && 2 * gated_in_batch >= measured_in_batch) Readmit();
    // The first solve waits for three measurements, so that leaving one out can expose a
    // gross error in it.
    if (kept_.size() >= 3 || (solved_ && !kept_.empty())) Solve();
    if (solved_ && TargetMet()) {
      out_.stop = FixStop::kTargetSigma;
      break;
    }
    if (budget_spent_) {
      out_.stop = FixStop::kHeadBudget;
      break;
    }
  }
  return Verdict();
}

LocalizationSummary FineStage::Verdict() {
  for (const JunctionReport& rep : out_.junctions) {
    if (rep.used()) out_.junctions_used.push_back(rep.junction_id);
    if (rep.outlier()) out_.junctions_rejected.push_back(rep.junction_id);
  }
  out_.compute_time_s = Seconds(Clock::now() - t_start_ - measuring_);
  const int measured =
      static_cast<int>(out_.junctions_used.size() + out_.junctions_rejected.size());
  std::ostringstream reason;
  if (static_cast<int>(kept_.size()) < o_.min_junctions || !solved_) {
    out_.status = LocalizationStatus::kLost;
    reason << "only " << kept_.size() << " junction(s) measured and kept of " << attempted_
           << " tried (need " << o_.min_junctions << ")";
    out_.reason = reason.str();
    o_.logger.Warning("localize: " + out_.reason);
    return out_;
  }
  out_.world_T_robot = estimate_;
  out_.covariance = P_;
  out_.covariance_xyzrpy = CovarianceXyzRpy(estimate_, P_);
  // Consistency: the measurements' residuals plus the prior's, against chi-square.
  int dof = 0;
  const double chi2 = TotalChi2(solution_, &dof);
  out_.chi2 = chi2;
  out_.dof = dof;
  out_.calibration_error = solution_.calibration_error;
  out_.calibration_error_covariance = solution_.calibration_error_covariance;
  out_.parts = PartReports(solution_, kept_, o_);
  const double fraction_rejected =
      measured > 0 ? static_cast<double>(out_.junctions_rejected.size()) / measured : 0.0;
  const Vec6 moved = TangentBetween(guess_, estimate_);
  const double prior_d2 = moved.dot(prior_information_ * moved);
  if (prior_d2 > ChiSquareQuantile(o_.gate_probability, 6)) {
    // The fix lies outside what the guess covariance allows: a consistent set of
    // mis-associations (a periodic structure) rather than a correction of the guess.
    out_.status = LocalizationStatus::kRejected;
    reason << "the fix is " << std::sqrt(prior_d2)
           << " sigma from the guess: outside its stated uncertainty";
  } else if (fraction_rejected > o_.max_outlier_fraction) {
    out_.status = LocalizationStatus::kRejected;
    reason << out_.junctions_rejected.size() << " of " << measured
           << " measured junctions are outliers";
  } else if (dof >= 1 && chi2 > ChiSquareQuantile(o_.consistency_probability, dof)) {
    out_.status = LocalizationStatus::kRejected;
    reason.precision(4);
    reason << "inconsistent fix: chi2 " << chi2 << " > "
           << ChiSquareQuantile(o_.consistency_probability, dof) << " (" << dof << " dof)";
  } else if (solution_.status == SolveStatus::kDegraded) {
    out_.status = LocalizationStatus::kDegraded;
    reason << solution_.message;
  } else {
    out_.status = LocalizationStatus::kOk;
    reason << solution_.message;
  }
  out_.reason = reason.str();
  o_.logger.Info("localize: " + out_.BriefReport());
  return out_;
}

}  // namespace

LocalizationSummary RunFineStage(const LocalizerContext& context, const Pose3& guess,
                                 const Mat6& guess_covariance, std::set<int> tried, int attempted,
                                 std::vector<PooledObservation>* observations, int max_attempts) {
  return FineStage(context, guess, guess_covariance, std::move(tried), attempted, observations,
                   max_attempts)
      .Run();
}

}  // namespace verge::localization::internal
