#include "fine_stage.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <string>

#include "verge/common/error.hpp"

namespace verge::localization::internal {
namespace {

// Whether m's CAD position carries `part`'s offset.
bool OnPart(const PoseMeasurement& m, int part) {
  for (const ModelErrorTerm& t : m.model_error)
    if (t.part == part) return true;
  return false;
}

// The measurements of `ms` on `part`.
int CountOnPart(const std::vector<PoseMeasurement>& ms, int part) {
  return static_cast<int>(std::count_if(
      ms.begin(), ms.end(), [part](const PoseMeasurement& m) { return OnPart(m, part); }));
}

// The fix's parts in physical units: u scaled by the tolerance's sigmas (widened for the
// displaced parts).
std::vector<PartReport> PartReports(const PoseSolution& solution,
                                    const std::vector<PoseMeasurement>& kept,
                                    const LocalizerOptions& o, const std::set<int>& displaced) {
  std::vector<PartReport> out;
  for (const PoseSolution::PartOffset& po : solution.part_offsets) {
    PartReport r;
    r.part = po.part;
    r.displaced = displaced.count(po.part) > 0;
    const double scale = r.displaced ? ModelTolerance::kDisplacedShiftScale : 1.0;
    Vec6 sigma;
    sigma << Vec3::Constant(scale * o.model_tolerance.part_shift_sigma_m),
        Vec3::Constant(o.model_tolerance.part_rotation_sigma_rad);
    r.prior_sigma = sigma;
    r.junctions = CountOnPart(kept, po.part);
    const Vec6 x = sigma.cwiseProduct(po.u);
    r.shift_m = x.head<3>();
    r.rotation_rad = x.tail<3>();
    r.covariance = sigma.asDiagonal() * po.covariance * sigma.asDiagonal();
    r.chi2 = po.chi2;
    r.dof = po.dof;
    r.significant =
        r.displaced || (po.dof > 0 && po.chi2 > ChiSquareQuantile(o.part_test_probability, po.dof));
    out.push_back(r);
  }
  return out;
}

// Widens the model-error terms of `part` in m to the displaced part's prior (its shift).
void WidenPart(int part, PoseMeasurement* m) {
  for (ModelErrorTerm& t : m->model_error)
    if (t.part == part) t.d_p_d_u.leftCols<3>() *= ModelTolerance::kDisplacedShiftScale;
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
  // The part test: among the parts of the last solve measured at two junctions or more and
  // not yet displaced, the one whose departure test exceeds its quantile by the largest
  // ratio (chi2 over its part_test_probability quantile, stored in *excess); -1 when none.
  // One junction is not enough: a part would then absorb a mis-association.
  int MostDepartingPart(double* excess) const;
  // Marks `part` displaced: its offset gets the wide prior in every measurement kept or
  // rejected, and its junctions rejected (at the gate or by leave-one-out) are re-admitted.
  void Displace(int part);
  // Junctions rejected (at the gate or by leave-one-out) that share a part may all be right
  // about a part displaced beyond its tolerance. On a fix that is usable as it is (its
  // outlier fraction within LocalizerOptions::max_outlier_fraction), for each part with two
  // rejected junctions or more, most first, the fix is solved again with the part displaced
  // and its junctions re-admitted; that is kept when at least two of them stay in, no
  // junction kept before is dropped, and what they add to the chi2 is within the gate of
  // their dimensions less the shift's three. A fix rejected for its outliers stays so: a
  // wrong pose also leaves outliers, some of which share a part by chance.
  void ExplainOutliersByParts();
  // Looks for candidate c in the view the head has (JunctionMeasurer::Look): true when it is
  // predicted there and not seen, which is then reported (MeasureStatus::kNotSeen) and not
  // visited; a slew to a junction the view already misses would most likely miss it again.
  bool Overlooked(const Candidate& c);
  // Scales each candidate's information by its learned chance of being found over the
  // measurer's (LocalizerOptions::miss_prior_visits): the D-optimal choice then weighs the
  // information a visit is expected to bring.
  void WeighByMisses(std::vector<Candidate>* candidates) const;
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
  const bool per_second_ = o_.plan == VisitPlan::kPerSecond;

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
  std::set<int> displaced_;  // parts found beyond their tolerance (MostDepartingPart)
  bool part_test_ = false;   // whether Solve runs the part test
  // Measurements dropped by the leave-one-out, re-admitted when their part is displaced.
  std::vector<PoseMeasurement> rejected_;
  std::vector<size_t> rejected_report_;
  int measured_count_ = 0;  // kept or rejected as outliers
  // The head's time at the junctions of this fix (head time minus the minimal motion), for
  // the budget's prediction of the next visit.
  int visits_ = 0;
  double time_at_junctions_s_ = 0.0;
  bool budget_spent_ = false;
  // The head time of a visit beyond its motion: the mean time at a junction of this fix so
  // far (frames, settling, the visits that missed), at least one frame; before_any_s before
  // the first visit.
  double TimeAtJunction(double before_any_s) const;
  // Whether the target sigma of the options is set and met by P_.
  bool TargetMet() const;
};

double FineStage::TimeAtJunction(double before_any_s) const {
  return visits_ > 0 ? std::max(s_.spec.frame_time_s, time_at_junctions_s_ / visits_)
                     : before_any_s;
}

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
  rejected_.push_back(kept_[i]);
  rejected_report_.push_back(kept_report_[i]);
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

int FineStage::MostDepartingPart(double* excess) const {
  int best = -1;
  *excess = 0.0;
  for (const PoseSolution::PartOffset& po : solution_.part_offsets) {
    if (po.dof < 1 || displaced_.count(po.part) > 0) continue;
    if (CountOnPart(kept_, po.part) < 2) continue;
    const double ratio = po.chi2 / ChiSquareQuantile(o_.part_test_probability, po.dof);
    if (ratio > 1.0 && ratio > *excess) {
      best = po.part;
      *excess = ratio;
    }
  }
  return best;
}

void FineStage::Displace(int part) {
  o_.logger.Debug("part " + std::to_string(part) +
                  " departs from its tolerance: its offset is estimated with a wide prior");
  displaced_.insert(part);
  for (PoseMeasurement& m : kept_) WidenPart(part, &m);
  const auto readmit = [&](std::vector<PoseMeasurement>* pool, std::vector<size_t>* reports) {
    for (size_t i = 0; i < pool->size();) {
      if (!OnPart((*pool)[i], part)) {
        ++i;
        continue;
      }
      WidenPart(part, &(*pool)[i]);
      JunctionReport& rep = out_.junctions[(*reports)[i]];
      rep.outcome = JunctionOutcome::kUsed;
      rep.message = "re-admitted: its part " + std::to_string(part) + " is displaced";
      kept_.push_back((*pool)[i]);
      kept_report_.push_back((*reports)[i]);
      pool->erase(pool->begin() + static_cast<long>(i));
      reports->erase(reports->begin() + static_cast<long>(i));
    }
  };
  readmit(&gated_, &gated_report_);
  readmit(&rejected_, &rejected_report_);
}

void FineStage::ExplainOutliersByParts() {
  const auto rejected_count = [this] {
    size_t n = 0;
    for (const JunctionReport& rep : out_.junctions) n += rep.outlier() ? 1 : 0;
    return n;
  };
  if (measured_count_ <= 0 ||
      static_cast<double>(rejected_count()) / measured_count_ > o_.max_outlier_fraction)
    return;
  std::map<int, int> rejected_on;  // part -> rejected measurements on it
  for (const std::vector<PoseMeasurement>* pool : {&gated_, &rejected_})
    for (const PoseMeasurement& m : *pool)
      for (const ModelErrorTerm& t : m.model_error)
        if (displaced_.count(t.part) == 0) ++rejected_on[t.part];
  std::vector<std::pair<int, int>> order;  // (count, part), most first
  for (const auto& [part, count] : rejected_on)
    if (count >= 2) order.emplace_back(count, part);
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  for (const auto& entry : order) {
    const int part = entry.second;
    if (displaced_.count(part) > 0) continue;
    // The state to return to when the part does not explain its junctions.
    const auto kept = kept_;
    const auto kept_report = kept_report_;
    const auto gated = gated_;
    const auto gated_report = gated_report_;
    const auto rejected = rejected_;
    const auto rejected_report = rejected_report_;
    const auto displaced = displaced_;
    const auto junctions = out_.junctions;
    const auto progress = out_.progress;
    const PoseSolution solution = solution_;
    const Pose3 estimate = estimate_;
    const Mat6 P = P_;
    std::set<size_t> readmitted;
    for (size_t i = 0; i < gated_.size(); ++i)
      if (OnPart(gated_[i], part)) readmitted.insert(gated_report_[i]);
    for (size_t i = 0; i < rejected_.size(); ++i)
      if (OnPart(rejected_[i], part)) readmitted.insert(rejected_report_[i]);
    int dof_before = 0;
    const double chi2_before = TotalChi2(solution_, &dof_before);
    Displace(part);
    Solve();
    int still_in = 0, dims_in = 0;
    for (size_t i = 0; i < kept_report_.size(); ++i)
      if (readmitted.count(kept_report_[i]) > 0) {
        ++still_in;
        dims_in += kept_[i].dimension();
      }
    const std::set<size_t> kept_now(kept_report_.begin(), kept_report_.end());
    bool none_dropped = true;
    for (size_t r : kept_report) none_dropped &= kept_now.count(r) > 0;
    int dof = 0;
    const double chi2 = TotalChi2(solution_, &dof);
    const bool fits = solution_.status != SolveStatus::kNoSolution && dims_in > 3 &&
                      chi2 - chi2_before <= ChiSquareQuantile(o_.gate_probability, dims_in - 3);
    if (still_in >= 2 && none_dropped && fits) {
      o_.logger.Debug("part " + std::to_string(part) + " displaced explains " +
                      std::to_string(still_in) + " rejected junctions");
      continue;
    }
    kept_ = kept;
    kept_report_ = kept_report;
    gated_ = gated;
    gated_report_ = gated_report;
    rejected_ = rejected;
    rejected_report_ = rejected_report;
    displaced_ = displaced;
    out_.junctions = junctions;
    out_.progress = progress;
    solution_ = solution;
    estimate_ = estimate;
    P_ = P;
  }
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
    const bool inconsistent =
        kept_.size() > 2 && dof >= 1 && chi2 > ChiSquareQuantile(o_.gate_probability, dof);
    double part_excess = 0.0;
    const int part = part_test_ ? MostDepartingPart(&part_excess) : -1;
    if (!inconsistent && part < 0) break;
    // Inconsistent: leave each measurement out in turn (robust to the masking a single
    // gross error causes in a small batch) and drop the one whose removal explains most
    // of the excess, if that drop is itself significant. A part departing from its
    // tolerance competes with it: the more significant explanation is taken (a displaced
    // plate moves several junctions a little each; a mis-association moves one a lot).
    double best_drop = 0.0;
    const int worst = inconsistent ? WorstByLeaveOneOut(chi2, &best_drop) : -1;
    const double junction_excess =
        worst >= 0 ? best_drop / ChiSquareQuantile(o_.gate_probability,
                                                   kept_[static_cast<size_t>(worst)].dimension())
                   : 0.0;
    if (part >= 0 && part_excess >= junction_excess) {
      Displace(part);
      continue;
    }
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
    if (per_second_ && visits_ > 0 && Overlooked(c)) continue;
    const double motion_bound_s = s_.MotionBound(c);
    if (o_.head_budget_s > 0) {
      // The head time this visit is predicted to take: the motion (without its frame) plus
      // the mean time spent at each junction of this fix so far (one frame before any).
      const double predicted_s =
          motion_bound_s - s_.spec.frame_time_s + TimeAtJunction(s_.spec.frame_time_s);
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
    if (per_second_ && (m.status == MeasureStatus::kOk || m.status == MeasureStatus::kNotFound))
      s_.misses.Record(c.junction_id, m.status == MeasureStatus::kNotFound);
    if (m.status != MeasureStatus::kOk) {
      rep.outcome = JunctionOutcome::kMeasured;
      out_.junctions.push_back(rep);
      continue;
    }
    const PoseMeasurement pm = s_.ToPose(c, m);
    if (observations_) {
      Vec3 p_in_head = Vec3::Zero();
      if (s_.HeadPoint(m, c.p_in_head, &p_in_head))
        observations_->push_back({pm, p_in_head, m.lines, m.line_sigma_rad});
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

void FineStage::WeighByMisses(std::vector<Candidate>* candidates) const {
  if (!per_second_) return;
  const double q = s_.measurer->miss_probability();
  for (Candidate& c : *candidates) {
    const double p = s_.misses.MissProbability(c.junction_id, q, o_.miss_prior_visits);
    if (p != q) c.information *= (1.0 - p) / (1.0 - q);
  }
}

bool FineStage::Overlooked(const Candidate& c) {
  // The look is the measurer's work, as a visit is: not in the stage's compute time.
  const auto t0 = Clock::now();
  const JunctionLook look =
      s_.measurer->Look(c.junction_id, c.p_in_world, estimate_ * s_.calibration.robot_T_head,
                        s_.SearchHalfSizePx(c, estimate_, P_));
  measuring_ += Clock::now() - t0;
  out_.head_time_s += look.head_time_s;
  if (look.status != LookStatus::kNotSeen) return false;
  tried_.insert(c.junction_id);
  s_.misses.Record(c.junction_id, true);
  JunctionReport rep;
  rep.junction_id = c.junction_id;
  rep.measure_status = MeasureStatus::kNotSeen;
  rep.outcome = JunctionOutcome::kMeasured;
  rep.head_time_s = look.head_time_s;
  rep.distance_m = c.distance_m;
  rep.message = "not seen in the current view, not visited: " + look.message;
  out_.junctions.push_back(rep);
  return true;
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
    std::vector<Candidate> candidates =
        PredictCandidates(*s_.map, s_.calibration, s_.spec, estimate_, o_.selection, tried_);
    WeighByMisses(&candidates);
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
    const std::vector<int> order =
        per_second_ ? SelectPerSecond(candidates, info, want, s_.measurer->CurrentEncoders(),
                                      s_.spec, TimeAtJunction(4.0 * s_.spec.frame_time_s))
                    : OrderVisits(candidates, SelectDOptimal(candidates, info, want),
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
  // The part test runs on the finished fix, with all its measurements: a part found
  // departing early, from a few junctions and a poor estimate, would stay displaced.
  if (solved_ && !o_.model_tolerance.exact()) {
    part_test_ = true;
    Solve();
    ExplainOutliersByParts();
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
  out_.parts = PartReports(solution_, kept_, o_, displaced_);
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
