// The Localizer on the synthetic room with the geometric measurer: convergence from a poor
// guess, outlier rejection, LOST/REJECTED far from the basin, DEGRADED geometry.
#include "verge/localization/localizer.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "support/test_support.hpp"
#include "synthetic_room.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/head_measurers.hpp"
#include "verge/simulation/geometric_measurer.hpp"

namespace verge::localization {
using namespace verge::simulation;
namespace {

using test::Corridor;
using test::MakeRoom;
using test::NominalHead;
using test::RobotPose;

struct Rig {
  std::shared_ptr<const JunctionMap> map;
  std::shared_ptr<GeometricMeasurer> measurer;
  std::unique_ptr<Localizer> localizer;
};

Rig MakeRig(const Pose3& truth, std::uint64_t seed, GeometricMeasurerOptions mo = {},
            LocalizerOptions lo = {}, std::shared_ptr<const JunctionMap> map = nullptr) {
  Rig r;
  r.map = map ? map : MakeRoom();
  mo.seed = seed;
  const auto cal = NominalHead();
  r.measurer =
      std::make_shared<GeometricMeasurer>(r.map, cal, cal, measurement::HeadSpec::EuroHead(), mo);
  r.measurer->SetRobotPose(truth);
  r.localizer =
      std::make_unique<Localizer>(r.map, r.measurer, cal, measurement::HeadSpec::EuroHead(), lo);
  return r;
}

// Every junction tried, for failure messages.
std::string Dump(const LocalizationSummary& s) {
  std::ostringstream os;
  os << s.BriefReport() << "\n";
  for (const auto& j : s.junctions)
    os << "  junction " << j.junction_id << " " << j.StatusName() << " d2 " << j.mahalanobis2
       << " at " << j.distance_m << " m " << j.message << "\n";
  return os.str();
}

// Translation and rotation sigma (largest axis) of a tangent covariance.
std::pair<double, double> Sigmas(const Mat6& P) {
  return {std::sqrt(P.topLeftCorner<3, 3>().eigenvalues().real().maxCoeff()),
          std::sqrt(P.bottomRightCorner<3, 3>().eigenvalues().real().maxCoeff())};
}

TEST(Localizer, ConvergesFromAPoorGuess) {
  const std::uint64_t seed = verge::test::TestSeed(21);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 truth = RobotPose(0.3, -0.5, 35.0);
  // 0.3 m and 10 deg off, the required basin of convergence.
  const Pose3 guess =
      PoseFromTangent(truth, (Vec6() << 0.2, -0.2, 0.1, 0.0, 0.0, DegToRad(10.0)).finished());
  Rig rig = MakeRig(truth, seed);
  const LocalizationSummary s = rig.localizer->Localize(guess);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  EXPECT_GE(s.junctions_used.size(), 10u) << Dump(s);
  const auto [st, sr] = Sigmas(s.covariance);
  // A dozen junctions at 1-4 m give a few mm and a few hundredths of a degree.
  EXPECT_LT(st, 0.005);
  EXPECT_LT(sr, DegToRad(0.05));
  // The error within 4.5 sigma of the largest axis (a 6-D Gaussian exceeds that on some
  // axis with probability < 1e-4), and in absolute terms a few millimetres.
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  EXPECT_LT(e.translation_m, 4.5 * st);
  EXPECT_LT(e.rotation_rad, 4.5 * sr);
  EXPECT_GT(s.head_time_s, 0.0);
  // A poor guess's fix is checked against the coarse stage's hypotheses (a consistent fix
  // from such a guess may be a periodic copy): the fine stage's max_attempts plus the
  // coarse stage's 2 x CoarseOptions::junctions; here no hypothesis differs from the fix,
  // so no further fine stage runs.
  EXPECT_LE(s.junctions.size(), 24u + 16u) << Dump(s);
}

TEST(Localizer, RejectsAMisdetectedJunction) {
  const std::uint64_t seed = verge::test::TestSeed(22);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 truth = RobotPose(-0.2, 0.3, -60.0);
  const Pose3 guess = PoseFromTangent(truth, (Vec6() << 0.05, 0.05, 0.0, 0, 0, 0.03).finished());
  // Which junctions does it use? Then mis-detect one of the later ones by 3 cm (a tracker
  // that locks on a neighbouring corner), and one of the first batch.
  const LocalizationSummary clean = MakeRig(truth, seed).localizer->Localize(guess);
  ASSERT_EQ(clean.status, LocalizationStatus::kOk) << clean.BriefReport();
  ASSERT_GE(clean.junctions_used.size(), 10u) << Dump(clean);
  for (int which : {1, 8}) {
    GeometricMeasurerOptions mo;
    const int bad = clean.junctions_used[which];
    mo.mis_detected = {bad};
    const LocalizationSummary s = MakeRig(truth, seed, mo).localizer->Localize(guess);
    ASSERT_EQ(s.status, LocalizationStatus::kOk) << "bad " << bad << "\n" << Dump(s) << Dump(clean);
    EXPECT_THAT(s.junctions_rejected, ::testing::Contains(bad)) << s.BriefReport();
    EXPECT_THAT(s.junctions_used, ::testing::Not(::testing::Contains(bad)));
    const auto [st, sr] = Sigmas(s.covariance);
    const PoseError e = PoseDifference(s.world_T_robot, truth);
    EXPECT_LT(e.translation_m, 4.5 * st);
    EXPECT_LT(e.rotation_rad, 4.5 * sr);
  }
}

// Far outside the basin (1 m and 40 deg with a guess covariance that claims 0.3 m and
// 10 deg): never OK with a wrong pose. Over several seeds it must come out LOST or
// REJECTED, or (if the measurements happen to pull it back) OK only with the true pose.
TEST(Localizer, FarGuessIsLostOrRejectedNeverWrongAndOk) {
  const std::uint64_t seed = verge::test::TestSeed(23);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  Rng rng(seed);
  int failed_honestly = 0;
  for (int t = 0; t < 6; ++t) {
    const Pose3 truth =
        RobotPose(Uniform(rng, -0.4, 0.4), Uniform(rng, -0.6, 0.6), Uniform(rng, -180, 180));
    const double yaw = DegToRad(40.0) * (t % 2 ? 1 : -1);
    const Pose3 guess = PoseFromTangent(truth, (Vec6() << 0.8, -0.6, 0.0, 0, 0, yaw).finished());
    const LocalizationSummary s = MakeRig(truth, DeriveSeed(seed, t)).localizer->Localize(guess);
    if (s.status == LocalizationStatus::kOk || s.status == LocalizationStatus::kDegraded) {
      const auto [st, sr] = Sigmas(s.covariance);
      const PoseError e = PoseDifference(s.world_T_robot, truth);
      EXPECT_LT(e.translation_m, 5 * st) << "usable but wrong: " << Dump(s);
      EXPECT_LT(e.rotation_rad, 5 * sr) << "usable but wrong: " << s.BriefReport();
    } else {
      ++failed_honestly;
    }
  }
  EXPECT_GE(failed_honestly, 3);
}

// Facing the x = +1.5 wall from the middle of the corridor; the guess is 0.3 m along the
// corridor (more than half the pitch: the nearest junction to each prediction is the wrong
// one) and 8 deg off, with the required 0.3 m / 10 deg uncertainty, whose 3-sigma region
// holds the shifts by one pitch either way.
const Pose3 kCorridorTruth = RobotPose(0.0, 0.0, 0.0);
const Pose3 kCorridorGuess =
    PoseFromTangent(kCorridorTruth, (Vec6() << 0.05, 0.3, 0.0, 0.0, 0.0, DegToRad(8.0)).finished());

// Periodic plus one asymmetric feature: the coarse stage is ambiguous, the fine stages
// from its hypotheses tell them apart (only the true pose explains the feature's
// measurements and finds what it predicts), and the fix is the true one.
TEST(LocalizerCoarse, PeriodicCorridorWithAFeaturePicksTheRightHypothesis) {
  const std::uint64_t seed = verge::test::TestSeed(24);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  Rig rig = MakeRig(kCorridorTruth, seed, {}, {}, Corridor(true));
  const LocalizationSummary s = rig.localizer->Localize(kCorridorGuess);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << Dump(s);
  EXPECT_NE(s.reason.find("wins"), std::string::npos) << s.reason;
  const auto [st, sr] = Sigmas(s.covariance);
  const PoseError e = PoseDifference(s.world_T_robot, kCorridorTruth);
  EXPECT_LT(e.translation_m, 4.5 * st) << Dump(s);
  EXPECT_LT(e.rotation_rad, 4.5 * sr) << Dump(s);
  EXPECT_LT(e.translation_m, 0.005);
  EXPECT_GE(s.junctions_used.size(), 10u);
}

// Purely periodic: the shifted poses explain every measurement as well as the true one.
// Never OK (right or wrong): LOST or REJECTED, with a reason.
TEST(LocalizerCoarse, PurelyPeriodicCorridorIsRefused) {
  const std::uint64_t seed = verge::test::TestSeed(25);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  for (int t = 0; t < 3; ++t) {
    Rig rig = MakeRig(kCorridorTruth, DeriveSeed(seed, t), {}, {}, Corridor(false));
    const LocalizationSummary s = rig.localizer->Localize(kCorridorGuess);
    EXPECT_FALSE(s.usable()) << Dump(s);
    EXPECT_FALSE(s.reason.empty());
  }
}

LocalizerOptions CheckingLines() {
  LocalizerOptions lo;
  lo.coarse.check_lines = true;
  return lo;
}

// With the line test (CoarseOptions::check_lines; the geometric measurer reports each
// junction's lines) a periodic corridor is still periodic: every shifted pose aligns the
// lines as well as the points. LOST, the reason naming the rival poses.
TEST(LocalizerCoarse, PurelyPeriodicCorridorIsLostWithItsRivalsListedEvenWithLines) {
  const std::uint64_t seed = verge::test::TestSeed(25);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  int named = 0;
  for (int t = 0; t < 3; ++t) {
    Rig rig = MakeRig(kCorridorTruth, DeriveSeed(seed, t), {}, CheckingLines(), Corridor(false));
    const LocalizationSummary s = rig.localizer->Localize(kCorridorGuess);
    EXPECT_FALSE(s.usable()) << Dump(s);
    if (s.reason.find("ambiguous") != std::string::npos &&
        s.reason.find("is not clearly better than") != std::string::npos)
      ++named;
  }
  EXPECT_GE(named, 1);
}

// From a guess 1 m and 40 deg off in the room, with the line test: a fix is right or
// refused, as without it. The disambiguation weighs the lines as the hypotheses do
// (LocalizerContext::Explained): a wrong fine fix from the guess can put every pooled point
// near a junction with none of their lines along its branches, and must then count them
// against it (VERGE_TEST_SEED=4, trial 5: such a fix 0.9 m / 37 deg off).
TEST(Localizer, FarGuessWithLinesIsLostOrRejectedNeverWrongAndOk) {
  const std::uint64_t seed = verge::test::TestSeed(26);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  Rng rng(seed);
  for (int t = 0; t < 6; ++t) {
    const Pose3 truth =
        RobotPose(Uniform(rng, -0.4, 0.4), Uniform(rng, -0.6, 0.6), Uniform(rng, -180, 180));
    const double yaw = DegToRad(40.0) * (t % 2 ? 1 : -1);
    const Pose3 guess = PoseFromTangent(truth, (Vec6() << 0.8, -0.6, 0.0, 0, 0, yaw).finished());
    const LocalizationSummary s =
        MakeRig(truth, DeriveSeed(seed, t), {}, CheckingLines()).localizer->Localize(guess);
    if (s.usable()) {
      const auto [st, sr] = Sigmas(s.covariance);
      const PoseError e = PoseDifference(s.world_T_robot, truth);
      EXPECT_LT(e.translation_m, 5 * st) << "usable but wrong: " << Dump(s);
      EXPECT_LT(e.rotation_rad, 5 * sr) << "usable but wrong: " << s.BriefReport();
    } else {
      EXPECT_FALSE(s.reason.empty());
    }
  }
}

// The calibration error of a head calibrated as the mount step leaves it (per camera: zero,
// mount pitch, roll, offset x y z, cx, cy, focal scale, k1, k2, p1, p2; units of
// CalibrationErrorNames), the two zeros correlated.
Eigen::MatrixXd CalibrationErrorCovariance() {
  const int n = measurement::kCalibrationErrorSize;
  const int per = measurement::kCalibrationErrorPerCamera;
  Eigen::VectorXd sigma(per);
  sigma << 4e-4, 5e-4, 5e-4, 3e-4, 3e-4, 3e-4, 0.5, 0.5, 1e-3, 2e-3, 2e-3, 2e-4, 2e-4;
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(n, n);
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < per; ++i) L(c * per + i, c * per + i) = sigma[i];
  L(per, 0) = 0.8 * sigma[0];
  L(per, per) = 0.6 * sigma[0];
  return L * L.transpose();
}

// LocalizerOptions::refine_calibration: the believed head differs from the true one by a
// draw from its error covariance. Along a walk of stops around the room every OK fix
// refines it; the refined vergence zeros' error is consistent with their posterior
// covariance, which is tighter than the prior; every fix stays honest. Without the option
// the calibration is left as given.
// The nominal head believed with CalibrationErrorCovariance, and a true head drawn from
// that covariance with `seed`.
struct MisbelievedHead {
  measurement::HeadCalibration believed, truth;
  explicit MisbelievedHead(std::uint64_t seed) : believed(NominalHead()) {
    Rng rng(seed);
    believed.error_covariance = CalibrationErrorCovariance();
    const Eigen::LLT<Eigen::MatrixXd> llt(believed.error_covariance);
    Eigen::VectorXd draw(measurement::kCalibrationErrorSize);
    for (int i = 0; i < draw.size(); ++i) draw[i] = StandardNormal(rng);
    truth = measurement::PerturbedCalibration(believed, llt.matrixL() * draw);
    truth.error_covariance.resize(0, 0);
  }
};

// The 2x2 block of the two vergence zeros in a calibration error covariance.
Eigen::Matrix2d ZerosBlock(const Eigen::MatrixXd& P) {
  const int right_zero = measurement::kCalibrationErrorPerCamera;
  Eigen::Matrix2d Z;
  Z << P(0, 0), P(0, right_zero), P(right_zero, 0), P(right_zero, right_zero);
  return Z;
}

// One OK fix with LocalizerOptions::refine_calibration moves the believed zeros and
// tightens their covariance: prior - posterior positive semi-definite, the area of the
// zeros' error ellipse smaller (one fix of this room says about 1.6 mrad about each zero
// against their 0.4 mrad prior: a few per cent), the zeros' error consistent with the
// posterior. The walk below checks the same over ten fixes, with the ellipse's shrink.
TEST(Localizer, RefineCalibrationFoldsOneFixIntoTheBelief) {
  const std::uint64_t seed = verge::test::TestSeed(31);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const MisbelievedHead head(seed);
  const auto map = MakeRoom();
  GeometricMeasurerOptions mo;
  mo.seed = DeriveSeed(seed, 1);
  const measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  auto measurer = std::make_shared<GeometricMeasurer>(map, head.truth, head.believed, spec, mo);
  LocalizerOptions lo;
  lo.refine_calibration = true;
  Localizer localizer(map, measurer, head.believed, spec, lo);
  const Pose3 pose = RobotPose(0.1, -0.2, 30);
  measurer->SetRobotPose(pose);
  localizer.SetEstimate(PoseFromTangent(pose, Vec6::Zero()), DiagonalCovariance(0.02, 0.01));
  const LocalizationSummary s = localizer.LocalizeTracked();
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << Dump(s);
  const measurement::HeadCalibration& now = localizer.calibration();
  const int vl = measurement::kVergeLeft, vr = measurement::kVergeRight;
  EXPECT_NE(now.geometry.joint_zero, head.believed.geometry.joint_zero);
  const Eigen::Matrix2d Zpost = ZerosBlock(now.error_covariance);
  const Eigen::Matrix2d Zprior = ZerosBlock(head.believed.error_covariance);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> shrink(Zprior - Zpost);
  EXPECT_GE(shrink.eigenvalues().minCoeff(), -1e-3 * Zprior.trace());
  EXPECT_LT(Zpost.determinant(), Zprior.determinant());
  const Eigen::Vector2d err(now.geometry.joint_zero[vl] - head.truth.geometry.joint_zero[vl],
                            now.geometry.joint_zero[vr] - head.truth.geometry.joint_zero[vr]);
  EXPECT_LT(err.dot(Zpost.ldlt().solve(err)), 13.8);  // chi2_2(0.999)
}

TEST(Localizer, RefinesTheCalibrationAlongAWalk) {
  const std::uint64_t seed = verge::test::TestSeed(31);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const auto map = MakeRoom();
  const MisbelievedHead head(seed);
  const measurement::HeadCalibration& believed = head.believed;
  const measurement::HeadCalibration& truth = head.truth;
  const measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  const int vl = measurement::kVergeLeft, vr = measurement::kVergeRight;
  for (bool refine : {false, true}) {
    GeometricMeasurerOptions mo;
    mo.seed = DeriveSeed(seed, 1);
    auto measurer = std::make_shared<GeometricMeasurer>(map, truth, believed, spec, mo);
    LocalizerOptions lo;
    lo.refine_calibration = refine;
    Localizer localizer(map, measurer, believed, spec, lo);
    Rng walk(DeriveSeed(seed, 2));
    int ok = 0;
    for (int k = 0; k < 10; ++k) {
      const Pose3 pose =
          RobotPose(Uniform(walk, -0.4, 0.4), Uniform(walk, -0.6, 0.6), Uniform(walk, -180, 180));
      measurer->SetRobotPose(pose);
      const Vec6 off = (Vec6() << StandardNormal(walk) * 0.01, StandardNormal(walk) * 0.01, 0.0,
                        0.0, 0.0, StandardNormal(walk) * DegToRad(0.3))
                           .finished();
      localizer.SetEstimate(PoseFromTangent(pose, off), DiagonalCovariance(0.02, DegToRad(0.6)));
      const LocalizationSummary s = localizer.LocalizeTracked();
      if (s.status != LocalizationStatus::kOk) continue;
      ++ok;
      const auto [st, sr] = Sigmas(s.covariance);
      const PoseError e = PoseDifference(s.world_T_robot, pose);
      EXPECT_LT(e.translation_m, 4.5 * st) << "stop " << k << " refine " << refine;
      EXPECT_LT(e.rotation_rad, 4.5 * sr) << "stop " << k << " refine " << refine;
    }
    EXPECT_GE(ok, 8);
    const measurement::HeadCalibration& now = localizer.calibration();
    const double err_l = now.geometry.joint_zero[vl] - truth.geometry.joint_zero[vl];
    const double err_r = now.geometry.joint_zero[vr] - truth.geometry.joint_zero[vr];
    const double was_l = believed.geometry.joint_zero[vl] - truth.geometry.joint_zero[vl];
    const double was_r = believed.geometry.joint_zero[vr] - truth.geometry.joint_zero[vr];
    if (!refine) {
      EXPECT_EQ(now.geometry.joint_zero, believed.geometry.joint_zero);
      EXPECT_TRUE(now.error_covariance == believed.error_covariance);
      continue;
    }
    // The zeros' error under their posterior covariance (2 dof) is consistent with it, and
    // the posterior is tighter than the prior: no direction looser (prior - posterior
    // positive semi-definite), the area of the zeros' error ellipse smaller by 15 % or more.
    // One fix of this room says about 1.6 mrad about each zero against their 0.4 mrad prior,
    // so ten fixes shrink the ellipse only a little: area ratio 0.734-0.735 at seeds 1-7 and
    // 31 (set by the geometry of the stops, not the draw). The difference of the zeros, which
    // sets every fixation's depth, is the direction the room teaches least (0.253 -> 0.244
    // mrad); without refinement the ratio is 1.
    const Eigen::Matrix2d Zpost = ZerosBlock(now.error_covariance);
    const Eigen::Matrix2d Zprior = ZerosBlock(believed.error_covariance);
    const Eigen::Vector2d err(err_l, err_r), was(was_l, was_r);
    EXPECT_LT(err.dot(Zpost.ldlt().solve(err)), 13.8)  // chi2_2(0.999)
        << "zero errors " << err.transpose() << " rad, were " << was.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> shrink(Zprior - Zpost);
    EXPECT_GE(shrink.eigenvalues().minCoeff(), -1e-3 * Zprior.trace());
    EXPECT_LT(std::sqrt(Zpost.determinant() / Zprior.determinant()), 0.85);
  }
}

// The miss rate weighs a coarse hypothesis's misses (localizer.cpp): a probability.
TEST(MeasurerOptions, RefuseAMissProbabilityOutsideZeroToOne) {
  GeometricMeasurerOptions g;
  g.miss_probability = 1.0;
  EXPECT_THAT([&] { g.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("miss_probability")));
  HeadMeasurerOptions h;
  h.miss_probability = -0.1;
  EXPECT_THAT([&] { h.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("miss_probability")));
  EXPECT_NO_THROW(GeometricMeasurerOptions{}.Validate());
  EXPECT_NO_THROW(HeadMeasurerOptions{}.Validate());
}

TEST(Localizer, TooFewJunctionsIsLost) {
  auto full = MakeRoom();
  std::vector<MapJunction> few(full->junctions().begin(), full->junctions().begin() + 2);
  const Pose3 truth = RobotPose(0.0, 0.0, 180.0);  // facing the x = -1.5 wall
  Rig rig = MakeRig(truth, 3, {}, {}, std::make_shared<FreeSpaceJunctionMap>(few));
  const LocalizationSummary s = rig.localizer->Localize(truth);
  EXPECT_EQ(s.status, LocalizationStatus::kLost) << s.BriefReport();
  EXPECT_FALSE(s.usable());
}

// Junctions on one straight line: the rotation about that line is not observed (only the
// prior knows it): DEGRADED, with a finite covariance, not a crash.
TEST(Localizer, CollinearJunctionsAreDegraded) {
  std::vector<MapJunction> line;
  for (int i = 0; i < 8; ++i) {
    MapJunction j;
    j.id = i;
    j.p_in_world = Vec3(2.0, -1.2 + 0.3 * i, 0.9);
    j.branch_directions = {Vec3::UnitY(), -Vec3::UnitY(), Vec3::UnitZ(), -Vec3::UnitZ()};
    line.push_back(j);
  }
  const Pose3 truth = RobotPose(0.0, 0.0, 0.0);
  LocalizerOptions lo;
  lo.max_junctions = 8;
  lo.max_attempts = 8;
  Rig rig = MakeRig(truth, 4, {}, lo, std::make_shared<FreeSpaceJunctionMap>(line));
  const LocalizationSummary s = rig.localizer->Localize(truth);
  EXPECT_EQ(s.status, LocalizationStatus::kDegraded) << s.BriefReport();
  EXPECT_TRUE(AllFinite(s.covariance));
}

TEST(Localizer, OptionsValidate) {
  LocalizerOptions o;
  o.min_junctions = 1;
  EXPECT_THROW(o.Validate(), verge::Error);
  o = {};
  o.gate_probability = 1.5;
  EXPECT_THROW(o.Validate(), verge::Error);
  o = {};
  o.search_window.coarse_half_size_px = 0;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("coarse_half_size_px")));
  o = {};
  o.search_window.min_half_size_px = 60;  // above max_half_size_px
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("min_half_size_px")));
  EXPECT_NO_THROW(LocalizerOptions{}.Validate());
}

