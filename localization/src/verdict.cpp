#include "verdict.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <sstream>
#include <string>

#include "verge/common/units.hpp"

namespace verge::localization::internal {

std::optional<LocalizationSummary> VerdictWithoutHypotheses(const Pose3& guess,
                                                            const Mat6& guess_covariance,
                                                            const LocalizationSummary& fine,
                                                            const CoarseStageResult& coarse) {
  if (!coarse.coarse.hypotheses.empty() ||
      (fine.usable() && fine.status != LocalizationStatus::kDegraded))
    return std::nullopt;
  LocalizationSummary out = fine;
  out.junctions.insert(out.junctions.end(), coarse.reports.begin(), coarse.reports.end());
  out.head_time_s += coarse.head_time_s;
  out.compute_time_s += coarse.compute_time_s;
  if (!fine.usable()) {
    out.reason = fine.reason + "; " + coarse.coarse.message;
    return out;
  }
  // A poorly determined fix from a poor guess that no coarse hypothesis confirms: where the
  // measurements leave the pose loose, the solution is the guess's prior, and the guess is
  // poor. LOST, never usable.
  out.status = LocalizationStatus::kLost;
  out.world_T_robot = guess;
  out.covariance = guess_covariance;
  out.covariance_xyzrpy = CovarianceXyzRpy(guess, guess_covariance);
  out.reason = "the fix from the guess is poorly determined (" + fine.reason +
               ") and the coarse stage cannot confirm it: " + coarse.coarse.message;
  return out;
}

namespace {

std::string Label(const Trial& t) {
  return t.hypothesis < 0 ? std::string("the guess's fix") : "#" + std::to_string(t.hypothesis);
}

std::string Where(const Pose3& p) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.3f, %.3f, %.3f m, yaw %.2f deg)", p.translation().x(),
                p.translation().y(), p.translation().z(),
                RadToDeg(std::atan2(p.linear()(1, 0), p.linear()(0, 0))));
  return std::string(b);
}

class VerdictMaker {
 public:
  VerdictMaker(const LocalizerContext& context, const Pose3& guess, const Mat6& guess_covariance,
               const LocalizationSummary& fine, const CoarseStageResult& coarse,
               const Disambiguation& d, const std::vector<PooledObservation>& pooled)
      : s_(context),
        o_(context.options),
        guess_(guess),
        guess_covariance_(guess_covariance),
        fine_(fine),
        coarse_(coarse),
        d_(d),
        pooled_(pooled) {}

  LocalizationSummary Run();

 private:
  LocalizationSummary Finish(LocalizationSummary r, const std::string& tail) const;
  LocalizationSummary Ambiguous() const;
  double Tolerance(const PooledObservation& ob) const {
    return s_.InlierTolerance(ob.p_in_head.norm());
  }
  int CountUnaccounted(std::ostringstream* diag) const;
  LocalizationSummary Rejected(const std::string& tail) const {
    LocalizationSummary r = d_.trials[d_.winner].fix;
    r.status = LocalizationStatus::kRejected;
    return Finish(r, tail);
  }

  const LocalizerContext& s_;
  const LocalizerOptions& o_;
  const Pose3 guess_;
  const Mat6 guess_covariance_;
  const LocalizationSummary& fine_;
  const CoarseStageResult& coarse_;
  const Disambiguation& d_;
  const std::vector<PooledObservation>& pooled_;
  std::ostringstream why_;
  double compute_s_ = 0.0;  // the coarse stage and the scoring
  double trials_head_s_ = 0.0, trials_compute_s_ = 0.0;
  std::vector<JunctionReport> trial_reports_;
};

LocalizationSummary VerdictMaker::Finish(LocalizationSummary r, const std::string& tail) const {
  // Every junction tried, in visiting order: the fine stage from the guess, the coarse
  // stage, the fine stage from each hypothesis tried, the probes. used/rejected: the fix's.
  r.junctions = fine_.junctions;
  r.junctions.insert(r.junctions.end(), coarse_.reports.begin(), coarse_.reports.end());
  r.junctions.insert(r.junctions.end(), trial_reports_.begin(), trial_reports_.end());
  r.junctions.insert(r.junctions.end(), d_.probe_reports.begin(), d_.probe_reports.end());
  r.head_time_s = fine_.head_time_s + coarse_.head_time_s + trials_head_s_ + d_.probe_head_time_s;
  r.compute_time_s = fine_.compute_time_s + compute_s_ + trials_compute_s_;
  r.reason = "fine stage from the guess: " + fine_.reason + "; " + why_.str() + "; " + tail;
  o_.logger.Info("localize: " + r.reason);
  return r;
}

