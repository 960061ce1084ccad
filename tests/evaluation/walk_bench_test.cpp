// The walk Monte Carlo (evaluation/walk_bench.hpp, metrics.hpp): the statistics on hand-made
// fixes, the CSV's rows and columns of a tiny real run, independence of the results from the
// thread count, and shards merged into the unsharded run (bench_shards.hpp).
#include "verge/evaluation/walk_bench.hpp"

#include <algorithm>

#include <cmath>
#include <fstream>
#include <sstream>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/reproducibility.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/bench_shards.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/pose_solver.hpp"

namespace verge::evaluation {
namespace {

using localization::Method;
using localization::MethodName;

Pose3 At(double x, double y, double yaw_deg) {
  return PoseFromXyzRpy(Vec3(x, y, 0), Vec3(0, 0, DegToRad(yaw_deg)));
}

FixRecord Fix(int trial, int stop, const std::string& status, const Pose3& truth,
              const Pose3& estimate, Method method = Method::kVerging) {
  FixRecord f;
  f.trial = trial;
  f.stop = stop;
  f.method = method;
  f.status = ParseFixStatus(status);
  f.truth = truth;
  f.estimate = estimate;
  f.covariance = localization::DiagonalCovariance(0.01, DegToRad(0.1));
  BenchOptions o;
  ScoreFix(o, &f);
  return f;
}

// Splits one CSV line on commas outside double quotes.
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"')
      quoted = !quoted;
    else if (c == ',' && !quoted)
      out.emplace_back();
    else
      out.back() += c;
  }
  return out;
}

TEST(BenchStatistics, FixStatusNamesRoundTripAndAnUnknownOneIsNamed) {
  for (FixStatus st : {FixStatus::kOk, FixStatus::kDegraded, FixStatus::kLost, FixStatus::kRejected,
                       FixStatus::kCalibrationFailed})
    EXPECT_EQ(ParseFixStatus(FixStatusName(st)), st);
  // The localiser's names are the fix names of its statuses.
  EXPECT_STREQ(FixStatusName(FixStatus::kOk),
               localization::LocalizationStatusName(localization::LocalizationStatus::kOk));
  EXPECT_STREQ(FixStatusName(FixStatus::kRejected),
               localization::LocalizationStatusName(localization::LocalizationStatus::kRejected));
  try {
    ParseFixStatus("FINE");
    FAIL() << "no error for an unknown status";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("'FINE'"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("CALIBRATION_FAILED"));
  }
}

TEST(BenchStatistics, PercentileInterpolatesLinearly) {
  const std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_DOUBLE_EQ(Percentile(v, 50), 3.0);
  // Position 0.95 * 4 = 3.8 between 4 and 5.
  EXPECT_DOUBLE_EQ(Percentile(v, 95), 4.8);
  EXPECT_DOUBLE_EQ(Percentile(v, 0), 1.0);
  EXPECT_DOUBLE_EQ(Percentile(v, 100), 5.0);
  EXPECT_DOUBLE_EQ(Percentile({}, 50), 0.0);
  EXPECT_THROW(Percentile(v, 101), Error);
}

TEST(BenchStatistics, FalseAcceptsAreJudgedAgainstChance) {
  // P(X >= 1), X ~ B(40, 0.0027): 1 - 0.9973^40.
  EXPECT_NEAR(MahalanobisTail(1, 40, 0.9973), 1.0 - std::pow(0.9973, 40), 1e-12);
  EXPECT_DOUBLE_EQ(MahalanobisTail(0, 40, 0.9973), 1.0);
  EXPECT_DOUBLE_EQ(MahalanobisTail(41, 40, 0.9973), 0.0);
  // P(X >= 2) = 1 - P(0) - P(1) with P(1) = n q (1 - q)^(n-1).
  const double q = 0.0027;
  EXPECT_NEAR(MahalanobisTail(2, 40, 0.9973),
              1.0 - std::pow(1 - q, 40) - 40 * q * std::pow(1 - q, 39), 1e-12);
  MethodSummary s;
  s.ok = 40;
  s.false_accepts = s.false_accepts_mahalanobis = 1;  // one in ten honest runs of 40 fixes
  EXPECT_FALSE(FalseAcceptsBeyondChance(s, 0.9973));
  s.false_accepts = s.false_accepts_mahalanobis = 4;  // P ~ 2e-4: the covariance is too small
  EXPECT_TRUE(FalseAcceptsBeyondChance(s, 0.9973));
  s.false_accepts = s.false_accepts_gate = 1;
  s.false_accepts_mahalanobis = 0;  // beyond 50 mm / 1 deg: never chance
  EXPECT_TRUE(FalseAcceptsBeyondChance(s, 0.9973));
}

TEST(BenchStatistics, NeesIsTheMahalanobisNormInTheCovarianceLayout) {
  Vec6 e;
  e << 0.02, 0, 0, 0, 0, DegToRad(0.3);
  const Mat6 P = localization::DiagonalCovariance(0.01, DegToRad(0.1));
  // (0.02 / 0.01)^2 + (0.3 / 0.1)^2 = 4 + 9.
  EXPECT_NEAR(Nees(e, P), 13.0, 1e-9);
  // A correlated covariance: P = [[2, 1], [1, 2]] on (x, y) gives P^-1 = [[2, -1], [-1, 2]] / 3.
  Mat6 C = Mat6::Identity();
  C(0, 0) = C(1, 1) = 2;
  C(0, 1) = C(1, 0) = 1;
  Vec6 u = Vec6::Zero();
  u[0] = 1;
  u[1] = 1;
  EXPECT_NEAR(Nees(u, C), 2.0 / 3.0, 1e-12);
}