TEST(Localizer, SameSeedSameResult) {
  const Pose3 truth = RobotPose(0.1, 0.1, 10.0);
  const Pose3 guess = PoseFromTangent(truth, (Vec6() << 0.1, 0.1, 0, 0, 0, 0.1).finished());
  const auto a = MakeRig(truth, 5).localizer->Localize(guess);
  const auto b = MakeRig(truth, 5).localizer->Localize(guess);
  EXPECT_TRUE(a.world_T_robot.isApprox(b.world_T_robot, 0.0));
  EXPECT_EQ(a.junctions_used, b.junctions_used);
}

// The predicted 1-sigma radii (sqrt of the trace) of the translation and rotation blocks.
std::pair<double, double> Radii(const Mat6& P) {
  return {std::sqrt(P.topLeftCorner<3, 3>().trace()),
          std::sqrt(P.bottomRightCorner<3, 3>().trace())};
}

// Anytime localisation: a target sigma or a head-time budget ends the fine stage early, and
// the fix is the one made so far, with its covariance.
struct AnytimeCase {
  Pose3 truth, guess;
  Mat6 guess_covariance;
};
AnytimeCase Tracking() {
  AnytimeCase c;
  c.truth = RobotPose(0.3, -0.5, 35.0);
  // A tracking guess, as odometry between fixes gives: 1 cm and 0.4 deg off, inside the fine
  // windows (no coarse stage, which a budget does not cover).
  c.guess = PoseFromTangent(c.truth, (Vec6() << 0.01, -0.005, 0.0, 0, 0, DegToRad(0.4)).finished());
  c.guess_covariance = DiagonalCovariance(0.01, DegToRad(0.5));
  return c;
}

