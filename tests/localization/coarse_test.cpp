// The coarse stage's association (coarse.hpp): measured robot-frame points matched to CAD
// junctions from a guess 0.3 m / 10 deg off; periodic structures are ambiguous, not wrong;
// the line test (CoarseOptions::check_lines) keeps the right junctions and tells apart
// poses that only put the points on junctions.
#include "verge/localization/coarse.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/pose_solver.hpp"

namespace verge::localization {
namespace {

// Junctions scattered irregularly in a 4 x 4 x 2.5 m room (no periodicity).
std::shared_ptr<FreeSpaceJunctionMap> IrregularRoom(std::uint64_t seed) {
  Rng rng(seed);
  std::vector<MapJunction> js;
  for (int i = 0; i < 300; ++i) {
    MapJunction j;
    j.id = i;
    j.p_in_world = Vec3(Uniform(rng, -2, 2), Uniform(rng, -2, 2), Uniform(rng, 0, 2.5));
    js.push_back(j);
  }
  return std::make_shared<FreeSpaceJunctionMap>(js);
}

// A regular grid, 0.5 m pitch: every shift by the pitch is as good as the truth.
std::shared_ptr<FreeSpaceJunctionMap> GridRoom() {
  std::vector<MapJunction> js;
  int id = 0;
  for (int x = -4; x <= 4; ++x)
    for (int y = -4; y <= 4; ++y)
      for (int z = 0; z <= 5; ++z) {
        MapJunction j;
        j.id = id++;
        j.p_in_world = Vec3(0.5 * x, 0.5 * y, 0.5 * z);
        js.push_back(j);
      }
  return std::make_shared<FreeSpaceJunctionMap>(js);
}

// `count` junctions seen from the truth at 1-3 m, in the robot frame, with noise of
// `sigma` m; `outliers` of them replaced by points on no junction.
std::vector<CoarsePoint> Observe(const JunctionMap& map, const Pose3& world_T_robot, int count,
                                 int outliers, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<CoarsePoint> out;
  for (const MapJunction& j : map.junctions()) {
    const Vec3 p = world_T_robot.inverse() * j.p_in_world;
    if (p.norm() < 1.0 || p.norm() > 3.0) continue;
    CoarsePoint c;
    c.p_in_robot = p + sigma * Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
    c.range_m = p.norm();
    out.push_back(c);
    if (static_cast<int>(out.size()) == count) break;
  }
  // Between junctions: the first of a few offsets that leaves the point 10 cm from every
  // junction (a random room may hold one next to the first offset: then it is no outlier).
  const Vec3 offsets[] = {Vec3(0.13, -0.11, 0.07), Vec3(-0.12, 0.14, -0.08),
                          Vec3(0.09, 0.15, -0.12), Vec3(-0.15, -0.09, 0.11)};
  for (int k = 0; k < outliers && k < static_cast<int>(out.size()); ++k) {
    const Vec3 p = out[k].p_in_robot;
    for (const Vec3& d : offsets) {
      out[k].p_in_robot = p + d;
      if (map.Within(world_T_robot * out[k].p_in_robot, 0.1).empty()) break;
    }
  }
  return out;
}

const Pose3 kTruth = PoseFromXyzRpy({0.2, -0.3, 0.6}, {0, 0, DegToRad(30)});
const Pose3 kGuess =
    PoseFromTangent(kTruth, (Vec6() << 0.25, -0.15, 0.0, 0.0, 0.0, DegToRad(10)).finished());
const Mat6 kGuessCovariance = DiagonalCovariance(0.3, DegToRad(10));

// Branch sets for the line tests: each junction's lines leave it along two or three of
// these directions (world frame).
const Vec3 kBranchChoices[] = {Vec3::UnitX(),
                               Vec3::UnitY(),
                               Vec3::UnitZ(),
                               Vec3(1, 1, 0).normalized(),
                               Vec3(1, 0, 1).normalized(),
                               Vec3(0, 1, -1).normalized()};

// Gives every junction of `map` branches: all the same (x, y, z: a periodic structure
// stays periodic), or two or three of kBranchChoices drawn with `seed`.
std::shared_ptr<FreeSpaceJunctionMap> WithBranches(const JunctionMap& map, bool same,
                                                   std::uint64_t seed) {
  Rng rng(seed);
  std::vector<MapJunction> js = map.junctions();
  for (MapJunction& j : js) {
    if (same) {
      j.branch_directions = {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ()};
      continue;
    }
    std::vector<int> order = {0, 1, 2, 3, 4, 5};
    std::shuffle(order.begin(), order.end(), rng);
    const int n = Uniform(rng, 0, 1) < 0.5 ? 2 : 3;
    for (int k = 0; k < n; ++k) j.branch_directions.push_back(kBranchChoices[order[k]]);
  }
  return std::make_shared<FreeSpaceJunctionMap>(js);
}

// The lines of junction j as a stereo pair at the robot's origin (cameras 0.07 m to either
// side) sees them from world_T_robot: each camera's plane through its centre and the line,
// turned about the line of sight by Gaussian noise of sigma_rad (as the geometric measurer).
void AddLines(const MapJunction& j, const Pose3& world_T_robot, double sigma_rad, Rng& rng,
              CoarsePoint* point) {
  const Vec3 centre[2] = {Vec3(0, 0.07, 0), Vec3(0, -0.07, 0)};
  const Vec3 p = world_T_robot.inverse() * j.p_in_world;
  for (const Vec3& b : j.branch_directions) {
    const Vec3 d = world_T_robot.linear().transpose() * b;
    CoarseLine line;
    for (int c = 0; c < 2; ++c) {
      const Vec3 sight = (p - centre[c]).normalized();
      line.normal_in_robot[c] =
          Eigen::AngleAxisd(sigma_rad * StandardNormal(rng), sight) * sight.cross(d).normalized();
    }
    point->lines.push_back(line);
  }
  point->line_sigma_rad = sigma_rad;
}

// Observe() with every point's lines (the junction it is taken from is the nearest).
std::vector<CoarsePoint> ObserveWithLines(const JunctionMap& map, const Pose3& world_T_robot,
                                          int count, double sigma, double line_sigma_rad,
                                          std::uint64_t seed) {
  std::vector<CoarsePoint> points = Observe(map, world_T_robot, count, 0, sigma, seed);
  Rng rng(DeriveSeed(seed, 1));
  for (CoarsePoint& point : points) {
    const Vec3 w = world_T_robot * point.p_in_robot;
    const MapJunction* nearest = nullptr;
    for (const MapJunction& j : map.junctions())
      if (!nearest || (j.p_in_world - w).norm() < (nearest->p_in_world - w).norm()) nearest = &j;
    AddLines(*nearest, world_T_robot, line_sigma_rad, rng, &point);
  }
  return points;
}

// The geometric measurer's image line error (GeometricMeasurerOptions::line_angle_sigma_rad).
constexpr double kLineSigmaRad = 0.011;

CoarseOptions CheckingLines() {
  CoarseOptions o;
  o.check_lines = true;
  return o;
}

TEST(Coarse, FindsThePoseFromAPoorGuessDespiteOutliers) {
  const auto map = IrregularRoom(verge::test::TestSeed(31));
  const auto points = Observe(*map, kTruth, 8, 2, 0.005, 32);
  ASSERT_EQ(points.size(), 8u);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.inliers, 6) << r.message;
  const PoseError e = PoseDifference(r.world_T_robot, kTruth);
  // 5 mm point noise over six points: the rigid fit within 1 cm and 0.5 deg.
  EXPECT_LT(e.translation_m, 0.01);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.5);
}