TEST(BenchStatistics, ScoreFixErrorsAndFalseAccepts) {
  const Pose3 truth = At(1, 2, 30);
  // 3 mm along x and 0.05 deg of yaw: translation error 3 mm, NEES = 0.09 + 0.25.
  const Pose3 est = localization::PoseFromTangent(
      truth, (Vec6() << 0.003, 0, 0, 0, 0, DegToRad(0.05)).finished());
  const FixRecord f = Fix(0, 0, "OK", truth, est);
  EXPECT_NEAR(f.translation_error_m, 0.003, 1e-12);
  EXPECT_NEAR(f.rotation_error_deg, 0.05, 1e-9);
  EXPECT_NEAR(f.nees, 0.09 + 0.25, 1e-6);
  EXPECT_NEAR(f.sigma_translation_m, 0.01 * std::sqrt(3.0), 1e-12);
  EXPECT_FALSE(f.false_accept());
  // 6 cm off with a 1 cm sigma: beyond 3 sigma (NEES 36 > 20.06) and beyond the 5 cm gate.
  const FixRecord bad = Fix(0, 1, "OK", truth, At(1.06, 2, 30));
  EXPECT_TRUE(bad.false_accept_mahalanobis);
  EXPECT_TRUE(bad.false_accept_gate);
  // The same error under status REJECTED is not a false accept.
  EXPECT_FALSE(Fix(0, 1, "REJECTED", truth, At(1.06, 2, 30)).false_accept());
  // 4 cm with 1 cm sigma: Mahalanobis (NEES 16 < 20.06) passes, the gate passes; 5 cm:
  // NEES 25 fails.
  EXPECT_FALSE(Fix(0, 1, "OK", truth, At(1.04, 2, 30)).false_accept());
  EXPECT_TRUE(Fix(0, 1, "OK", truth, At(1.045, 2, 30)).false_accept_mahalanobis);
}

TEST(BenchStatistics, AteRpeAndSummaryOnAHandMadeWalk) {
  // Truth: stops 1 m apart along x. Estimates: +3 mm y, +4 mm y, then 0 (stop 2 LOST), +2 mm.
  std::vector<FixRecord> fixes;
  fixes.push_back(Fix(0, 0, "OK", At(0, 0, 0), At(0, 0.003, 0)));
  fixes.push_back(Fix(0, 1, "OK", At(1, 0, 0), At(1, 0.004, 0)));
  fixes.push_back(Fix(0, 2, "LOST", At(2, 0, 0), At(2.5, 0, 0)));
  fixes.push_back(Fix(0, 3, "OK", At(3, 0, 0), At(3, 0.002, 0)));
  std::vector<const FixRecord*> walk;
  for (const FixRecord& f : fixes) walk.push_back(&f);
  // ATE over OK stops: sqrt((9 + 16 + 4) / 3) mm.
  EXPECT_NEAR(AbsoluteTrajectoryError(walk), 1e-3 * std::sqrt(29.0 / 3.0), 1e-12);
  // RPE: only the pair (0, 1) has consecutive OK stops; its relative error is 1 mm in y.
  const RelativeError rpe = RelativePoseError(walk);
  EXPECT_EQ(rpe.pairs, 1);
  EXPECT_NEAR(rpe.translation_m, 0.001, 1e-12);
  EXPECT_NEAR(rpe.rotation_deg, 0.0, 1e-9);

  // A second method with one false accept.
  fixes.push_back(Fix(0, 0, "OK", At(0, 0, 0), At(0.1, 0, 0), Method::kPhotogrammetry));
  fixes.push_back(Fix(0, 1, "DEGRADED", At(1, 0, 0), At(1, 0, 0), Method::kPhotogrammetry));
  const auto s = Summarize(fixes, {Method::kVerging, Method::kPhotogrammetry});
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].fixes, 4);
  EXPECT_EQ(s[0].ok, 3);
  EXPECT_EQ(s[0].lost, 1);
  EXPECT_DOUBLE_EQ(s[0].success_rate, 0.75);
  EXPECT_NEAR(s[0].translation_p50_m, 0.003, 1e-12);
  // p95 of {2, 3, 4} mm: position 1.9 -> 3.9 mm.
  EXPECT_NEAR(s[0].translation_p95_m, 0.0039, 1e-12);
  EXPECT_NEAR(s[0].translation_max_m, 0.004, 1e-12);
  EXPECT_NEAR(s[0].ate_m, 1e-3 * std::sqrt(29.0 / 3.0), 1e-12);
  EXPECT_EQ(s[0].rpe_pairs, 1);
  // NEES of each OK fix = (e_y / 1 cm)^2 -> mean of 0.09, 0.16, 0.04.
  EXPECT_NEAR(s[0].nees_mean, (0.09 + 0.16 + 0.04) / 3, 1e-6);
  EXPECT_DOUBLE_EQ(s[0].nees_in_bound_fraction, 1.0);
  EXPECT_EQ(s[0].false_accepts, 0);
  EXPECT_EQ(s[1].fixes, 2);
  EXPECT_EQ(s[1].degraded, 1);
  EXPECT_DOUBLE_EQ(s[1].usable_rate, 1.0);
  EXPECT_EQ(s[1].false_accepts, 1);
  EXPECT_EQ(s[1].false_accepts_gate, 1);
}