TEST(LocalizerAnytime, TargetSigmaEndsTheFixOnceMet) {
  const std::uint64_t seed = verge::test::TestSeed(81);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const AnytimeCase c = Tracking();
  const LocalizationSummary full =
      MakeRig(c.truth, seed).localizer->Localize(c.guess, c.guess_covariance);
  ASSERT_EQ(full.status, LocalizationStatus::kOk) << Dump(full);
  EXPECT_EQ(full.stop, FixStop::kJunctions);
  const auto [full_t, full_r] = Radii(full.covariance);
  // A target twice the full fix's sigma is met part way (the sigma shrinks about as
  // 1/sqrt(junctions): a quarter of them suffice), never at the first solve of three.
  LocalizerOptions lo;
  lo.target_sigma_translation_m = 2.0 * full_t;
  lo.target_sigma_rotation_rad = 2.0 * full_r;
  const LocalizationSummary s =
      MakeRig(c.truth, seed, {}, lo).localizer->Localize(c.guess, c.guess_covariance);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << Dump(s);
  EXPECT_EQ(s.stop, FixStop::kTargetSigma) << FixStopName(s.stop);
  const auto [rt, rr] = Radii(s.covariance);
  EXPECT_LE(rt, lo.target_sigma_translation_m);
  EXPECT_LE(rr, lo.target_sigma_rotation_rad);
  const auto [st, sr] = Sigmas(s.covariance);
  EXPECT_LT(s.junctions_used.size(), full.junctions_used.size()) << Dump(s);
  EXPECT_LT(s.head_time_s, full.head_time_s);
  // The fix is honest at its own sigma: within 4.5 sigma of its largest axis.
  const PoseError e = PoseDifference(s.world_T_robot, c.truth);
  EXPECT_LT(e.translation_m, 4.5 * st);
  EXPECT_LT(e.rotation_rad, 4.5 * sr);
  // The anytime curve: one point per solve, in head-time order, ending at the fix.
  ASSERT_FALSE(s.progress.empty());
  for (size_t k = 1; k < s.progress.size(); ++k) {
    EXPECT_GE(s.progress[k].head_time_s, s.progress[k - 1].head_time_s);
  }
  EXPECT_TRUE(s.progress.back().world_T_robot.isApprox(s.world_T_robot, 0.0));
  EXPECT_EQ(s.progress.back().junctions_used, static_cast<int>(s.junctions_used.size()));
  // Only the rotation asked for: the stop waits for it alone.
  LocalizerOptions only_rotation;
  only_rotation.target_sigma_rotation_rad = 2.0 * full_r;
  const LocalizationSummary r =
      MakeRig(c.truth, seed, {}, only_rotation).localizer->Localize(c.guess, c.guess_covariance);
  EXPECT_EQ(r.stop, FixStop::kTargetSigma);
  EXPECT_LE(Radii(r.covariance).second, only_rotation.target_sigma_rotation_rad);
}

