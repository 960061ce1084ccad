#include "disambiguation.hpp"

#include <algorithm>
#include <functional>
#include <tuple>

#include "fine_stage.hpp"

namespace verge::localization::internal {

int Disambiguation::Support(int a, int b) const {
  int n = 0;
  const std::vector<char>& ea = explained[static_cast<size_t>(a)];
  const std::vector<char>& eb = explained[static_cast<size_t>(b)];
  for (size_t k = 0; k < ea.size(); ++k) n += ea[k] && !eb[k] ? 1 : 0;
  return n;
}

namespace {

class Disambiguator {
 public:
  Disambiguator(const LocalizerContext& context, const Pose3& guess, const Mat6& guess_covariance,
                const CoarseResult& coarse, std::vector<PooledObservation>* pooled)
      : s_(context),
        o_(context.options),
        guess_(guess),
        coarse_(coarse),
        pooled_(*pooled),
        guess_information_(guess_covariance.inverse()),
        same_gate_(ChiSquareQuantile(0.999, 6)),
        margin_(context.options.coarse.min_explained_margin) {}

  Disambiguation Run(const LocalizationSummary& fine, size_t fine_pooled);

 private:
  // Evidence against a pose: the pooled measurements no CAD junction explains under it.
  int Unexplained(const Pose3& pose, const Mat6& P) const {
    int n = 0;
    for (const PooledObservation& ob : pooled_) n += s_.Explained(ob, pose, P) ? 0 : 1;
    return n;
  }
  bool InsideGuess(const Pose3& pose) const {
    const Vec6 moved = TangentBetween(guess_, pose);
    return moved.dot(guess_information_ * moved) <= same_gate_;
  }
  void RunTrials();
  int BestCountingFix();
  int NextHypothesis(std::vector<bool>* pending, std::vector<int>* screened,
                     size_t considered) const;
  void RunTrial(int hypothesis);
  bool DistinctFrom(int a, int b) const;
  bool Refuted(const Trial& t) const {
    return t.missed > 0 &&
           BinomialTailAtLeast(t.missed, t.probed, s_.measurer->miss_probability()) <
               o_.coarse.miss_alpha;
  }
  bool ClearlyWorse(int w, int b) const {
    const std::vector<Trial>& t = d_.trials;
    return t[b].against >= t[w].against + margin_ && d_.Support(w, b) >= margin_;
  }
  void Decide();
  int ProbeRound(std::vector<std::set<int>>* probed);
  // The candidates predicted from contender ai that discriminate against another contender,
  // as (number of contenders it discriminates against, -distance, -index): largest first.
  std::vector<std::tuple<int, double, int>> Discriminating(int ai,
                                                           const std::vector<int>& contenders,
                                                           const std::vector<Candidate>& cs) const;