BenchOptions TinyOptions(int threads) {
  BenchOptions o;
  o.sequence_path = test::DatasetPath("mockup/walk.json");
  o.trials = 2;
  o.max_stops = 2;
  o.threads = threads;
  o.seed = test::TestSeed(5);
  o.engine = "geometric";
  // The head as it is: no calibration, so that the test holds on any LAPACK
  // (RigCalibratedTrialsAreIndependentOfTheThreadCount covers the calibrated path).
  o.head_calibration = "truth";
  // A good first guess (the bundled walk's): the fine stage alone, which keeps the test
  // within its time under the sanitizers (the poor-guess path is the localiser's tests').
  o.guess_translation_m = 0.05;
  o.guess_rotation_rad = DegToRad(1.5);
  return o;
}

TEST(Bench, TinyRunWritesEveryFixAndIsIndependentOfTheThreadCount) {
  const BenchOptions o1 = TinyOptions(1);
  SCOPED_TRACE(test::SeedTrace(o1.seed));
  const BenchResult a = RunBench(o1);
  const BenchResult b = RunBench(TinyOptions(2));
  EXPECT_EQ(a.threads_used, 1);
  EXPECT_EQ(b.threads_used, 2);
  // 2 trials x 2 methods x 2 stops.
  ASSERT_EQ(a.fixes.size(), 8u);
  ASSERT_EQ(b.fixes.size(), a.fixes.size());
  for (size_t i = 0; i < a.fixes.size(); ++i) {
    const FixRecord& x = a.fixes[i];
    const FixRecord& y = b.fixes[i];
    SCOPED_TRACE("fix " + std::to_string(i));
    EXPECT_EQ(x.trial, y.trial);
    EXPECT_EQ(x.method, y.method);
    EXPECT_EQ(x.stop, y.stop);
    EXPECT_EQ(x.status, y.status);
    // Bit-identical: the same seeds, the same arithmetic (only compute time differs).
    // (Ceres' covariance orders parameter blocks by address: the solvers keep them in one
    // buffer so that the heap's history does not reach the last bits.)
    EXPECT_EQ(x.estimate.matrix(), y.estimate.matrix());
    EXPECT_EQ(x.covariance, y.covariance);
    EXPECT_EQ(x.head_time_s, y.head_time_s);
    EXPECT_EQ(x.motion_bound_s, y.motion_bound_s);
    EXPECT_EQ(x.junctions_used, y.junctions_used);
  }
  EXPECT_EQ(a.fixes[0].method, Method::kVerging);
  EXPECT_EQ(a.fixes[2].method, Method::kPhotogrammetry);
  EXPECT_EQ(a.fixes[4].trial, 1);
  // The two trials differ (their own draws).
  EXPECT_NE(a.fixes[0].conditions.left_ypr_deg, a.fixes[4].conditions.left_ypr_deg);
  // Each fix is real and right: from the walk's 5 cm / 1.5 deg guess with the true head every
  // fix is OK and within its own covariance, verging within 2 mm / 0.05 deg and
  // photogrammetry within 5 mm / 0.2 deg. `verge bench --sequence datasets/<walk>
  // --head-calibration truth --guess-error 0.05 --guess-rotation 1.5 --trials 5 --seed 1` (40 fixes
  // a method): verging at most 0.83 / 0.84 mm and 0.018 / 0.019 deg (mockup / tank), photogrammetry
  // at most 2.79 / 2.50 mm and 0.064 / 0.079 deg.
  for (const FixRecord& f : a.fixes) {
    SCOPED_TRACE(std::string(MethodName(f.method)) + " trial " + std::to_string(f.trial) +
                 " stop " + std::to_string(f.stop) + ": " + FixStatusName(f.status) + ", " +
                 f.reason);
    const bool verging = f.method == Method::kVerging;
    EXPECT_TRUE(f.ok());
    EXPECT_FALSE(f.false_accept()) << "NEES " << f.nees;
    EXPECT_LT(f.translation_error_m, verging ? 0.002 : 0.005);
    EXPECT_LT(f.rotation_error_deg, verging ? 0.05 : 0.2);
    EXPECT_GE(f.junctions_used, 8);
    EXPECT_GT(f.junctions_tried, 0);
    EXPECT_GT(f.head_time_s, 0.0);
    // The joints' limits bound the head time from below, with a frame a junction.
    EXPECT_GT(f.motion_bound_s, 0.0);
    EXPECT_LE(f.motion_bound_s, f.head_time_s);
  }

  const std::string dir = test::MakeTempDir("bench");
  const std::string csv = dir + "/fixes.csv";
  WriteFixesCsv(csv, a.fixes);
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  const std::vector<std::string> header = SplitCsv(line);
  ASSERT_EQ(static_cast<int>(header.size()), CsvColumnCount());
  EXPECT_EQ(header[0], "trial");
  int rows = 0;
  int nees_col = -1, status_col = -1, terr_col = -1;
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "nees") nees_col = static_cast<int>(i);
    if (header[i] == "status") status_col = static_cast<int>(i);
    if (header[i] == "translation_error_m") terr_col = static_cast<int>(i);
  }
  ASSERT_GE(nees_col, 0);
  ASSERT_GE(status_col, 0);
  ASSERT_GE(terr_col, 0);
  while (std::getline(in, line)) {
    const std::vector<std::string> cells = SplitCsv(line);
    ASSERT_EQ(cells.size(), header.size()) << line;
    EXPECT_EQ(cells[status_col], FixStatusName(a.fixes[rows].status));
    EXPECT_NEAR(std::stod(cells[terr_col]), a.fixes[rows].translation_error_m,
                1e-8 * (1 + a.fixes[rows].translation_error_m));
    ++rows;
  }
  EXPECT_EQ(rows, 8);
}

