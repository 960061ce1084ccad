// The coarse stage of the localiser (internal), for a guess too poor for the fine windows:
// verge on whatever junction each wide window holds and align the measured points with the
// CAD junctions (AlignPoints, coarse.hpp). Options: CoarseOptions (LocalizerOptions::coarse).
#pragma once

#include <vector>

#include "stage_context.hpp"

namespace verge::localization::internal {

// Whether the coarse stage runs after the fine stage from the guess gave `fine`: when the
// median 3-sigma predicted pixel radius of the candidates from the guess exceeds the largest
// fine window, or when the fine stage gave no usable fix (also when the guess predicts
// fewer than CoarseOptions::min_inliers candidates: the stage then scans, ScanTargets).
// From such a guess a consistent fix may be a periodic copy of the truth (the window held
// the neighbouring junction each time), so a usable fix only competes with the coarse
// hypotheses. `candidates`: the candidates from the guess (no junction excluded), filled
// in any case.
bool CoarseStageNeeded(const LocalizerContext& context, const Pose3& guess,
                       const Mat6& guess_covariance, const LocalizationSummary& fine,
                       std::vector<Candidate>* candidates);

// The head directions worth a look from a guess that predicts too few candidates
// (CoarseOptions::scan_poses): for each chosen direction the candidate that predicts it
// (*aimed) and the pose it is predicted from (*from, the pose the head is pointed from), at
// most `count`, the directions most of the drawn poses predict first. Deterministic.
void ScanTargets(const LocalizerContext& context, const Pose3& guess, const Mat6& guess_covariance,
                 int count, std::vector<Candidate>* aimed, std::vector<Pose3>* from);

struct CoarseStageResult {
  CoarseResult coarse;                  // the hypotheses (AlignPoints)
  std::vector<JunctionReport> reports;  // the coarse stage's own measurements ("coarse_...")
  double head_time_s = 0.0;
  double compute_time_s = 0.0;  // wall clock, excluding the head
};

// The coarse stage from `guess`: the points of the `pooled` measurements (those of the fine
// stage from the guess: real junctions, if not the predicted ones), then the stage's own, in
// windows of SearchWindowOptions::coarse_half_size_px, until it has CoarseOptions::junctions of
// them or has tried twice as many. A point within 2 cm of one already there is the same
// junction again and is not added twice. Appends its successful measurements to `pooled`.
// With fewer than CoarseOptions::min_inliers points after that (or candidates to aim at), it
// scans (ScanTargets) until it has CoarseOptions::scan_junctions more.
CoarseStageResult RunCoarseStage(const LocalizerContext& context, const Pose3& guess,
                                 const Mat6& guess_covariance,
                                 const std::vector<Candidate>& candidates,
                                 std::vector<PooledObservation>* pooled);

}  // namespace verge::localization::internal