// Ambiguous: LOST at the guess (no pose is asserted).
LocalizationSummary VerdictMaker::Ambiguous() const {
  const std::vector<Trial>& trials = d_.trials;
  const Trial& w = trials[d_.winner];
  const int margin = o_.coarse.min_explained_margin;
  LocalizationSummary r;
  r.method = fine_.method;
  r.status = LocalizationStatus::kLost;
  r.world_T_robot = guess_;
  r.covariance = guess_covariance_;
  r.covariance_xyzrpy = CovarianceXyzRpy(guess_, guess_covariance_);
  r.solves = fine_.solves;
  r.solver_iterations = fine_.solver_iterations;
  std::ostringstream tail;
  tail << "ambiguous: " << Label(w) << " at " << Where(w.fix.world_T_robot) << " (" << w.against
       << " measurements against it) is not clearly better than";
  for (size_t k = 0; k < d_.rivals.size(); ++k) {
    const int b = d_.rivals[k];
    tail << (k ? "," : "") << " " << Label(trials[b]) << " at "
         << Where(trials[b].fix.world_T_robot) << " (" << trials[b].against << " against, "
         << d_.Support(d_.winner, b) << " measurements explained by " << Label(w) << " only, "
         << d_.Support(b, d_.winner) << " by it only)";
  }
  tail << "; each rival needs " << margin << " more against it and " << margin
       << " measurements only the winner explains";
  return Finish(r, tail.str());
}

// The pooled measurements the winner leaves unexplained that its own fine stage does not
// account for. Accounted for: a re-measurement (the same point in the robot frame, within
// the inlier tolerance; the robot does not move while localising) of a junction the winner
// measured itself, either used (the other measurement's noise, not the pose, is at fault)
// or rejected as a near miss of the junction it was requested for (a mis-detection: the
// tracker locked on something next to the predicted junction), or a near miss of any
// junction (within the coarse inlier tolerance of one under the fix: explained at the
// coarse stage's resolution, inconsistent only at the gate's). Anything else is a real
// junction, measured by another stage, where the fix puts none.
int VerdictMaker::CountUnaccounted(std::ostringstream* diag) const {
  const Trial& w = d_.trials[d_.winner];
  const std::set<int> used(w.fix.junctions_used.begin(), w.fix.junctions_used.end());
  const std::set<int> rejected(w.fix.junctions_rejected.begin(), w.fix.junctions_rejected.end());
  std::vector<size_t> own;  // the winner's own measurements: used, or near-miss outliers
  for (size_t k = w.pool_begin; k < w.pool_end && k < pooled_.size(); ++k) {
    const PooledObservation& ob = pooled_[k];
    const int id = ob.measurement.junction_id();
    if (used.count(id)) {
      own.push_back(k);
      continue;
    }
    if (!rejected.count(id)) continue;
    const Vec3 p = w.fix.world_T_robot * (s_.calibration.robot_T_head * ob.p_in_head);
    const double off = (p - ob.measurement.p_in_world).norm();
    *diag << "; its outlier " << id << " is " << off << " m from that junction";
    if (off <= 2.0 * Tolerance(ob)) own.push_back(k);
  }
  int unaccounted = 0;
  for (size_t k = 0; k < pooled_.size(); ++k) {
    if (d_.explained[static_cast<size_t>(d_.winner)][k]) continue;
    const Vec3 p = s_.calibration.robot_T_head * pooled_[k].p_in_head;
    bool accounted = false;
    for (size_t q : own) {
      const Vec3 pq = s_.calibration.robot_T_head * pooled_[q].p_in_head;
      accounted = accounted || (p - pq).norm() <= Tolerance(pooled_[k]);
    }
    if (accounted) continue;
    const Vec3 p_in_world = w.fix.world_T_robot * p;
    double nearest = std::numeric_limits<double>::infinity();
    for (int id : s_.map->Within(p_in_world, Tolerance(pooled_[k]))) {
      if (const MapJunction* j = s_.map->Find(id))
        nearest = std::min(nearest, (j->p_in_world - p_in_world).norm());
    }
    if (std::isfinite(nearest)) {
      *diag << "; pooled measurement " << k << " (requested as junction "
            << pooled_[k].measurement.junction_id() << ") is outside the gate but " << nearest
            << " m from a junction: a near miss";
      continue;
    }
    ++unaccounted;
    *diag << "; pooled measurement " << k << " (requested as junction "
          << pooled_[k].measurement.junction_id() << ") is farther than " << Tolerance(pooled_[k])
          << " m from every junction";
  }
  return unaccounted;
}