// The bench's default belief: every trial's head calibrated by the rig (cameras, section
// II.B, camera mounts), whose error covariance the fixes carry. From a 5 cm / 1.5 deg guess,
// three trials of one verging fix: each is OK, within its own covariance (no false accept)
// and within 2 mm. `verge bench --trials 20 --stops 1 --methods verging --guess-error 0.05
// --guess-rotation 1.5 --seed 6` gives 20/20 OK, p95 0.79 mm, max 0.97 mm, mean NEES 5.98.
// `trials` trials of the first `stops` verging fixes of the mockup walk, each trial's head
// calibrated by the rig (geometric engine).
// The verging fix on the geometric measurer with the true head, on the bundled walk file
// `walk` (under datasets/), seed TestSeed(1), two threads, from a first guess guess_m and
// guess_deg off (BenchOptions::guess_*).
BenchOptions GeometricVergingOptions(const std::string& walk, int trials, double guess_m,
                                     double guess_deg) {
  BenchOptions o;
  o.sequence_path = test::DatasetPath(walk);
  o.trials = trials;
  o.threads = 2;
  o.methods = {Method::kVerging};
  o.seed = test::TestSeed(1);
  o.engine = "geometric";
  o.head_calibration = "truth";
  o.guess_translation_m = guess_m;
  o.guess_rotation_rad = DegToRad(guess_deg);
  return o;
}

BenchOptions RigVergingOptions(int trials, int stops, int threads) {
  BenchOptions o;
  o.sequence_path = test::DatasetPath("mockup/walk.json");
  o.trials = trials;
  o.max_stops = stops;
  o.threads = threads;
  o.methods = {Method::kVerging};
  o.seed = test::TestSeed(5);
  o.engine = "geometric";
  o.head_calibration = "rig";
  return o;
}

TEST(Bench, RigCalibratedFixCarriesTheCalibrationError) {
  BenchOptions o = RigVergingOptions(3, 1, 2);
  SCOPED_TRACE(test::SeedTrace(o.seed));
  o.guess_translation_m = 0.05;
  o.guess_rotation_rad = DegToRad(1.5);
  const BenchResult r = RunBench(o);
  ASSERT_EQ(r.fixes.size(), 3u);
  for (const FixRecord& f : r.fixes) {
    SCOPED_TRACE("trial " + std::to_string(f.trial) + ": " + FixStatusName(f.status) + ", " +
                 f.reason);
    EXPECT_TRUE(f.ok());
    EXPECT_FALSE(f.false_accept()) << "NEES " << f.nees;
    EXPECT_LT(f.translation_error_m, 0.002);
    EXPECT_GE(f.junctions_used, 8);
  }
}

// Acquisition from a wide prior: a first guess 2 m and up to 89 deg off, with that
// uncertainty, from which the guess itself often predicts no junction at all (inside a
// wall, outside the structure, facing away). The coarse stage then scans where the prior's
// poses put junctions. Runs `trials` such starts in `env` and expects at least `min_ok` OK,
// none wrong (beyond 5 cm / 1 deg; an OK fix within 5 mm), every other start with a reason.
// The NEES gate (chi2_6(0.9973)) also flags 0.27 % of honest fixes: at most one such flag.
void ExpectWideStartsFoundOrRefused(const std::string& env, int trials, bool check_lines,
                                    int min_ok) {
  SCOPED_TRACE(env);
  BenchOptions o = GeometricVergingOptions(env + "/walk.json", trials, 2.0, 89.0);
  o.max_stops = 1;
  o.check_lines = check_lines;
  SCOPED_TRACE(test::SeedTrace(o.seed));
  const BenchResult r = RunBench(o);
  ASSERT_EQ(r.fixes.size(), static_cast<size_t>(o.trials));
  int ok = 0, mahalanobis_flags = 0;
  for (const FixRecord& f : r.fixes) {
    SCOPED_TRACE("trial " + std::to_string(f.trial) + ": " + FixStatusName(f.status) + ", " +
                 f.reason);
    EXPECT_FALSE(f.false_accept_gate) << "error " << f.translation_error_m << " m";
    mahalanobis_flags += f.false_accept_mahalanobis ? 1 : 0;
    if (f.ok()) {
      ++ok;
      EXPECT_LT(f.translation_error_m, 0.005);
    } else {
      EXPECT_FALSE(f.reason.empty());
    }
  }
  EXPECT_LE(mahalanobis_flags, 1);
  EXPECT_GE(ok, min_ok);
}

// Most such starts are found (200 starts at seed 1, docs/localization.md "From a wide
// prior": tank 193 OK, mockup 190). Asserted: at least 17 of 20 (tank; P < 5e-3 at 0.965)
// and 4 of 6 (mockup; P < 3e-3 at 0.95).
TEST(Bench, AGuessTwoMetresOffIsFoundOrRefusedNeverWrong) {
  ExpectWideStartsFoundOrRefused("tank", 20, false, 17);
  ExpectWideStartsFoundOrRefused("mockup", 6, false, 4);
}