  const LocalizerContext& s_;
  const LocalizerOptions& o_;
  const Pose3 guess_;
  const CoarseResult& coarse_;
  std::vector<PooledObservation>& pooled_;
  const Mat6 guess_information_;
  const double same_gate_;
  const int margin_;
  Disambiguation d_;
};

int Disambiguator::BestCountingFix() {
  int best_fix = -1;
  std::vector<Trial>& trials = d_.trials;
  for (size_t i = 0; i < trials.size(); ++i) {
    if (!trials[i].counts) continue;
    trials[i].against =
        trials[i].missed + Unexplained(trials[i].fix.world_T_robot, trials[i].fix.covariance);
    if (best_fix < 0 || trials[i].against < trials[best_fix].against)
      best_fix = static_cast<int>(i);
  }
  return best_fix;
}

// The pending hypothesis among the first `considered` that leaves fewest pooled measurements
// unexplained under the coarse covariance; hypotheses inside the 99.9 % region of a fix
// already made (they would converge to it) are dropped. -1 when none is left.
int Disambiguator::NextHypothesis(std::vector<bool>* pending, std::vector<int>* screened,
                                  size_t considered) const {
  int next = -1;
  for (size_t h = 0; h < considered; ++h) {
    if (!(*pending)[h]) continue;
    const CoarseHypothesis& ch = HypothesisAt(coarse_, static_cast<int>(h));
    const Pose3& hp = ch.world_T_robot;
    bool duplicate = false;
    for (const Trial& t : d_.trials) {
      if (!t.counts) continue;
      const Vec6 d = TangentBetween(t.fix.world_T_robot, hp);
      const Mat6 S = t.fix.covariance + ch.covariance;
      duplicate = duplicate || d.dot(S.ldlt().solve(d)) <= same_gate_;
    }
    if (duplicate) {
      (*pending)[h] = false;
      continue;
    }
    (*screened)[h] = Unexplained(hp, ch.covariance);
    if (next < 0 || (*screened)[h] < (*screened)[next]) next = static_cast<int>(h);
  }
  return next;
}

void Disambiguator::RunTrial(int hypothesis) {
  Trial t;
  t.hypothesis = hypothesis;
  t.pool_begin = pooled_.size();
  const CoarseHypothesis& ch = HypothesisAt(coarse_, hypothesis);
  t.fix = RunFineStage(s_, ch.world_T_robot, ch.covariance, {}, 0, &pooled_, o_.max_junctions + 4);
  t.pool_end = pooled_.size();
  t.counts = t.fix.usable() && InsideGuess(t.fix.world_T_robot);
  if (t.fix.usable() && !t.counts) {
    t.fix.status = LocalizationStatus::kRejected;
    t.fix.reason =
        "the fix lies outside the first guess's stated uncertainty (" + t.fix.reason + ")";
  }
  d_.trials.push_back(std::move(t));
}

// Fine stages from the hypotheses, the most promising first, while one may still compete
// with the best fix so far: the head only visits what can change the decision. The ties the
// coarse stage's cap left out (CoarseResult::tied) challenge a fix: once one counts they
// are screened the same way, since on the measurements pooled since the coarse stage a
// copy it could not rank may explain more than the fix, and nothing else would test it.
// Without a counting fix they are not tried (the stop is LOST either way, and the head
// time would grow with the number of ties).
void Disambiguator::RunTrials() {
  const size_t n = coarse_.hypotheses.size() + coarse_.tied.size();
  std::vector<bool> pending(n, true);
  std::vector<int> screened(n, 0);  // unexplained under the hypothesis
  for (;;) {
    const int best_fix = BestCountingFix();
    const int next =
        NextHypothesis(&pending, &screened, best_fix >= 0 ? n : coarse_.hypotheses.size());
    if (next < 0) break;
    if (best_fix >= 0 && screened[next] >= d_.trials[best_fix].against + margin_) break;
    pending[next] = false;
    RunTrial(next);
  }
}

bool Disambiguator::DistinctFrom(int a, int b) const {
  const std::vector<Trial>& trials = d_.trials;
  const Vec6 d = TangentBetween(trials[a].fix.world_T_robot, trials[b].fix.world_T_robot);
  const Mat6 S = trials[a].fix.covariance + trials[b].fix.covariance;
  return !AllFinite(d) || d.dot(S.ldlt().solve(d)) > same_gate_;
}

void Disambiguator::Decide() {
  std::vector<Trial>& trials = d_.trials;
  int& winner = d_.winner;
  int& rival = d_.rival;
  winner = rival = -1;
  d_.rivals.clear();
  d_.explained.assign(trials.size(), std::vector<char>(pooled_.size(), 0));
  for (size_t i = 0; i < trials.size(); ++i) {
    Trial& t = trials[i];
    if (!t.counts) continue;
    int unexplained_here = 0;
    for (size_t k = 0; k < pooled_.size(); ++k) {
      d_.explained[i][k] = s_.Explained(pooled_[k], t.fix.world_T_robot, t.fix.covariance) ? 1 : 0;
      unexplained_here += d_.explained[i][k] ? 0 : 1;
    }
    t.against = t.missed + unexplained_here;
    t.refuted = Refuted(t);
    if (t.refuted) continue;
    if (winner < 0 || t.against < trials[winner].against ||
        (t.against == trials[winner].against &&
         t.fix.junctions_used.size() > trials[winner].fix.junctions_used.size())) {
      winner = static_cast<int>(i);
    }
  }
  if (winner < 0) return;
  for (size_t i = 0; i < trials.size(); ++i) {
    const int b = static_cast<int>(i);
    if (b == winner || !trials[i].counts || trials[i].refuted || !DistinctFrom(winner, b)) continue;
    if (ClearlyWorse(winner, b)) continue;
    d_.rivals.push_back(b);
    // The strongest rival: least evidence against it, then most support over the winner.
    if (rival < 0 || trials[i].against < trials[rival].against ||
        (trials[i].against == trials[rival].against &&
         d_.Support(b, winner) > d_.Support(rival, winner))) {
      rival = b;
    }
  }
}

std::vector<std::tuple<int, double, int>> Disambiguator::Discriminating(
    int ai, const std::vector<int>& contenders, const std::vector<Candidate>& cs) const {
  const Trial& a = d_.trials[ai];
  std::vector<std::tuple<int, double, int>> ranked;
  for (size_t ci = 0; ci < cs.size(); ++ci) {
    const Candidate& c = cs[ci];
    const double tol = s_.InlierTolerance(c.distance_m);
    int against_others = 0;
    for (int bi : contenders) {
      if (bi == ai) continue;
      // Where b says the head would be looking: a junction there does not discriminate.
      const Vec3 elsewhere =
          d_.trials[bi].fix.world_T_robot * (a.fix.world_T_robot.inverse() * c.p_in_world);
      if (s_.map->Within(elsewhere, tol).empty()) ++against_others;
    }
    if (against_others > 0)
      ranked.emplace_back(against_others, -c.distance_m, -static_cast<int>(ci));
  }
  std::sort(ranked.begin(), ranked.end(), std::greater<>());
  return ranked;
}

// One round of probes by every contender (the winner and every rival); the number of probes
// that found a junction or reported NOT_FOUND. probed: per fix, the junction ids it probed
// (the same id seen from another fix is another place).
int Disambiguator::ProbeRound(std::vector<std::set<int>>* probed) {
  std::vector<int> contenders = {d_.winner};
  contenders.insert(contenders.end(), d_.rivals.begin(), d_.rivals.end());
  int measured_now = 0;
  for (int ai : contenders) {
    Trial& a = d_.trials[ai];
    std::set<int>& probed_a = (*probed)[static_cast<size_t>(ai)];
    const std::vector<Candidate> cs = PredictCandidates(
        *s_.map, s_.calibration, s_.spec, a.fix.world_T_robot, o_.selection, probed_a);
    const std::vector<std::tuple<int, double, int>> ranked = Discriminating(ai, contenders, cs);
    for (size_t k = 0; k < ranked.size() && static_cast<int>(k) < o_.coarse.probes_per_round; ++k) {
      const Candidate& c = cs[static_cast<size_t>(-std::get<2>(ranked[k]))];
      probed_a.insert(c.junction_id);
      const double motion_bound_s = s_.MotionBound(c);
      const JunctionMeasurement m = s_.Read(s_.measurer->Measure(
          c.junction_id, c.p_in_world, a.fix.world_T_robot * s_.calibration.robot_T_head,
          s_.SearchHalfSizePx(c, a.fix.world_T_robot, a.fix.covariance)));
      d_.probe_head_time_s += m.head_time_s;
      d_.probe_reports.push_back(ReportOf(c, m, JunctionStage::kProbe));
      d_.probe_reports.back().motion_bound_s = m.head_time_s > 0 ? motion_bound_s : 0.0;
      Vec3 p_in_head = Vec3::Zero();
      if (m.status == MeasureStatus::kOk && s_.HeadPoint(m, c.p_in_head, &p_in_head)) {
        pooled_.push_back({s_.ToPose(c, m), p_in_head, m.lines, m.line_sigma_rad});
        ++a.probed;
        ++measured_now;
      } else if (m.status == MeasureStatus::kNotFound) {
        ++a.missed;
        ++a.probed;
        ++measured_now;
      }
    }
  }
  return measured_now;
}

Disambiguation Disambiguator::Run(const LocalizationSummary& fine, size_t fine_pooled) {
  if (fine.usable()) {
    Trial t;
    t.fix = fine;
    t.pool_end = fine_pooled;
    t.counts = InsideGuess(fine.world_T_robot);
    d_.trials.push_back(std::move(t));
  }
  RunTrials();
  std::vector<std::set<int>> probed(d_.trials.size());
  Decide();
  for (int round = 0; round < o_.coarse.probe_rounds && d_.rival >= 0; ++round) {
    if (ProbeRound(&probed) == 0) break;  // nothing left that tells them apart
    Decide();
  }
  return std::move(d_);
}

}  // namespace

const CoarseHypothesis& HypothesisAt(const CoarseResult& coarse, int k) {
  const size_t n = coarse.hypotheses.size();
  return static_cast<size_t>(k) < n ? coarse.hypotheses[static_cast<size_t>(k)]
                                    : coarse.tied.at(static_cast<size_t>(k) - n);
}

Disambiguation Disambiguate(const LocalizerContext& context, const Pose3& guess,
                            const Mat6& guess_covariance, const LocalizationSummary& fine,
                            size_t fine_pooled, const CoarseResult& coarse,
                            std::vector<PooledObservation>* pooled) {
  return Disambiguator(context, guess, guess_covariance, coarse, pooled).Run(fine, fine_pooled);
}

}  // namespace verge::localization::internal
