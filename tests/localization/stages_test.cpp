// The localiser's stages one by one (localization/src): the search window of prediction,
// the fine stage on the synthetic room, the coarse stage and the disambiguation on the
// periodic corridor, and the verdict on crafted cases.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>

#include "coarse_stage.hpp"
#include "disambiguation.hpp"
#include "fine_stage.hpp"
#include "stage_context.hpp"
#include "support/test_support.hpp"
#include "synthetic_room.hpp"
#include "verdict.hpp"
#include "verge/common/units.hpp"
#include "verge/simulation/geometric_measurer.hpp"

namespace verge::localization::internal {
namespace {

using simulation::GeometricMeasurer;

LocalizerContext MakeContext(std::shared_ptr<const JunctionMap> map, const Pose3& truth,
                             std::uint64_t seed, LocalizerOptions options = {}) {
  LocalizerContext c;
  c.map = std::move(map);
  c.calibration = test::NominalHead();
  c.measured_with = c.calibration;
  c.spec = measurement::HeadSpec::EuroHead();
  c.options = std::move(options);
  simulation::GeometricMeasurerOptions mo;
  mo.seed = seed;
  auto measurer =
      std::make_shared<GeometricMeasurer>(c.map, c.calibration, c.calibration, c.spec, mo);
  measurer->SetRobotPose(truth);
  c.measurer = measurer;
  return c;
}

std::pair<double, double> Sigmas(const Mat6& P) {
  return {std::sqrt(P.topLeftCorner<3, 3>().eigenvalues().real().maxCoeff()),
          std::sqrt(P.bottomRightCorner<3, 3>().eigenvalues().real().maxCoeff())};
}

const Pose3 kCorridorTruth = test::RobotPose(0.0, 0.0, 0.0);
// 0.3 m along the 0.5 m period (the nearest junction to each prediction is the wrong one).
const Pose3 kCorridorGuess =
    PoseFromTangent(kCorridorTruth, (Vec6() << 0.05, 0.3, 0.0, 0.0, 0.0, DegToRad(8.0)).finished());
const Mat6 kPoorCovariance = DiagonalCovariance(0.3, DegToRad(10.0));

// Prediction: the search window is 3 sigma of the predicted pixel, clamped to the
// localiser's [min, max] window.
TEST(PredictionStage, SearchWindowIsThreeSigmaClamped) {
  const Pose3 truth = test::RobotPose(0.0, 0.0, 0.0);
  const LocalizerContext c = MakeContext(test::MakeRoom(), truth, 1);
  const std::vector<Candidate> cs =
      PredictCandidates(*c.map, c.calibration, c.spec, truth, c.options.selection, {});
  ASSERT_FALSE(cs.empty());
  const Mat6 tight = DiagonalCovariance(1e-5, 1e-6);
  const Mat6 loose = DiagonalCovariance(0.3, DegToRad(10.0));
  EXPECT_LT(c.PredictedRadiusPx(cs[0], truth, tight), 1.0);
  EXPECT_GT(c.PredictedRadiusPx(cs[0], truth, loose), 48.0);
  EXPECT_EQ(c.SearchHalfSizePx(cs[0], truth, tight), c.options.search_window.min_half_size_px);
  EXPECT_EQ(c.SearchHalfSizePx(cs[0], truth, loose), c.options.search_window.max_half_size_px);
  // Doubling every sigma doubles the radius (it is linear in the pose sigma).
  const Mat6 mid = DiagonalCovariance(1e-3, 1e-4);
  EXPECT_NEAR(c.PredictedRadiusPx(cs[0], truth, 4.0 * mid),
              2.0 * c.PredictedRadiusPx(cs[0], truth, mid), 1e-9);
}

// The fine stage from a guess 0.2 m / 10 deg off in the room: OK with a dozen junctions, the
// error a few millimetres and within 4.5 sigma of the largest axis.
TEST(FineStage, ConvergesInTheRoom) {
  const std::uint64_t seed = verge::test::TestSeed(41);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 truth = test::RobotPose(0.3, -0.5, 35.0);
  const Pose3 guess =
      PoseFromTangent(truth, (Vec6() << 0.2, -0.2, 0.1, 0.0, 0.0, DegToRad(10.0)).finished());
  const LocalizerContext c = MakeContext(test::MakeRoom(), truth, seed);
  std::vector<PooledObservation> pooled;
  const LocalizationSummary s = RunFineStage(c, guess, kPoorCovariance, {}, 0, &pooled);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  EXPECT_EQ(static_cast<int>(s.junctions_used.size()), c.options.max_junctions);
  // Every successful measurement is pooled (used or outlier).
  EXPECT_GE(pooled.size(), s.junctions_used.size());
  const auto [st, sr] = Sigmas(s.covariance);
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  EXPECT_LT(e.translation_m, 0.005);
  EXPECT_LT(e.translation_m, 4.5 * st);
  EXPECT_LT(e.rotation_rad, 4.5 * sr);
}

// Too few junctions in reach: the fine stage is LOST at the guess, with the count.
TEST(FineStage, TooFewAttemptsIsLost) {
  const Pose3 truth = test::RobotPose(0.0, 0.0, 0.0);
  const LocalizerContext c = MakeContext(test::MakeRoom(), truth, 3);
  const LocalizationSummary s = RunFineStage(c, truth, kPoorCovariance, {}, 0, nullptr, 3);
  EXPECT_EQ(s.status, LocalizationStatus::kLost);
  EXPECT_EQ(s.junctions.size(), 3u);
  EXPECT_TRUE(s.world_T_robot.isApprox(truth));
}

// The coarse stage in the periodic corridor from a guess 0.3 m along it: needed (the
// windows are too small for the guess), and AlignPoints finds the true pose and its
// periodic copies one pitch either way among its hypotheses.
TEST(CoarseStage, PeriodicCorridorGivesSeveralHypotheses) {
  const std::uint64_t seed = verge::test::TestSeed(42);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const LocalizerContext c = MakeContext(test::Corridor(true), kCorridorTruth, seed);
  std::vector<PooledObservation> pooled;
  const LocalizationSummary fine = RunFineStage(c, kCorridorGuess, kPoorCovariance, {}, 0, &pooled);
  std::vector<Candidate> candidates;
  ASSERT_TRUE(CoarseStageNeeded(c, kCorridorGuess, kPoorCovariance, fine, &candidates));
  const size_t before = pooled.size();
  const CoarseStageResult r =
      RunCoarseStage(c, kCorridorGuess, kPoorCovariance, candidates, &pooled);
  EXPECT_EQ(pooled.size() - before, static_cast<size_t>(c.options.coarse.junctions));
  // It stops at CoarseOptions::junctions points, having tried at most twice as many.
  EXPECT_GE(r.reports.size(), static_cast<size_t>(c.options.coarse.junctions));
  EXPECT_LE(r.reports.size(), static_cast<size_t>(2 * c.options.coarse.junctions));
  ASSERT_GE(r.coarse.hypotheses.size(), 2u) << r.coarse.message;
  EXPECT_LE(static_cast<int>(r.coarse.hypotheses.size()), c.options.coarse.max_hypotheses);
  double nearest = 1e9;
  for (const CoarseHypothesis& h : r.coarse.hypotheses)
    nearest = std::min(nearest, PoseDifference(h.world_T_robot, kCorridorTruth).translation_m);
  EXPECT_LT(nearest, 0.05) << r.coarse.message;
}

// A guess that predicts nothing (1 m outside the room, facing away from it) with an
// uncertainty of 1.5 m / 20 deg that covers the truth (2.2 m and 20 deg away): the coarse
// stage is needed and scans the directions the prior's poses predict junctions in, pointed
// at from those poses. What the head verges on there is a real junction (the truth places
// every point on one), and there are enough of them to align.
TEST(CoarseStage, AGuessThatPredictsNothingScansWhereThePriorPutsJunctions) {
  const std::uint64_t seed = verge::test::TestSeed(44);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 truth = test::RobotPose(0.3, -0.4, 20.0);
  const Pose3 guess = test::RobotPose(2.5, 0.0, 0.0);
  const Mat6 covariance = DiagonalCovariance(1.5, DegToRad(20.0));
  const LocalizerContext c = MakeContext(test::MakeRoom(), truth, seed);
  std::vector<PooledObservation> pooled;
  const LocalizationSummary fine = RunFineStage(c, guess, covariance, {}, 0, &pooled);
  EXPECT_FALSE(fine.usable());
  std::vector<Candidate> candidates;
  ASSERT_TRUE(CoarseStageNeeded(c, guess, covariance, fine, &candidates));
  EXPECT_LT(static_cast<int>(candidates.size()), c.options.coarse.min_inliers);
  const size_t before = pooled.size();
  const CoarseStageResult r = RunCoarseStage(c, guess, covariance, candidates, &pooled);
  std::ostringstream tried;
  for (const JunctionReport& rep : r.reports)
    tried << "\n  " << rep.junction_id << ": " << rep.message;
  ASSERT_GE(pooled.size() - before, static_cast<size_t>(c.options.coarse.min_inliers))
      << r.coarse.message << tried.str();
  // At most twice the scan's points in directions (the guess's windows are none here).
  EXPECT_LE(r.reports.size(), static_cast<size_t>(2 * c.options.coarse.scan_junctions));
  for (size_t k = before; k < pooled.size(); ++k) {
    const Vec3 p = truth * (c.calibration.robot_T_head * pooled[k].p_in_head);
    double nearest = 1e9;
    for (const MapJunction& j : c.map->junctions())
      nearest = std::min(nearest, (j.p_in_world - p).norm());
    EXPECT_LT(nearest, 0.01) << "pooled measurement " << k;
  }
  // The scan is deterministic: the same seed, the same directions and points.
  const LocalizerContext c2 = MakeContext(test::MakeRoom(), truth, seed);
  std::vector<PooledObservation> pooled2;
  RunFineStage(c2, guess, covariance, {}, 0, &pooled2);
  RunCoarseStage(c2, guess, covariance, candidates, &pooled2);
  ASSERT_EQ(pooled2.size(), pooled.size());
  for (size_t k = 0; k < pooled.size(); ++k) EXPECT_EQ(pooled2[k].p_in_head, pooled[k].p_in_head);
}

// Disambiguation in the corridor with its one asymmetric feature: a single winner (no
// rival), within 5 mm of the truth.
TEST(Disambiguation, FeatureDecidesTheCorridor) {
  const std::uint64_t seed = verge::test::TestSeed(43);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const LocalizerContext c = MakeContext(test::Corridor(true), kCorridorTruth, seed);
  std::vector<PooledObservation> pooled;
  const LocalizationSummary fine = RunFineStage(c, kCorridorGuess, kPoorCovariance, {}, 0, &pooled);
  const size_t fine_pooled = pooled.size();
  std::vector<Candidate> candidates;
  ASSERT_TRUE(CoarseStageNeeded(c, kCorridorGuess, kPoorCovariance, fine, &candidates));
  const CoarseStageResult coarse =
      RunCoarseStage(c, kCorridorGuess, kPoorCovariance, candidates, &pooled);
  const Disambiguation d =
      Disambiguate(c, kCorridorGuess, kPoorCovariance, fine, fine_pooled, coarse.coarse, &pooled);
  ASSERT_GE(d.winner, 0);
  EXPECT_EQ(d.rival, -1);
  EXPECT_TRUE(d.rivals.empty());
  const Trial& w = d.trials[d.winner];
  EXPECT_LT(PoseDifference(w.fix.world_T_robot, kCorridorTruth).translation_m, 0.005);
  // The winner explains all but a few of the pooled measurements.
  EXPECT_LE(w.against, c.options.coarse.min_explained_margin);
  const LocalizationSummary v =
      Verdict(c, kCorridorGuess, kPoorCovariance, fine, coarse, d, pooled);
  EXPECT_EQ(v.status, LocalizationStatus::kOk) << v.reason;
  EXPECT_EQ(
      v.junctions.size(),
      fine.junctions.size() + coarse.reports.size() + d.probe_reports.size() + [&] {
        size_t n = 0;
        for (const Trial& t : d.trials)
          if (t.hypothesis >= 0) n += t.fix.junctions.size();
        return n;
      }());
}

// A tie the coarse stage's cap left out (CoarseResult::tied) is screened with the kept
// hypotheses: in the corridor with its feature, a coarse result that kept only the copy one
// pitch along (max_hypotheses 1) and lists the truth as a tie. The copy's fine stage and the
// pool put the truth in competition, its trial is run and it wins; without a counting fix
// the tie is not tried; without the tie listed no trial comes near the truth.
TEST(Disambiguation, ATieBeyondTheCapIsTried) {
  const std::uint64_t seed = verge::test::TestSeed(45);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  LocalizerOptions options;
  options.coarse.max_hypotheses = 1;
  const LocalizerContext c = MakeContext(test::Corridor(true), kCorridorTruth, seed, options);
  std::vector<PooledObservation> pooled;
  const LocalizationSummary fine = RunFineStage(c, kCorridorGuess, kPoorCovariance, {}, 0, &pooled);
  const size_t fine_pooled = pooled.size();
  CoarseResult coarse;
  coarse.ambiguous = true;
  CoarseHypothesis copy;
  copy.world_T_robot = test::RobotPose(0.01, 0.5, 0.3);
  copy.inliers = 8;
  copy.covariance =
      DiagonalCovariance(options.coarse.sigma_translation_m, options.coarse.sigma_rotation_rad);
  CoarseHypothesis tie = copy;
  tie.world_T_robot = test::RobotPose(-0.01, 0.01, -0.3);
  coarse.hypotheses = {copy};
  coarse.tied = {tie};
  std::vector<PooledObservation> pooled_without = pooled;
  const Disambiguation d =
      Disambiguate(c, kCorridorGuess, kPoorCovariance, fine, fine_pooled, coarse, &pooled);
  ASSERT_GE(d.winner, 0);
  const Trial& w = d.trials[d.winner];
  EXPECT_EQ(w.hypothesis, 1);  // HypothesisAt(coarse, 1): the tie
  EXPECT_EQ(d.rival, -1);
  EXPECT_LT(PoseDifference(w.fix.world_T_robot, kCorridorTruth).translation_m, 0.005);

  // Without a counting fix the ties are not tried: a kept hypothesis 5 m above the
  // corridor (nothing to see) and no fix from the guess.
  {
    CoarseResult nothing = coarse;
    nothing.hypotheses[0].world_T_robot =
        PoseFromTangent(kCorridorTruth, (Vec6() << 0.0, 0.0, 5.0, 0.0, 0.0, 0.0).finished());
    std::vector<PooledObservation> pooled_nothing;
    const LocalizerContext c3 = MakeContext(test::Corridor(true), kCorridorTruth, seed, options);
    const Disambiguation d3 = Disambiguate(c3, kCorridorGuess, DiagonalCovariance(6.0, 0.5),
                                           LocalizationSummary{}, 0, nothing, &pooled_nothing);
    EXPECT_EQ(d3.winner, -1);
    ASSERT_EQ(d3.trials.size(), 1u);
    EXPECT_EQ(d3.trials[0].hypothesis, 0);
  }

  coarse.tied.clear();
  const LocalizerContext c2 = MakeContext(test::Corridor(true), kCorridorTruth, seed, options);
  const Disambiguation d2 =
      Disambiguate(c2, kCorridorGuess, kPoorCovariance, fine, fine_pooled, coarse, &pooled_without);
  for (const Trial& t : d2.trials) {
    if (t.hypothesis < 0 || !t.fix.usable()) continue;
    EXPECT_GT(PoseDifference(t.fix.world_T_robot, kCorridorTruth).translation_m, 0.1);
  }
}

// The verdict without coarse hypotheses, on crafted stage results.
TEST(Verdict, DegradedFixWithoutHypothesesIsLostAtTheGuess) {
  const Pose3 guess = test::RobotPose(0.1, 0.2, 30.0);
  LocalizationSummary fine;
  fine.status = LocalizationStatus::kDegraded;
  fine.world_T_robot = PoseFromTangent(guess, (Vec6() << 1.0, 0, 0, 0, 0, 0).finished());
  fine.reason = "rank deficient";
  fine.head_time_s = 2.0;
  CoarseStageResult coarse;
  coarse.coarse.message = "no pose puts 4 points on junctions";
  coarse.head_time_s = 3.0;
  coarse.reports.resize(5);
  const std::optional<LocalizationSummary> v =
      VerdictWithoutHypotheses(guess, kPoorCovariance, fine, coarse);
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->status, LocalizationStatus::kLost);
  EXPECT_TRUE(v->world_T_robot.isApprox(guess));
  EXPECT_TRUE(v->covariance.isApprox(kPoorCovariance));
  EXPECT_EQ(v->junctions.size(), 5u);
  EXPECT_DOUBLE_EQ(v->head_time_s, 5.0);
  EXPECT_NE(v->reason.find("rank deficient"), std::string::npos);