// The same with the coarse stage's line test (CoarseOptions::check_lines): the lines refute
// most of the associations a repetitive structure offers by position. 200 starts at seed 1:
// tank 199 OK, mockup 197; asserted: at least 17 of 20 in each (P < 1e-3 at 0.985).
TEST(Bench, AGuessTwoMetresOffWithLinesIsFoundInBothEnvironmentsNeverWrong) {
  ExpectWideStartsFoundOrRefused("tank", 20, true, 17);
  ExpectWideStartsFoundOrRefused("mockup", 20, true, 17);
}

// The structure as built: every part of the CAD shifted and turned about its centroid by
// 3 mm / 0.2 deg (1 sigma per axis), a new world per trial. Told the tolerance, the
// localiser estimates one offset per part measured and stays honest (mean NEES inside the
// 95 % band of 20 fixes, every fix OK, its error within the 3-sigma gate); taken as exact,
// the junctions fail their gates and nothing is accepted wrongly. The pose error itself
// is as large as the parts' offsets it cannot tell from the pose (the room's shell is one
// part): the test asserts what the covariance claims, not a millimetre.
TEST(Bench, AsBuiltPartsAreCarriedByTheModelTolerance) {
  for (const char* env : {"mockup", "tank"}) {
    SCOPED_TRACE(env);
    BenchOptions o = GeometricVergingOptions(std::string(env) + "/walk.json", 20, 0.05, 1.5);
    o.max_stops = 1;
    SCOPED_TRACE(test::SeedTrace(o.seed));
    simulation::AsBuiltSpec as_built;
    as_built.part_shift_sigma_m = 0.003;
    as_built.part_rotation_sigma_rad = DegToRad(0.2);
    o.as_built = as_built;
    localization::ModelTolerance tolerance;
    tolerance.part_shift_sigma_m = 0.003;
    tolerance.part_rotation_sigma_rad = DegToRad(0.2);
    o.model_tolerance = tolerance;
    const BenchResult carried = RunBench(o);
    ASSERT_EQ(carried.fixes.size(), 20u);
    int ok = 0, flags = 0;
    double nees = 0.0;
    for (const FixRecord& f : carried.fixes) {
      SCOPED_TRACE("trial " + std::to_string(f.trial) + ": " + f.reason);
      EXPECT_FALSE(f.false_accept_gate) << "error " << f.translation_error_m << " m";
      flags += f.false_accept_mahalanobis ? 1 : 0;
      if (!f.ok()) continue;
      ++ok;
      nees += f.nees;
    }
    EXPECT_GE(ok, 19);
    EXPECT_LE(flags, 1);  // 0.27 % of honest fixes pass the 3-sigma gate
    ASSERT_GT(ok, 0);
    EXPECT_GT(nees / ok, ChiSquareQuantile(0.025, 6 * ok) / ok);
    EXPECT_LT(nees / ok, ChiSquareQuantile(0.975, 6 * ok) / ok);

    o.model_tolerance = localization::ModelTolerance{};  // the CAD taken as exact
    o.trials = 8;
    const BenchResult exact = RunBench(o);
    for (const FixRecord& f : exact.fixes) {
      SCOPED_TRACE("trial " + std::to_string(f.trial) + ": " + f.reason);
      EXPECT_FALSE(f.false_accept_gate || f.false_accept_mahalanobis);
    }
  }
}

// The survey of every trial's walk against its world (the bundled survey scenes: parts
// drawn within 1 mm / 0.05 deg, one 2 cm off, three 5-6 mm off, one missing; the localiser
// told the tolerance): the missing part is unseen in every trial, the 2 cm part flagged in
// most trials that measured it in a usable fix, parts within tolerance flagged at 5 % or
// less (the flag's own rate is 1 %), and the records survive a shard round trip.
TEST(Bench, SurveysEachTrialAgainstItsWorld) {
  struct Case {
    const char* env;
    int displaced_part;
  };
  for (const Case c : {Case{"mockup", 7}, Case{"tank", 35}}) {
    SCOPED_TRACE(c.env);
    const BenchOptions o =
        GeometricVergingOptions(std::string(c.env) + "/survey.json", 6, 0.05, 1.5);
    SCOPED_TRACE(test::SeedTrace(o.seed));
    const BenchResult r = RunBench(o);
    ASSERT_FALSE(r.survey.empty());
    ASSERT_EQ(r.survey_scores.size(), 1u);
    const SurveyScore& s = r.survey_scores[0];
    EXPECT_EQ(s.missing, o.trials);
    EXPECT_EQ(s.missing_unseen, o.trials);
    ASSERT_GT(s.within, 50);
    EXPECT_LE(s.false_alarm_rate(), 0.05);
    int measured = 0, flagged = 0;
    for (const SurveyRecord& rec : r.survey) {
      if (rec.part != c.displaced_part || !rec.measured) continue;
      ++measured;
      flagged += rec.flagged ? 1 : 0;
      EXPECT_NEAR(rec.truth_shift_m, 0.02, 1e-9);
    }
    // In the tank the 2 cm stiffener and the missing one share the view of three stops,
    // whose fixes are often REJECTED for their outliers (those junctions are then not
    // surveyed): over 100 trials 73 measured the stiffener in a usable fix and 71 of those
    // flagged it; the mockup's frame, 99 and 99 (docs/localization.md).
    EXPECT_GE(measured, o.trials / 2);
    EXPECT_GE(flagged, measured - 1);
    const BenchResult back = ShardFromJson(ShardToJson(r), "round trip");
    ASSERT_EQ(back.survey.size(), r.survey.size());
    ASSERT_EQ(back.survey_scores.size(), 1u);
    EXPECT_EQ(back.survey_scores[0].detected, s.detected);
    EXPECT_EQ(back.survey_scores[0].false_alarms, s.false_alarms);
  }
}