TEST(Coarse, PeriodicStructureIsAmbiguousNotWrong) {
  const auto map = GridRoom();
  const auto points = Observe(*map, kTruth, 8, 0, 0.003, 33);
  ASSERT_GE(points.size(), 6u);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  EXPECT_FALSE(r.ok) << r.message;
  EXPECT_NE(r.message.find("ambiguous"), std::string::npos) << r.message;
}

// The ambiguity is reported with the distinct hypotheses, for the localiser to tell apart:
// on the 0.5 m grid the truth is one of them, the others are shifted by whole pitches. The
// grid has more copies than the cap keeps: those with as many inliers are listed as ties,
// after the kept ones in the same order.
TEST(Coarse, PeriodicStructureListsDistinctHypothesesIncludingTheTruth) {
  const auto map = GridRoom();
  const auto points = Observe(*map, kTruth, 8, 0, 0.003, 33);
  const CoarseOptions o;
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, o);
  ASSERT_TRUE(r.ambiguous) << r.message;
  ASSERT_GE(r.hypotheses.size(), 2u) << r.message;
  EXPECT_EQ(static_cast<int>(r.hypotheses.size()), o.max_hypotheses);
  EXPECT_EQ(r.hypotheses[0].inliers, r.hypotheses[1].inliers);
  ASSERT_FALSE(r.tied.empty()) << r.message;
  for (const CoarseHypothesis& t : r.tied) EXPECT_EQ(t.inliers, r.hypotheses[0].inliers);
  std::vector<CoarseHypothesis> all = r.hypotheses;
  all.insert(all.end(), r.tied.begin(), r.tied.end());
  int truth_found = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    EXPECT_GE(all[i].inliers, o.min_inliers);
    if (i > 0) {
      EXPECT_LE(all[i].inliers, all[i - 1].inliers);
      // Among as many inliers (periodic copies), the most likely under the guess first.
      if (all[i].inliers == all[i - 1].inliers) {
        const Mat6 info = kGuessCovariance.inverse();
        const Vec6 a = TangentBetween(kGuess, all[i - 1].world_T_robot);
        const Vec6 b = TangentBetween(kGuess, all[i].world_T_robot);
        EXPECT_LE(a.dot(info * a), b.dot(info * b)) << "hypothesis " << i;
      }
    }
    for (size_t k = 0; k < i; ++k) {  // pairwise distinct (3 sigma of the coarse result)
      const Vec6 d = TangentBetween(all[k].world_T_robot, all[i].world_T_robot);
      EXPECT_TRUE(d.head<3>().norm() > 3 * o.sigma_translation_m ||
                  d.tail<3>().norm() > 3 * o.sigma_rotation_rad);
    }
    const PoseError e = PoseDifference(all[i].world_T_robot, kTruth);
    if (e.translation_m < 0.01 && RadToDeg(e.rotation_rad) < 0.5) ++truth_found;
  }
  EXPECT_EQ(truth_found, 1) << r.message;
}

