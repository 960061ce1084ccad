// The Localizer on the synthetic room with the geometric measurer: convergence from a poor
// guess, outlier rejection, LOST/REJECTED far from the basin, DEGRADED geometry.
#include "verge/localization/localizer.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include <Eigen/Eigenvalues>

#include "support/test_support.hpp"
#include "synthetic_room.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/geometric_measurer.hpp"

namespace verge::localization {
namespace {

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
    os << "  junction " << j.junction_id << " " << j.status << " d2 " << j.mahalanobis2 << " at "
       << j.distance_m << " m " << j.message << "\n";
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
  // 0.3 m and 10 deg off, the basin requirement.
  const Pose3 guess =
      PoseFromTangent(truth, (Vec6() << 0.2, -0.2, 0.1, 0.0, 0.0, DegToRad(10.0)).finished());
  Rig rig = MakeRig(truth, seed);
  const LocalizationSummary s = rig.localizer->Localize(guess);
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  EXPECT_GE(s.junctions_used.size(), 10u) << Dump(s);
  const auto [st, sr] = Sigmas(s.covariance);
  // design.md: a dozen junctions at 1-4 m give a few mm and a few hundredths of a degree.
  EXPECT_LT(st, 0.005);
  EXPECT_LT(sr, DegToRad(0.05));
  // The error within 4.5 sigma of the largest axis (a 6-D Gaussian exceeds that on some
  // axis with probability < 1e-4), and in absolute terms a few millimetres.
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  EXPECT_LT(e.translation_m, 4.5 * st);
  EXPECT_LT(e.rotation_rad, 4.5 * sr);
  EXPECT_GT(s.head_time_s, 0.0);
  EXPECT_LE(s.junctions.size(), 24u);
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
      EXPECT_LT(e.translation_m, 5 * st) << "usable but wrong: " << s.BriefReport();
      EXPECT_LT(e.rotation_rad, 5 * sr) << "usable but wrong: " << s.BriefReport();
    } else {
      ++failed_honestly;
    }
  }
  EXPECT_GE(failed_honestly, 3);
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

}  // namespace
}  // namespace verge::localization