// Every trial's head calibrated by the rig (cv::calibrateCamera, cv::stereoCalibrate,
// section II.B, the mounts; photogrammetry triangulates with cv::triangulatePoints): the
// fixes are bit-identical on one thread and on two. ATLAS's LAPACK breaks this (its last
// bits follow what the thread ran before, verge/common/reproducibility.hpp); the test is
// skipped there, naming it.
TEST(Bench, RigCalibratedTrialsAreIndependentOfTheThreadCount) {
  const std::string warning = ReproducibilityWarning();
  if (!warning.empty()) GTEST_SKIP() << warning;
  BenchOptions o = RigVergingOptions(2, 1, 1);
  SCOPED_TRACE(test::SeedTrace(o.seed));
  o.methods = {Method::kVerging, Method::kPhotogrammetry};
  o.guess_translation_m = 0.3;
  o.guess_rotation_rad = DegToRad(0.45);
  o.max_misalignment_rad = DegToRad(0.9);
  const BenchResult a = RunBench(o);
  o.threads = 2;
  const BenchResult b = RunBench(o);
  EXPECT_EQ(b.threads_used, 2);
  ASSERT_EQ(a.fixes.size(), 4u);
  ASSERT_EQ(b.fixes.size(), a.fixes.size());
  for (size_t i = 0; i < a.fixes.size(); ++i) {
    const FixRecord& x = a.fixes[i];
    const FixRecord& y = b.fixes[i];
    SCOPED_TRACE("fix " + std::to_string(i) + ": " + FixStatusName(x.status) + ", " + x.reason);
    EXPECT_TRUE(x.ok());
    EXPECT_EQ(x.status, y.status);
    EXPECT_EQ(x.conditions.left_ypr_deg, y.conditions.left_ypr_deg);
    EXPECT_EQ(x.estimate.matrix(), y.estimate.matrix());
    EXPECT_EQ(x.covariance, y.covariance);
    EXPECT_EQ(x.junctions_used, y.junctions_used);
    EXPECT_EQ(x.head_time_s, y.head_time_s);
  }
}

// A trial whose head calibration fails is a failed trial, never a walk on a fallback head:
// with the three-crosses plate put 1.5 m to the side of the head (out of both cameras'
// view at 0.7 m) section II.B cannot find its crosses, and every fix of the trial is
// CALIBRATION_FAILED with the calibration's reason, none OK, none a false accept.
TEST(Bench, AFailedCalibrationIsAFailedTrialNotAFallback) {
  BenchOptions o = RigVergingOptions(1, 2, 1);
  SCOPED_TRACE(test::SeedTrace(o.seed));
  o.rig.plate_offset_m = 1.5;
  const BenchResult r = RunBench(o);
  ASSERT_EQ(r.fixes.size(), 2u);
  for (const FixRecord& f : r.fixes) {
    EXPECT_EQ(f.status, FixStatus::kCalibrationFailed);
    EXPECT_THAT(f.reason, ::testing::HasSubstr("head calibration FAILED"));
    EXPECT_THAT(f.reason, ::testing::HasSubstr("cross")) << f.reason;
    EXPECT_EQ(f.head_time_s, 0.0);
    EXPECT_FALSE(f.false_accept());
  }
  ASSERT_EQ(r.summaries.size(), 1u);
  EXPECT_EQ(r.summaries[0].calibration_failed, 2);
  EXPECT_EQ(r.summaries[0].ok, 0);
  EXPECT_DOUBLE_EQ(r.summaries[0].success_rate, 0.0);
}

TEST(BenchShards, SlicesAreDisjointAndCoverEveryTrial) {
  for (int trials : {1, 5, 7, 20}) {
    for (int n = 1; n <= trials; ++n) {
      int next = 0;
      for (int k = 0; k < n; ++k) {
        const TrialRange r = ShardTrials(trials, k, n);
        EXPECT_EQ(r.first, next) << trials << " trials, shard " << k << "/" << n;
        EXPECT_GT(r.last, r.first) << "an empty shard";
        next = r.last;
      }
      EXPECT_EQ(next, trials);
    }
  }
  EXPECT_THROW(ShardTrials(4, 4, 4), Error);
  EXPECT_THROW(ShardTrials(4, 0, 5), Error);  // more shards than trials
  EXPECT_THROW(ShardTrials(4, -1, 2), Error);
  EXPECT_EQ(ShardFileName(2, 8), "shard-3-of-8.json");
}