TEST(Coarse, UnambiguousResultIsTheFirstHypothesis) {
  const auto map = IrregularRoom(verge::test::TestSeed(31));
  const auto points = Observe(*map, kTruth, 8, 2, 0.005, 32);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_FALSE(r.ambiguous);
  ASSERT_FALSE(r.hypotheses.empty());
  EXPECT_TRUE(r.hypotheses[0].world_T_robot.isApprox(r.world_T_robot, 0.0));
  EXPECT_EQ(r.hypotheses[0].inliers, r.inliers);
  if (r.hypotheses.size() > 1) {
    EXPECT_LT(r.hypotheses[1].inliers, r.inliers);
  }
  EXPECT_LT(r.hypotheses[0].rms_m, 0.02);
}

TEST(Coarse, TooFewPointsIsAStatus) {
  const auto map = IrregularRoom(34);
  const auto points = Observe(*map, kTruth, 3, 0, 0.005, 35);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("measured"), std::string::npos) << r.message;
}

TEST(Coarse, SameSeedSameResult) {
  const auto map = IrregularRoom(36);
  const auto points = Observe(*map, kTruth, 8, 1, 0.005, 37);
  const CoarseResult a = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  const CoarseResult b = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  EXPECT_EQ(a.ok, b.ok);
  EXPECT_TRUE(a.world_T_robot.matrix() == b.world_T_robot.matrix());
}

// The line test keeps what is right: under the pose the right junctions pass it, with the
// measurer's line noise and the coarse rotation error. 20 rooms and draws, 8 points each:
// every point an inlier, the pose as close as without lines (1 cm, 0.5 deg).
TEST(CoarseLines, TheRightJunctionsAgreeUnderTheTruth) {
  int all_inliers = 0;
  for (std::uint64_t k = 0; k < 20; ++k) {
    const auto map = WithBranches(*IrregularRoom(verge::test::TestSeed(40 + k)), false, 60 + k);
    const auto points = ObserveWithLines(*map, kTruth, 8, 0.005, kLineSigmaRad, 80 + k);
    ASSERT_EQ(points.size(), 8u);
    const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CheckingLines());
    ASSERT_TRUE(r.ok) << "draw " << k << ": " << r.message;
    const PoseError e = PoseDifference(r.world_T_robot, kTruth);
    EXPECT_LT(e.translation_m, 0.01) << "draw " << k;
    EXPECT_LT(RadToDeg(e.rotation_rad), 0.5) << "draw " << k;
    if (r.inliers == 8) ++all_inliers;
  }
  // Each plane passes at 3.8 sigma of its noise alone (0.042 rad against 0.011): a point
  // with 2-3 lines fails by noise about once in 1000, a room of 8 once in 130.
  EXPECT_GE(all_inliers, 19);
}