TEST(LocalizerAnytime, HeadBudgetBoundsTheHeadTime) {
  const std::uint64_t seed = verge::test::TestSeed(82);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const AnytimeCase c = Tracking();
  const LocalizationSummary full =
      MakeRig(c.truth, seed).localizer->Localize(c.guess, c.guess_covariance);
  ASSERT_EQ(full.status, LocalizationStatus::kOk) << Dump(full);
  double longest_visit_s = 0.0;
  for (const JunctionReport& j : full.junctions) {
    ASSERT_EQ(j.stage, JunctionStage::kFine) << Dump(full);
    longest_visit_s = std::max(longest_visit_s, j.head_time_s);
  }
  LocalizerOptions lo;
  lo.head_budget_s = 0.5 * full.head_time_s;
  const LocalizationSummary s =
      MakeRig(c.truth, seed, {}, lo).localizer->Localize(c.guess, c.guess_covariance);
  ASSERT_TRUE(s.usable()) << Dump(s);
  EXPECT_EQ(s.stop, FixStop::kHeadBudget) << FixStopName(s.stop);
  // The budget is kept up to the misprediction of the last visit, which is less than a visit.
  EXPECT_LE(s.head_time_s, lo.head_budget_s + longest_visit_s) << Dump(s);
  EXPECT_LT(s.junctions_used.size(), full.junctions_used.size());
  EXPECT_GE(s.junctions_used.size(), 4u) << Dump(s);
  const auto [st, sr] = Sigmas(s.covariance);
  const PoseError e = PoseDifference(s.world_T_robot, c.truth);
  EXPECT_LT(e.translation_m, 4.5 * st);
  EXPECT_LT(e.rotation_rad, 4.5 * sr);
  // Less time, less information: the budgeted fix is no tighter than the full one.
  EXPECT_GE(st, Sigmas(full.covariance).first * 0.999);
}