// Two shards of a 2-trial run, written to disk, read back and merged, give the fixes and
// summaries of the unsharded run bit for bit (every trial keeps its seed; the records
// round-trip exactly). Only the wall-clock fields (compute time) differ between two runs.
TEST(BenchShards, MergedShardsEqualTheUnshardedRun) {
  const BenchOptions o = TinyOptions(2);
  SCOPED_TRACE(test::SeedTrace(o.seed));
  const BenchResult whole = RunBench(o);
  const std::string dir = test::MakeTempDir("bench_shards");
  std::vector<std::string> files;
  for (int k = 1; k >= 0; --k) {  // any order
    BenchOptions so = o;
    so.shard_index = k;
    so.shard_count = 2;
    so.threads = 1;
    const BenchResult shard = RunBench(so);
    ASSERT_EQ(shard.fixes.size(), 4u);  // 1 trial x 2 methods x 2 stops
    for (const FixRecord& f : shard.fixes) EXPECT_EQ(f.trial, k);
    files.push_back(dir + "/" + ShardFileName(k, 2));
    WriteShard(files.back(), shard);
  }
  EXPECT_EQ(FindShardFiles({dir}).size(), 2u);
  std::vector<BenchResult> shards;
  for (const std::string& f : files) shards.push_back(ReadShard(f));
  const BenchResult merged = MergeShards(shards, files);
  EXPECT_EQ(merged.options.shard_count, 1);
  ASSERT_EQ(merged.fixes.size(), whole.fixes.size());
  for (size_t i = 0; i < whole.fixes.size(); ++i) {
    const FixRecord& x = whole.fixes[i];
    const FixRecord& y = merged.fixes[i];
    SCOPED_TRACE("fix " + std::to_string(i));
    EXPECT_EQ(x.trial, y.trial);
    EXPECT_EQ(x.method, y.method);
    EXPECT_EQ(x.stop, y.stop);
    EXPECT_EQ(x.status, y.status);
    EXPECT_EQ(x.reason, y.reason);
    EXPECT_EQ(x.estimate.matrix(), y.estimate.matrix());
    EXPECT_EQ(x.truth.matrix(), y.truth.matrix());
    EXPECT_EQ(x.covariance, y.covariance);
    EXPECT_EQ(x.nees, y.nees);
    EXPECT_EQ(x.head_time_s, y.head_time_s);
    EXPECT_EQ(x.conditions.guess_error, y.conditions.guess_error);
    EXPECT_EQ(x.false_accept(), y.false_accept());
  }
  ASSERT_EQ(merged.summaries.size(), whole.summaries.size());
  for (size_t m = 0; m < whole.summaries.size(); ++m) {
    const MethodSummary& a = whole.summaries[m];
    const MethodSummary& b = merged.summaries[m];
    SCOPED_TRACE(MethodName(a.method));
    EXPECT_EQ(a.fixes, b.fixes);
    EXPECT_EQ(a.ok, b.ok);
    EXPECT_EQ(a.translation_p50_m, b.translation_p50_m);
    EXPECT_EQ(a.translation_p95_m, b.translation_p95_m);
    EXPECT_EQ(a.rotation_p95_deg, b.rotation_p95_deg);
    EXPECT_EQ(a.ate_m, b.ate_m);
    EXPECT_EQ(a.rpe_translation_m, b.rpe_translation_m);
    EXPECT_EQ(a.rpe_pairs, b.rpe_pairs);
    EXPECT_EQ(a.nees_mean, b.nees_mean);
    EXPECT_EQ(a.nees_mean_lo, b.nees_mean_lo);
    EXPECT_EQ(a.head_time_mean_s, b.head_time_mean_s);
    EXPECT_EQ(a.false_accepts, b.false_accepts);
  }
  EXPECT_GT(whole.summaries[0].ok, 0);

  // A missing shard and a duplicated shard are named (shards[0] is shard 2 of 2).
  try {
    MergeShards({shards[0]}, {files[0]});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("shard 1 of 2 is missing"), std::string::npos) << e.what();
  }
  try {
    MergeShards({shards[0], shards[0], shards[1]}, {files[0], "copy.json", files[1]});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("copy.json"), std::string::npos) << e.what();
  }
  // Shards of different runs (another seed, another plan) are refused, naming the option.
  BenchResult other = shards[1];
  other.options.seed += 1;
  EXPECT_THROW(MergeShards({shards[0], other}, files), Error);
  other = shards[1];
  other.options.plan = localization::VisitPlan::kPerSecond;
  EXPECT_THAT(
      [&] {
        MergeShards({shards[0], other}, files);
      },
      ::testing::ThrowsMessage<Error>(::testing::HasSubstr("option 'plan'")));
  other = shards[1];
  other.options.check_lines = true;
  EXPECT_THAT(
      [&] {
        MergeShards({shards[0], other}, files);
      },
      ::testing::ThrowsMessage<Error>(::testing::HasSubstr("option 'check_lines'")));
  other = shards[1];
  other.options.model_tolerance = localization::ModelTolerance{0.003, DegToRad(0.2)};
  EXPECT_THAT(
      [&] {
        MergeShards({shards[0], other}, files);
      },
      ::testing::ThrowsMessage<Error>(::testing::HasSubstr("option 'model_tolerance'")));
  other = shards[1];
  other.options.as_built = simulation::AsBuiltSpec{};
  EXPECT_THAT(
      [&] {
        MergeShards({shards[0], other}, files);
      },
      ::testing::ThrowsMessage<Error>(::testing::HasSubstr("option 'as_built'")));
  // The plan, the recovery sigmas, the line test, the as-built world and the model tolerance
  // go through the shard file.
  other.options.check_lines = true;
  other.options.model_tolerance = localization::ModelTolerance{0.003, DegToRad(0.2)};
  simulation::AsBuiltSpec as_built;
  as_built.part_shift_sigma_m = 0.002;
  as_built.part_rotation_sigma_rad = DegToRad(0.1);
  as_built.seed = 77;
  as_built.parts.push_back({3, Vec3(0.01, -0.02, 0.0), Vec3(0.0, 0.0, DegToRad(0.5)), false});
  as_built.parts.push_back({5, Vec3::Zero(), Vec3::Zero(), true});
  as_built.extra.push_back({Vec3(0.1, 0.2, 0.0), Vec3(0.3, 0.4, 0.5)});
  other.options.as_built = as_built;
  other.options.plan = localization::VisitPlan::kPerSecond;
  other.options.lost_sigma_translation_m = 2.0;
  other.options.lost_sigma_rotation_rad = DegToRad(45.0);
  other.options.lost_sigma_tilt_rad = DegToRad(3.0);
  const std::string planned = dir + "/planned.json";
  WriteShard(planned, other);
  const BenchOptions read = ReadShard(planned).options;
  EXPECT_EQ(read.plan, localization::VisitPlan::kPerSecond);
  EXPECT_TRUE(read.check_lines);
  EXPECT_EQ(read.lost_sigma_translation_m, 2.0);
  EXPECT_NEAR(read.lost_sigma_rotation_rad, DegToRad(45.0), 1e-15);
  EXPECT_NEAR(read.lost_sigma_tilt_rad, DegToRad(3.0), 1e-15);
  ASSERT_TRUE(read.model_tolerance.has_value());
  EXPECT_EQ(read.model_tolerance->part_shift_sigma_m, 0.003);
  EXPECT_EQ(read.model_tolerance->part_rotation_sigma_rad, DegToRad(0.2));
  ASSERT_TRUE(read.as_built.has_value());
  EXPECT_EQ(read.as_built->part_shift_sigma_m, 0.002);
  EXPECT_EQ(read.as_built->part_rotation_sigma_rad, DegToRad(0.1));
  EXPECT_EQ(read.as_built->seed, 77u);
  ASSERT_EQ(read.as_built->parts.size(), 2u);
  EXPECT_EQ(read.as_built->parts[0].part, 3);
  EXPECT_EQ(read.as_built->parts[0].shift_m, Vec3(0.01, -0.02, 0.0));
  EXPECT_EQ(read.as_built->parts[0].rotation_rad, Vec3(0.0, 0.0, DegToRad(0.5)));
  EXPECT_TRUE(read.as_built->parts[1].missing);
  ASSERT_EQ(read.as_built->extra.size(), 1u);
  EXPECT_EQ(read.as_built->extra[0].max_m, Vec3(0.3, 0.4, 0.5));
  EXPECT_FALSE(ReadShard(files[0]).options.as_built.has_value());  // unset: the scene's
  // A bad as-built sigma in a shard file is named with the file and the field.
  Json edited;
  {
    std::ifstream in(planned);
    in >> edited;
  }
  edited["options"]["as_built"]["part_shift_sigma_m"] = -1.0;
  const std::string bad_shard = dir + "/bad_as_built.json";
  {
    std::ofstream out(bad_shard);
    out << edited.dump();
  }
  EXPECT_THAT([&] { ReadShard(bad_shard); },
              ::testing::ThrowsMessage<Error>(::testing::AllOf(
                  ::testing::HasSubstr(bad_shard), ::testing::HasSubstr("'as_built'"),
                  ::testing::HasSubstr("part_shift_sigma_m"))));
  BenchOptions bad = o;
  bad.lost_sigma_translation_m = -1.0;
  EXPECT_THAT([&] { bad.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("--recover")));
}

