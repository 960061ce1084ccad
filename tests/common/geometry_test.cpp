#include "verge/common/geometry.hpp"

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"

namespace verge {
namespace {

constexpr double kTol = 1e-12;

TEST(Geometry, RpyRoundTrip) {
  Rng rng(test::TestSeed(7));
  for (int i = 0; i < 200; ++i) {
    const Vec3 rpy(Uniform(rng, -3, 3), Uniform(rng, -1.5, 1.5), Uniform(rng, -3, 3));
    const Mat3 R = RotationFromRpy(rpy.x(), rpy.y(), rpy.z());
    const Vec3 back = RpyFromRotation(R);
    EXPECT_LT((RotationFromRpy(back.x(), back.y(), back.z()) - R).norm(), 1e-9);
  }
}

TEST(Geometry, YawTurnsXTowardsY) {
  const Mat3 R = RotationFromRpy(0, 0, DegToRad(90));
  EXPECT_THAT(Vec3(R * Vec3::UnitX()), test::IsNearVector(Vec3::UnitY(), kTol));
}

TEST(Geometry, ParsePoseEulerDegrees) {
  const Pose3 p = ParsePose("1,2,3,0,0,90");
  EXPECT_THAT(p.translation(), test::IsNearVector(Vec3(1, 2, 3), kTol));
  EXPECT_THAT(Vec3(p.linear() * Vec3::UnitX()), test::IsNearVector(Vec3::UnitY(), 1e-12));
}

TEST(Geometry, ParsePoseQuaternionTumOrder) {
  const double s = std::sqrt(0.5);
  const Pose3 p = ParsePose("0 0 0 0 0 " + std::to_string(s) + " " + std::to_string(s));
  EXPECT_NEAR(RadToDeg(XyzRpyFromPose(p)[5]), 90.0, 1e-4);
}

TEST(Geometry, ParsePoseRejectsBadText) {
  EXPECT_THROW(ParsePose("1,2,3"), Error);
  EXPECT_THROW(ParsePose("1,2,x,0,0,0"), Error);
  EXPECT_THROW(ParsePose("1,2,3,0,0,0,5"), Error);  // not a unit quaternion
  EXPECT_THROW(ParsePose("nan,0,0,0,0,0"), Error);
  try {
    ParsePose("a", "--pose");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("--pose"));
  }
}

TEST(Geometry, FormatPoseRoundTrip) {
  const Pose3 p = PoseFromXyzRpy({0.5, -1.25, 2}, {0.1, -0.2, 0.3});
  EXPECT_THAT(ParsePose(FormatPose(p, 12)), test::IsNearPose(p, std::make_pair(1e-9, 1e-9)));
}

TEST(Geometry, ExpLogSO3) {
  const Vec3 w(0.3, -0.2, 0.5);
  EXPECT_THAT(LogSO3(ExpSO3(w)), test::IsNearVector(w, 1e-12));
}

TEST(Random, SameSeedSameStream) {
  Rng a(42), b(42);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(StandardNormal(a), StandardNormal(b));
  EXPECT_NE(DeriveSeed(1, 0), DeriveSeed(1, 1));
}

TEST(Random, NormalMoments) {
  Rng rng(3);
  double s = 0, s2 = 0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double x = StandardNormal(rng);
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.02);    // 5 sigma of the mean is 0.016
  EXPECT_NEAR(s2 / n, 1.0, 0.025);  // 5 sigma of the variance is 0.022
}

}  // namespace
}  // namespace verge