TEST(LocalizerAnytime, MotionBoundIsNeverAboveTheHeadTime) {
  const std::uint64_t seed = verge::test::TestSeed(83);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const AnytimeCase c = Tracking();
  const LocalizationSummary s =
      MakeRig(c.truth, seed).localizer->Localize(c.guess, c.guess_covariance);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << Dump(s);
  double sum = 0.0;
  int moved = 0;
  for (const JunctionReport& j : s.junctions) {
    // No visit is faster than the joints' limits allow, with its one frame.
    EXPECT_LE(j.motion_bound_s, j.head_time_s + 1e-12) << "junction " << j.junction_id;
    if (j.head_time_s > 0) {
      EXPECT_GE(j.motion_bound_s, measurement::HeadSpec::EuroHead().frame_time_s);
      ++moved;
    }
    sum += j.motion_bound_s;
  }
  EXPECT_GT(moved, 0);
  EXPECT_NEAR(s.motion_bound_s, sum, 1e-12);
  EXPECT_GT(s.motion_bound_s, 0.0);
  EXPECT_LE(s.motion_bound_s, s.head_time_s);
}

// The per-second plan on the room, tracking: the same kind of fix in less head time. Over
// six seeds the head time must drop by a fifth or more (the bundled walks give a third,
// docs/localization.md) and every fix stays honest (within 4.5 sigma).
TEST(LocalizerPlan, PerSecondSpendsLessHeadTimeOnAnHonestFix) {
  const AnytimeCase c = Tracking();
  double d_optimal_s = 0.0, per_second_s = 0.0;
  for (int k = 0; k < 6; ++k) {
    const std::uint64_t seed = verge::test::TestSeed(90 + k);
    SCOPED_TRACE(verge::test::SeedTrace(seed));
    LocalizerOptions lo;
    const LocalizationSummary a =
        MakeRig(c.truth, seed, {}, lo).localizer->Localize(c.guess, c.guess_covariance);
    lo.plan = VisitPlan::kPerSecond;
    const LocalizationSummary b =
        MakeRig(c.truth, seed, {}, lo).localizer->Localize(c.guess, c.guess_covariance);
    ASSERT_EQ(a.status, LocalizationStatus::kOk) << Dump(a);
    ASSERT_EQ(b.status, LocalizationStatus::kOk) << Dump(b);
    d_optimal_s += a.head_time_s;
    per_second_s += b.head_time_s;
    const auto [st, sr] = Sigmas(b.covariance);
    const PoseError e = PoseDifference(b.world_T_robot, c.truth);
    EXPECT_LT(e.translation_m, 4.5 * st) << Dump(b);
    EXPECT_LT(e.rotation_rad, 4.5 * sr) << Dump(b);
    // The geometric measurer has no images: it never looks, so nothing is NOT_SEEN.
    for (const JunctionReport& j : b.junctions)
      EXPECT_NE(j.measure_status, MeasureStatus::kNotSeen);
  }
  EXPECT_LT(per_second_s, 0.8 * d_optimal_s)
      << "per-second " << per_second_s << " s, d-optimal " << d_optimal_s << " s";
}