TEST(BenchShards, SurveyRecordsRoundTripAndBadOnesAreNamed) {
  SurveyRecord r;
  r.trial = 4;
  r.part = 12;
  r.measured = true;
  r.flagged = true;
  r.shift_m = 0.02;
  r.truth_shift_m = 0.019;
  const SurveyRecord back = SurveyRecordFrom(SurveyRecordJson(r), "shard.json: survey[0]");
  EXPECT_EQ(back.trial, 4);
  EXPECT_EQ(back.part, 12);
  EXPECT_TRUE(back.flagged);
  EXPECT_DOUBLE_EQ(back.truth_shift_m, 0.019);
  Json j = SurveyRecordJson(r);
  j.erase("flagged");
  EXPECT_THAT([&] { SurveyRecordFrom(j, "shard.json: survey[0]"); },
              testing::ThrowsMessage<Error>(
                  testing::HasSubstr("shard.json: survey[0]: missing 'flagged'")));
  j = SurveyRecordJson(r);
  j["method"] = "telepathy";
  EXPECT_THAT([&] { SurveyRecordFrom(j, "shard.json: survey[0]"); },
              testing::ThrowsMessage<Error>(testing::HasSubstr("'method'")));
}

TEST(BenchShards, ABadShardFileIsNamed) {
  const std::string dir = test::MakeTempDir("bench_bad_shard");
  const std::string path = dir + "/shard-1-of-2.json";
  {
    std::ofstream out(path);
    out << "{\"format\": \"something else\"}";
  }
  try {
    ReadShard(path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(FindShardFiles({dir + "/nonexistent"}), Error);
}

TEST(Bench, BadOptionsNameTheOption) {
  // A method is named where it is read (the command line, a shard file): the bad name and
  // the allowed ones.
  try {
    localization::ParseMethod("sonar");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sonar"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("verging, photogrammetry"), std::string::npos);
  }
  BenchOptions o = TinyOptions(1);
  o.methods.clear();
  EXPECT_THROW(o.Validate(), Error);
  o = TinyOptions(1);
  o.trials = 0;
  EXPECT_THROW(o.Validate(), Error);
  o = TinyOptions(1);
  o.refine_calibration = true;
  o.head_calibration = "truth";
  try {
    o.Validate();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--refine-calibration needs --head-calibration rig"),
              std::string::npos)
        << e.what();
  }
  o = TinyOptions(1);
  o.sequence_path = "/nonexistent/walk.json";
  EXPECT_THROW(RunBench(o), Error);
}

}  // namespace
}  // namespace verge::evaluation