LocalizationSummary VerdictMaker::Run() {
  const auto t_score = Clock::now();
  const std::vector<Trial>& trials = d_.trials;
  const CoarseResult& coarse = coarse_.coarse;
  const int n_pooled = static_cast<int>(pooled_.size());
  int hypotheses_tried = 0;
  for (const Trial& t : trials) hypotheses_tried += t.hypothesis >= 0 ? 1 : 0;
  why_ << coarse.message << "; " << hypotheses_tried << " of "
       << coarse.hypotheses.size() + coarse.tied.size() << " hypotheses tried, "
       << d_.probe_reports.size() << " discriminating junctions probed, " << n_pooled
       << " measurements pooled";
  for (const Trial& t : trials) {
    if (t.hypothesis < 0) {
      why_ << "; the guess's fix: " << LocalizationStatusName(t.fix.status);
    } else {
      why_ << "; #" << t.hypothesis << " (" << HypothesisAt(coarse, t.hypothesis).inliers
           << " inliers): " << LocalizationStatusName(t.fix.status);
    }
    if (t.counts) {
      why_ << ", " << t.against << " against (" << t.missed << " of " << t.probed
           << " probes not found" << (t.refuted ? ": refuted by its probes" : "") << ")";
    }
  }
  const int winner = d_.winner;
  const int explained_by_winner =
      winner >= 0 ? n_pooled - (trials[winner].against - trials[winner].missed) : 0;
  compute_s_ = coarse_.compute_time_s + Seconds(Clock::now() - t_score);
  for (const Trial& t : trials) {
    if (t.hypothesis < 0) continue;  // the fine stage from the guess, counted in fine_
    trials_head_s_ += t.fix.head_time_s;
    trials_compute_s_ += t.fix.compute_time_s;
    trial_reports_.insert(trial_reports_.end(), t.fix.junctions.begin(), t.fix.junctions.end());
  }
  if (winner < 0) {
    // No hypothesis gave a usable fix: report the first one's (the best coarse pose's).
    LocalizationSummary r = trials.front().fix;
    if (r.usable()) r.status = LocalizationStatus::kRejected;
    return Finish(r, "no hypothesis gives a consistent fix (" + trials.front().fix.reason + ")");
  }
  if (d_.rival >= 0) return Ambiguous();
  const Trial& w = trials[winner];
  {
    std::ostringstream diag;
    const int unaccounted = CountUnaccounted(&diag);
    // The winner's own predictions not found: a fine stage from a coarse hypothesis searches
    // tight windows (the coarse covariance, then the fix's), in which the true pose misses
    // what it predicts visible only at the measurer's miss rate; a wrong pose consistent
    // with what it did find predicts junctions where there are none. (Not for the guess's
    // own fix: its first windows were the guess's, in which a miss says little; the count
    // of unaccounted measurements covers it.)
    int not_found = 0, searched = 0;
    if (w.hypothesis >= 0) {
      for (const JunctionReport& rep : w.fix.junctions) {
        // A look that did not see it searched the same window (VisitPlan::kPerSecond).
        const bool missed = rep.missed();
        not_found += missed ? 1 : 0;
        searched += (missed || rep.used() || rep.outlier()) ? 1 : 0;
      }
    }
    const double q_miss = s_.measurer->miss_probability();
    const double p_misses = BinomialTailAtLeast(not_found, searched, q_miss);
    if (not_found > 0 && p_misses < o_.coarse.miss_alpha) {
      std::ostringstream tail;
      tail << "the best fix (" << Label(w) << ") did not find " << not_found << " of " << searched
           << " junction(s) it predicted in tight windows (probability " << p_misses
           << " at the measurer's miss rate " << q_miss << "): a consistent wrong pose, not a fix"
           << diag.str();
      return Rejected(tail.str());
    }
    // Spurious detections (of no junction) happen at the measurer's rate; more than that
    // rate explains at miss_alpha: REJECTED (with a rate of 0, any one).
    const double q_spurious = s_.measurer->spurious_probability();
    const double p_spurious =
        BinomialTailAtLeast(unaccounted, static_cast<int>(pooled_.size()), q_spurious);
    if (unaccounted > 0 && p_spurious < o_.coarse.miss_alpha) {
      std::ostringstream tail;
      tail << "the best fix (" << Label(w) << ") leaves " << unaccounted << " of " << pooled_.size()
           << " pooled measurement(s) far from every junction that its own fine stage did not "
              "measure (probability "
           << p_spurious << " at the measurer's spurious rate " << q_spurious
           << "): a consistent wrong pose, not a fix" << diag.str();
      return Rejected(tail.str());
    }
  }
  if (explained_by_winner < o_.coarse.min_explained_fraction * n_pooled) {
    std::ostringstream tail;
    tail << "the best fix (" << Label(w) << ") explains only " << explained_by_winner << " of "
         << n_pooled << " measurements";
    return Rejected(tail.str());
  }
  std::ostringstream tail;
  tail << Label(w) << " wins (" << w.against << " measurements against it): " << w.fix.reason;
  return Finish(w.fix, tail.str());
}

}  // namespace

LocalizationSummary Verdict(const LocalizerContext& context, const Pose3& guess,
                            const Mat6& guess_covariance, const LocalizationSummary& fine,
                            const CoarseStageResult& coarse, const Disambiguation& d,
                            const std::vector<PooledObservation>& pooled) {
  return VerdictMaker(context, guess, guess_covariance, fine, coarse, d, pooled).Run();
}

}  // namespace verge::localization::internal