TEST(LocalizerPlan, NamesAndOptions) {
  EXPECT_EQ(ParseVisitPlan("per-second"), VisitPlan::kPerSecond);
  EXPECT_EQ(ParseVisitPlan(VisitPlanName(VisitPlan::kDOptimal)), VisitPlan::kDOptimal);
  EXPECT_THAT([] { ParseVisitPlan("fast"); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("d-optimal, per-second")));
  LocalizerOptions o;
  o.miss_prior_visits = 0.0;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("miss_prior_visits")));
  EXPECT_STREQ(LookStatusName(LookStatus::kNotSeen), "NOT_SEEN");
  EXPECT_STREQ(MeasureStatusName(MeasureStatus::kNotSeen), "NOT_SEEN");
}

TEST(LocalizerAnytime, OptionsNameTheField) {
  LocalizerOptions o;
  o.head_budget_s = -1.0;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("head_budget_s")));
  o = {};
  o.target_sigma_rotation_rad = std::nan("");
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("target_sigma_rotation_rad")));
  EXPECT_STREQ(FixStopName(FixStop::kHeadBudget), "head_budget");
  EXPECT_STREQ(FixStopName(FixStop::kTargetSigma), "target_sigma");
}

}  // namespace
}  // namespace verge::localization

namespace verge::localization {
namespace {

// Tracking API: SetEstimate, AddOdometry, LocalizeTracked.
TEST(LocalizerTracking, WithoutAnEstimateIsLostNotAnException) {
  Rig rig = MakeRig(RobotPose(0.3, -0.5, 35.0), verge::test::TestSeed(71));
  EXPECT_FALSE(rig.localizer->has_estimate());
  const LocalizationSummary s = rig.localizer->LocalizeTracked();
  EXPECT_EQ(s.status, LocalizationStatus::kLost);
  EXPECT_NE(s.reason.find("SetEstimate"), std::string::npos) << s.reason;
  EXPECT_THROW(rig.localizer->AddOdometry(Pose3::Identity(), Mat6::Identity()), Error);
}

TEST(LocalizerTracking, FollowsTheRobotThroughOdometry) {
  const std::uint64_t seed = verge::test::TestSeed(72);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 start = RobotPose(0.3, -0.5, 35.0);
  Rig rig = MakeRig(start, seed);
  rig.localizer->SetEstimate(
      PoseFromTangent(start, (Vec6() << 0.03, -0.02, 0.0, 0.0, 0.0, DegToRad(1.0)).finished()),
      DiagonalCovariance(0.05, DegToRad(2.0)));
  const LocalizationSummary s0 = rig.localizer->LocalizeTracked();
  ASSERT_TRUE(s0.usable()) << s0.BriefReport();
  EXPECT_THAT(rig.localizer->estimate(),
              verge::test::IsNearPose(s0.world_T_robot, std::make_pair(1e-12, 1e-12)));
  // The robot walks 0.4 m and turns 15 deg; odometry reports it exactly, with 2 cm / 1 deg.
  const Pose3 delta = PoseFromXyzRpy({0.4, 0.05, 0.0}, {0, 0, DegToRad(15.0)});
  const Pose3 next = start * delta;
  rig.measurer->SetRobotPose(next);
  rig.localizer->AddOdometry(delta, DiagonalCovariance(0.02, DegToRad(1.0)));
  // The prediction is the last fix composed with the odometry, and more uncertain.
  EXPECT_THAT(rig.localizer->estimate(),
              verge::test::IsNearPose(s0.world_T_robot * delta, std::make_pair(1e-9, 1e-9)));
  EXPECT_GT(rig.localizer->estimate_covariance().trace(), s0.covariance.trace());
  const LocalizationSummary s1 = rig.localizer->LocalizeTracked();
  ASSERT_EQ(s1.status, LocalizationStatus::kOk) << Dump(s1);
  const Vec6 e = TangentBetween(next, s1.world_T_robot);
  // Within the 99.9 % ellipsoid of its own covariance (6 dof: 22.46).
  EXPECT_LT(e.dot(s1.covariance.ldlt().solve(e)), 22.46);
}

// A robot carried away while its odometry saw nothing: the tracked fix there is not usable,
// and with LocalizerOptions::lost_sigma_* the tracked covariance grows by those sigmas on x,
// y and yaw, and by lost_sigma_tilt_rad on roll and pitch (by nothing without them), once
// per stop: the stop is tried again from there (here it fails again: 50 m away nothing is
// in view), and the summary holds both attempts.
TEST(LocalizerTracking, AnUnusableFixWidensTheTrackedEstimateWhenAsked) {
  const std::uint64_t seed = verge::test::TestSeed(74);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 start = RobotPose(0.3, -0.5, 35.0);
  const Mat6 P0 = DiagonalCovariance(0.01, DegToRad(0.5));
  for (const double sigma_m : {0.0, 1.5}) {
    LocalizerOptions lo;
    lo.lost_sigma_translation_m = sigma_m;
    lo.lost_sigma_rotation_rad = sigma_m > 0 ? DegToRad(30.0) : 0.0;
    lo.coarse.enabled = false;  // the fine stage alone: from 50 m away it measures nothing
    Rig rig = MakeRig(start, seed, {}, lo);
    rig.localizer->SetEstimate(PoseFromXyzRpy({50.0, 0.0, 0.0}, {0, 0, 0}) * start, P0);
    const LocalizationSummary s = rig.localizer->LocalizeTracked();
    ASSERT_FALSE(s.usable()) << Dump(s);
    Mat6 expected = P0;
    if (sigma_m > 0) {
      expected(0, 0) += sigma_m * sigma_m;
      expected(1, 1) += sigma_m * sigma_m;
      expected(3, 3) += std::pow(lo.lost_sigma_tilt_rad, 2);
      expected(4, 4) += std::pow(lo.lost_sigma_tilt_rad, 2);
      expected(5, 5) += std::pow(lo.lost_sigma_rotation_rad, 2);
    }
    EXPECT_TRUE(rig.localizer->estimate_covariance().isApprox(expected, 1e-12))
        << rig.localizer->estimate_covariance();
    EXPECT_EQ(s.attempts, sigma_m > 0 ? 2 : 1);
    if (sigma_m > 0) {
      EXPECT_NE(s.reason.find("tried again from the widened estimate after LOST"),
                std::string::npos)
          << s.reason;
    }
  }
  for (const auto field :
       {&LocalizerOptions::lost_sigma_rotation_rad, &LocalizerOptions::lost_sigma_tilt_rad}) {
    LocalizerOptions bad;
    bad.*field = -1.0;
    EXPECT_THAT([&] { bad.Validate(); },
                ::testing::ThrowsMessage<Error>(::testing::HasSubstr("lost_sigma")));
  }
}

// Carried 1.2 m and turned 40 deg while the odometry saw nothing: from the old place the
// fix is not usable; the stop tried again from the widened estimate finds the robot there
// (LocalizerOptions::recover_in_place), within its covariance. Without recover_in_place the
// same stop stays unusable and the next one (the robot still there) finds it.
TEST(LocalizerTracking, ACarriedRobotIsFoundAgainAtTheSameStop) {
  const std::uint64_t seed = verge::test::TestSeed(75);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const Pose3 before = RobotPose(0.3, -0.5, 35.0);
  const Pose3 after = RobotPose(-0.6, 0.3, 75.0);
  ASSERT_GT((after.translation() - before.translation()).norm(), 1.0);
  for (const bool in_place : {true, false}) {
    SCOPED_TRACE(in_place ? "recover_in_place" : "recover at the next stop");
    LocalizerOptions lo;
    lo.lost_sigma_translation_m = 2.0;
    lo.lost_sigma_rotation_rad = DegToRad(45.0);
    lo.recover_in_place = in_place;
    // The grid room is periodic (a carried robot there is ambiguous between copies); with
    // its junctions jittered by 0.15 m it is not.
    Rig rig = MakeRig(after, seed, {}, lo,
                      MakeRoom(0.5, Vec3(-1.5, -2.0, 0.0), Vec3(1.5, 2.0, 2.5), 0.15, seed));
    rig.localizer->SetEstimate(before, DiagonalCovariance(0.01, DegToRad(0.5)));
    LocalizationSummary s = rig.localizer->LocalizeTracked();
    if (!in_place) {
      ASSERT_FALSE(s.usable()) << Dump(s);
      EXPECT_EQ(s.attempts, 1);
      s = rig.localizer->LocalizeTracked();
    }
    ASSERT_EQ(s.status, LocalizationStatus::kOk) << Dump(s);
    EXPECT_EQ(s.attempts, in_place ? 2 : 1);
    const Vec6 e = TangentBetween(after, s.world_T_robot);
    EXPECT_LT(e.dot(s.covariance.ldlt().solve(e)), 22.46);  // 99.9 %, 6 dof
    EXPECT_LT(e.head<3>().norm(), 0.01);
    EXPECT_THAT(rig.localizer->estimate(),
                verge::test::IsNearPose(s.world_T_robot, std::make_pair(1e-12, 1e-12)));
    if (in_place) {
      // Both attempts' junctions and head time: the first's come first.
      double head = 0.0;
      for (const JunctionReport& r : s.junctions) head += r.head_time_s;
      EXPECT_NEAR(s.head_time_s, head, 1e-6 + 0.5 * s.head_time_s);
      EXPECT_NE(s.reason.find("tried again from the widened estimate after"), std::string::npos)
          << s.reason;
    }
  }
}

// First-order covariance of ComposeOdometry against a seeded Monte Carlo of the same
// perturbation model (previous error in the world tangent, odometry error as documented).
TEST(LocalizerTracking, ComposeOdometryCovarianceMatchesMonteCarlo) {
  const Pose3 prev = PoseFromXyzRpy({1.0, -2.0, 0.3}, {0.05, -0.02, 0.7});
  const Pose3 delta = PoseFromXyzRpy({0.5, 0.1, 0.0}, {0.0, 0.0, 0.3});
  const Mat6 P = DiagonalCovariance(0.01, 0.01);
  // Anisotropic odometry noise, so that the frame it is expressed in matters.
  const Vec6 q_sigma = (Vec6() << 0.02, 0.005, 0.01, 0.03, 0.005, 0.015).finished();
  const Mat6 Q = q_sigma.array().square().matrix().asDiagonal();
  Pose3 mean;
  Mat6 C;
  ComposeOdometry(prev, P, delta, Q, &mean, &C);
  Rng rng(verge::test::TestSeed(73));
  const int n = 20000;
  Mat6 mc = Mat6::Zero();
  for (int i = 0; i < n; ++i) {
    Vec6 a, b;
    for (int k = 0; k < 6; ++k) a[k] = 0.01 * StandardNormal(rng);
    for (int k = 0; k < 6; ++k) b[k] = q_sigma[k] * StandardNormal(rng);
    Pose3 d = delta;
    d.translation() += b.head<3>();
    d.linear() = delta.linear() * ExpSO3(b.tail<3>());
    const Vec6 e = TangentBetween(mean, PoseFromTangent(prev, a) * d);
    mc += e * e.transpose() / n;
  }
  // 20000 samples: a variance to ~1 % (sqrt(2/n)); first order costs a few % at these sizes.
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(mc(k, k), C(k, k), 0.05 * C(k, k)) << "axis " << k;
}

}  // namespace
}  // namespace verge::localization