// Where positions alone are ambiguous (the 0.5 m grid: every shift by the pitch puts the
// points on junctions) and the junctions' lines differ, the lines leave only the truth.
TEST(CoarseLines, LinesTellApartPosesThatPutThePointsOnJunctions) {
  const auto map = WithBranches(*GridRoom(), false, verge::test::TestSeed(41));
  const auto points = ObserveWithLines(*map, kTruth, 8, 0.003, kLineSigmaRad, 33);
  ASSERT_GE(points.size(), 6u);
  const CoarseResult without = AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{});
  EXPECT_TRUE(without.ambiguous) << without.message;
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CheckingLines());
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.inliers, static_cast<int>(points.size())) << r.message;
  const PoseError e = PoseDifference(r.world_T_robot, kTruth);
  EXPECT_LT(e.translation_m, 0.01);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.5);
}

// A periodic copy has the same lines: the grid whose junctions all have the same branches
// stays ambiguous, with the truth among the hypotheses listed.
TEST(CoarseLines, APeriodicStructureStaysAmbiguous) {
  const auto map = WithBranches(*GridRoom(), true, 0);
  const auto points = ObserveWithLines(*map, kTruth, 8, 0.003, kLineSigmaRad, 33);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CheckingLines());
  EXPECT_FALSE(r.ok) << r.message;
  ASSERT_TRUE(r.ambiguous) << r.message;
  int truth_found = 0;
  for (const CoarseHypothesis& h : r.hypotheses) {
    const PoseError e = PoseDifference(h.world_T_robot, kTruth);
    if (e.translation_m < 0.01 && RadToDeg(e.rotation_rad) < 0.5) ++truth_found;
  }
  EXPECT_EQ(truth_found, 1) << r.message;
}

// A point on a junction whose lines are not the junction's (its lines turned 30 deg about
// the vertical: another feature at that place) is no inlier; by distance alone it is.
TEST(CoarseLines, APointWhoseLinesAreNotTheJunctionsIsNoInlier) {
  const auto map = WithBranches(*IrregularRoom(verge::test::TestSeed(42)), false, 43);
  auto points = ObserveWithLines(*map, kTruth, 8, 0.003, 0.0, 44);
  ASSERT_EQ(points.size(), 8u);
  const Mat3 turn = Eigen::AngleAxisd(DegToRad(30), Vec3::UnitZ()).toRotationMatrix();
  for (CoarseLine& line : points[0].lines)
    for (Vec3& n : line.normal_in_robot) n = turn * n;
  EXPECT_EQ(AlignPoints(*map, points, kGuess, kGuessCovariance, CoarseOptions{}).inliers, 8);
  const CoarseResult r = AlignPoints(*map, points, kGuess, kGuessCovariance, CheckingLines());
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.inliers, 7) << r.message;
}