  fine.status = LocalizationStatus::kLost;
  const std::optional<LocalizationSummary> lost =
      VerdictWithoutHypotheses(guess, kPoorCovariance, fine, coarse);
  ASSERT_TRUE(lost.has_value());
  EXPECT_EQ(lost->status, LocalizationStatus::kLost);
  EXPECT_EQ(lost->reason, "rank deficient; no pose puts 4 points on junctions");

  fine.status = LocalizationStatus::kOk;
  EXPECT_FALSE(VerdictWithoutHypotheses(guess, kPoorCovariance, fine, coarse).has_value());
  fine.status = LocalizationStatus::kDegraded;
  coarse.coarse.hypotheses.resize(1);
  EXPECT_FALSE(VerdictWithoutHypotheses(guess, kPoorCovariance, fine, coarse).has_value());
}

// The miss-rate test of the verdict: P(X >= k), X ~ Binomial(n, q), against closed forms.
TEST(Verdict, BinomialTail) {
  EXPECT_DOUBLE_EQ(BinomialTailAtLeast(0, 5, 0.1), 1.0);
  EXPECT_DOUBLE_EQ(BinomialTailAtLeast(6, 5, 0.1), 0.0);
  EXPECT_NEAR(BinomialTailAtLeast(1, 1, 0.1), 0.1, 1e-12);
  EXPECT_NEAR(BinomialTailAtLeast(3, 3, 0.2), 0.008, 1e-12);
  EXPECT_NEAR(BinomialTailAtLeast(1, 4, 0.5), 1.0 - 0.0625, 1e-12);
  EXPECT_NEAR(BinomialTailAtLeast(2, 10, 0.05),
              1.0 - std::pow(0.95, 10) - 10 * 0.05 * std::pow(0.95, 9), 1e-12);
}

// The learned miss rate (VisitPlan::kPerSecond): the Beta posterior mean, aged per fix.
TEST(MissHistory, PosteriorMeanFromThePriorAndWhatWasSeen) {
  MissHistory h;
  EXPECT_DOUBLE_EQ(h.MissProbability(7, 0.4, 2.0), 0.4);  // never visited: the prior
  h.Record(7, true);
  EXPECT_DOUBLE_EQ(h.MissProbability(7, 0.4, 2.0), (0.8 + 1.0) / 3.0);
  h.Record(7, false);
  EXPECT_DOUBLE_EQ(h.MissProbability(7, 0.4, 2.0), (0.8 + 1.0) / 4.0);
  h.Age(0.5);  // a new fix: one visit, half a miss
  EXPECT_DOUBLE_EQ(h.MissProbability(7, 0.4, 2.0), (0.8 + 0.5) / 3.0);
  EXPECT_DOUBLE_EQ(h.MissProbability(8, 0.4, 2.0), 0.4);
}

}  // namespace
}  // namespace verge::localization::internal
