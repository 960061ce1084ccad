// Disambiguation (internal): the fine stage from each coarse hypothesis and active probing
// until one fix is clearly better than every other.
//  - Trials: the fine stage from each hypothesis (the coarse pose with the coarse
//    uncertainty), the most promising first (fewest pooled measurements it leaves
//    unexplained), while one may still compete with the best fix so far. A fix counts when
//    usable and inside the first guess's 99.9 % ellipsoid. Every measurement of every stage
//    is pooled: each is of a real junction, so the true pose explains (almost) all of them.
//    Once a fix counts, the ties beyond the coarse stage's cap (CoarseResult::tied) are
//    screened with them.
//  - Decision: the winner is the counting fix, not refuted by its probes (below), with the
//    least evidence against it
//    (unexplained pooled measurements plus its discriminating predictions not found; ties:
//    more junctions used). A distinct counting fix is a rival unless it is clearly worse: at
//    least min_explained_margin more evidence against it AND at least min_explained_margin
//    pooled measurements the winner explains and it does not.
//  - Probing (the paper's one junction at a time): while a rival remains, each contender
//    verges on the junctions it predicts where the other contenders put none, most
//    discriminating first. Found, the measurement is pooled; not found, it counts against
//    the contender that predicted it, and a contender whose probes are not found more often
//    than the measurer's miss rate explains (JunctionMeasurer::miss_probability, at
//    CoarseOptions::miss_alpha) is refuted: a probe searches the tight window of that
//    contender's own fix, where the right pose misses only at that rate.
// Options: CoarseOptions (min_explained_margin, probe_rounds, probes_per_round, the inlier
// tolerance) and LocalizerOptions::max_junctions (a trial's attempts: max_junctions + 4).
#pragma once

#include <set>
#include <vector>

#include "stage_context.hpp"

namespace verge::localization::internal {

struct Trial {
  LocalizationSummary fix;
  int hypothesis = -1;  // HypothesisAt's index; -1: the fine stage from the guess
  bool counts = false;  // usable and inside the first guess's ellipsoid
  int missed = 0;       // its discriminating predictions (probes) NOT_FOUND
  int probed = 0;       // its probes that found a junction or reported NOT_FOUND
  // More of its probes NOT_FOUND than the measurer's miss rate explains with probability
  // CoarseOptions::miss_alpha (binomial tail): neither the winner nor a rival.
  bool refuted = false;
  int against = 0;  // unexplained (final pool) + missed
  // pooled[pool_begin, pool_end): the measurements its own fine stage made.
  size_t pool_begin = 0, pool_end = 0;
};

struct Disambiguation {
  std::vector<Trial> trials;
  // explained[i][k]: pooled measurement k is explained under trial i's fix (counting trials).
  std::vector<std::vector<char>> explained;
  int winner = -1;          // index into trials; -1: no counting fix
  int rival = -1;           // the strongest rival; -1: none
  std::vector<int> rivals;  // every distinct counting fix not clearly worse than the winner
  std::vector<JunctionReport> probe_reports;
  double probe_head_time_s = 0.0;

  // Pooled measurements explained by trial a and not by trial b.
  int Support(int a, int b) const;
};

// Coarse hypothesis k: coarse.hypotheses[k], then coarse.tied[k - hypotheses.size()].
const CoarseHypothesis& HypothesisAt(const CoarseResult& coarse, int k);

// The trials from the fine stage from the guess (`fine`, whose measurements are
// pooled[0, fine_pooled)) and the coarse hypotheses, the decision and the probes. Appends
// the trials' and the probes' measurements to `pooled`.
Disambiguation Disambiguate(const LocalizerContext& context, const Pose3& guess,
                            const Mat6& guess_covariance, const LocalizationSummary& fine,
                            size_t fine_pooled, const CoarseResult& coarse,
                            std::vector<PooledObservation>* pooled);

}  // namespace verge::localization::internal