// A room that is its own image under a half turn about the vertical through the origin
// (every junction and its branches twice, the turned copies first in the map): the truth's
// twin explains the points and their lines as well. With a budget of one pose the search
// stops at the first association it meets, the twin's; the whole enumeration of one
// triple of the best hypothesis's inliers then finds the truth too, so the result is
// ambiguous with both listed, never the twin alone.
TEST(CoarseLines, ASymmetricTwinIsFoundPastTheBudget) {
  const auto half = WithBranches(*IrregularRoom(verge::test::TestSeed(45)), false, 46);
  const Mat3 turn = Eigen::AngleAxisd(kPi, Vec3::UnitZ()).toRotationMatrix();
  std::vector<MapJunction> js;
  const size_t n = half->junctions().size();
  for (const MapJunction& original : half->junctions()) {
    MapJunction j = original;
    j.p_in_world = turn * j.p_in_world;
    for (Vec3& b : j.branch_directions) b = turn * b;
    js.push_back(j);
  }
  for (const MapJunction& original : half->junctions()) {
    js.push_back(original);
    js.back().id = static_cast<int>(n) + original.id;
  }
  const FreeSpaceJunctionMap map(js);
  const auto points = ObserveWithLines(map, kTruth, 8, 0.003, kLineSigmaRad, 47);
  CoarseOptions o = CheckingLines();
  o.iterations = 1;
  const Mat6 wide = DiagonalCovariance(4.0, DegToRad(89));
  const CoarseResult r = AlignPoints(map, points, kGuess, wide, o);
  EXPECT_FALSE(r.ok) << r.message;
  ASSERT_TRUE(r.ambiguous) << r.message;
  Pose3 twin = kTruth;
  twin.linear() = turn * kTruth.linear();
  twin.translation() = turn * kTruth.translation();
  int truth_found = 0, twin_found = 0;
  for (const CoarseHypothesis& h : r.hypotheses) {
    const PoseError e = PoseDifference(h.world_T_robot, kTruth);
    const PoseError f = PoseDifference(h.world_T_robot, twin);
    truth_found += e.translation_m < 0.01 && RadToDeg(e.rotation_rad) < 0.5 ? 1 : 0;
    twin_found += f.translation_m < 0.01 && RadToDeg(f.rotation_rad) < 0.5 ? 1 : 0;
  }
  EXPECT_EQ(truth_found, 1) << r.message;
  EXPECT_EQ(twin_found, 1) << r.message;
}

// A hypothesis's covariance (CoarseHypothesis::covariance): the coarse sigmas without the
// line test; with it the largest inlier tolerance in translation (2 cm + 4 mm/m^2 r^2 at the
// farthest inlier) and that over the inliers' spread in rotation.
TEST(CoarseLines, AHypothesisCarriesWhatItsInliersAllow) {
  const auto map = WithBranches(*IrregularRoom(verge::test::TestSeed(48)), false, 49);
  const auto points = ObserveWithLines(*map, kTruth, 8, 0.003, kLineSigmaRad, 50);
  ASSERT_EQ(points.size(), 8u);
  const CoarseOptions plain;
  const CoarseResult a = AlignPoints(*map, points, kGuess, kGuessCovariance, plain);
  ASSERT_TRUE(a.ok) << a.message;
  EXPECT_TRUE(a.hypotheses[0].covariance.isApprox(
      DiagonalCovariance(plain.sigma_translation_m, plain.sigma_rotation_rad)));
  const CoarseResult b = AlignPoints(*map, points, kGuess, kGuessCovariance, CheckingLines());
  ASSERT_TRUE(b.ok) << b.message;
  ASSERT_EQ(b.inliers, 8);
  double farthest = 0.0;
  Vec3 centroid = Vec3::Zero();
  for (const CoarsePoint& p : points) {
    farthest = std::max(farthest, p.range_m);
    centroid += p.p_in_robot / 8.0;
  }
  double spread2 = 0.0;
  for (const CoarsePoint& p : points) spread2 += (p.p_in_robot - centroid).squaredNorm() / 8.0;
  const double tol = plain.inlier_base_m + plain.inlier_per_m2 * farthest * farthest;
  const Mat6& P = b.hypotheses[0].covariance;
  EXPECT_NEAR(std::sqrt(P(0, 0)), std::max(tol, plain.sigma_translation_m), 1e-12);
  EXPECT_NEAR(std::sqrt(P(5, 5)), std::max(tol / std::sqrt(spread2), plain.sigma_rotation_rad),
              1e-12);
}

TEST(Coarse, OptionsValidate) {
  CoarseOptions o;
  o.min_inliers = 2;
  EXPECT_THROW(o.Validate(), Error);
  o = CoarseOptions{};
  o.sigma_translation_m = 0;
  EXPECT_THROW(o.Validate(), Error);
  o = CoarseOptions{};
  o.max_hypotheses = 0;
  EXPECT_THROW(o.Validate(), Error);
  o = CoarseOptions{};
  o.min_explained_margin = 0;
  EXPECT_THROW(o.Validate(), Error);
  o = CoarseOptions{};
  o.min_explained_fraction = 1.5;
  EXPECT_THROW(o.Validate(), Error);
  o = CoarseOptions{};
  o.miss_alpha = 0;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("miss_alpha")));
  o = CoarseOptions{};
  o.line_sigmas = 0;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("line_sigmas")));
  EXPECT_NO_THROW(CoarseOptions{}.Validate());
}

}  // namespace
}  // namespace verge::localization
