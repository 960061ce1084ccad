#include "verge/common/navigation.hpp"

#include <cmath>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"

namespace verge {
namespace {

TEST(Navigation, MapFromOdomComposes) {
  const Pose3 map_T_base = PoseFromXyzRpy({1, 2, 0}, {0, 0, 0.5});
  const Pose3 odom_T_base = PoseFromXyzRpy({0.3, -0.1, 0}, {0, 0, 0.2});
  const Pose3 map_T_odom = MapFromOdom(map_T_base, odom_T_base);
  EXPECT_THAT(Pose3(map_T_odom * odom_T_base),
              test::IsNearPose(map_T_base, std::make_pair(1e-12, 1e-12)));
}

TEST(Navigation, CovarianceArrayIsRowMajor) {
  Mat6 c = Mat6::Zero();
  c(0, 5) = c(5, 0) = 0.25;
  c(2, 2) = 4;
  const auto a = ToPoseWithCovarianceArray(c);
  EXPECT_EQ(a[5], 0.25);   // row x, column yaw
  EXPECT_EQ(a[30], 0.25);  // row yaw, column x
  EXPECT_EQ(a[14], 4.0);   // z, z
  EXPECT_EQ(FromPoseWithCovarianceArray(a), c);
}

TEST(Navigation, MapFromOdomCovarianceMatchesMonteCarlo) {
  // Propagate samples of map_T_base_link through MapFromOdom and compare the sample
  // covariance with the linearised one; 20000 samples give ~1 % relative noise, and the
  // perturbations (1 cm, 0.01 rad) keep linearisation errors below that.
  const Pose3 map_T_base = PoseFromXyzRpy({1, 2, 0.1}, {0.02, -0.01, 0.7});
  const Pose3 odom_T_base = PoseFromXyzRpy({2.5, -1.0, 0}, {0, 0, -0.4});
  Vec6 sigma;
  sigma << 0.01, 0.02, 0.005, 0.004, 0.003, 0.01;
  const Mat6 cov = sigma.cwiseAbs2().asDiagonal();
  const Mat6 predicted = MapFromOdomCovariance(map_T_base, odom_T_base, cov);
  const Pose3 nominal = MapFromOdom(map_T_base, odom_T_base);
  Rng rng(test::TestSeed(5));
  const int n = 20000;
  Mat6 sample = Mat6::Zero();
  for (int i = 0; i < n; ++i) {
    Vec6 d;
    for (int k = 0; k < 6; ++k) d[k] = sigma[k] * StandardNormal(rng);
    const Pose3 mo = MapFromOdom(PoseFromTangent(map_T_base, d), odom_T_base);
    Vec6 e;
    e.head<3>() = mo.translation() - nominal.translation();
    e.tail<3>() = LogSO3(mo.linear() * nominal.linear().transpose());
    sample += e * e.transpose() / n;
  }
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(sample(k, k), predicted(k, k), 0.05 * predicted(k, k)) << k;
  }
}

Pose3 Pose(double x, double y, double z, double r_deg, double p_deg, double y_deg) {
  return PoseFromXyzRpy(Vec3(x, y, z), Vec3(r_deg, p_deg, y_deg) * kPi / 180.0);
}

// Numerical d(xyz_rpy)/d(tangent): central differences of XyzRpyFromPose(PoseFromTangent).
Mat6 NumericalJacobian(const Pose3& pose) {
  Mat6 j;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Vec6 d = Vec6::Zero();
    d[k] = h;
    Vec6 diff =
        XyzRpyFromPose(PoseFromTangent(pose, d)) - XyzRpyFromPose(PoseFromTangent(pose, -d));
    for (int a = 3; a < 6; ++a) diff[a] = std::remainder(diff[a], 2.0 * kPi);
    j.col(k) = diff / (2.0 * h);
  }
  return j;
}

TEST(TangentCovariance, JacobianMatchesFiniteDifferencesAtNonIdentityPoses) {
  // Central differences with h = 1e-6 are exact to ~1e-9; 1e-6 leaves room for rounding.
  for (const Pose3& pose : {Pose(0.3, -1.2, 0.1, 10, -25, 70), Pose(-2, 4, 0, -30, 40, -150),
                            Pose(0, 0, 0, 5, 60, 100)}) {
    const Mat6 analytic = XyzRpyFromTangentJacobian(pose);
    const Mat6 numeric = NumericalJacobian(pose);
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-6) << analytic << "\n\n" << numeric;
  }
}

TEST(TangentCovariance, WorldXRotationOfAYawedRobotIsPitch) {
  // A robot yawed 90 deg: a small rotation about the map's X axis is a pitch of the opposite
  // sign (Exp(a e_x) Rz(90) = Rz(90) Ry(-a)), not a roll. The two layouts differ.
  const Pose3 pose = Pose(1, 2, 0, 0, 0, 90);
  Mat6 tangent = Mat6::Identity() * 1e-4;
  tangent(3, 3) = 0.01;  // world-X rotation, sigma 0.1 rad
  const Mat6 rpy = CovarianceXyzRpy(pose, tangent);
  EXPECT_NEAR(rpy(3, 3), 1e-4, 1e-12);  // roll
  EXPECT_NEAR(rpy(4, 4), 0.01, 1e-12);  // pitch
  EXPECT_NEAR(rpy(5, 5), 1e-4, 1e-12);
  EXPECT_NEAR((rpy.topLeftCorner<3, 3>().trace()), 3e-4, 1e-15);
}

TEST(TangentCovariance, RoundTripsAndDiffersFromTheTangentAtNonIdentityPoses) {
  Mat6 a;  // a fixed, full matrix (no random draw)
  for (int k = 0; k < 36; ++k) a(k / 6, k % 6) = std::sin(1.0 + 0.7 * k);
  const Mat6 tangent = a * a.transpose() + Mat6::Identity() * 0.1;
  for (const Pose3& pose : {Pose(0.3, -1.2, 0.1, 10, -25, 70), Pose(-2, 4, 0, -30, 40, -150)}) {
    const Mat6 rpy = CovarianceXyzRpy(pose, tangent);
    EXPECT_LT((TangentCovarianceFromXyzRpy(pose, rpy) - tangent).cwiseAbs().maxCoeff(), 1e-9);
    // And they differ from the tangent itself away from yaw = pitch = 0.
    EXPECT_GT((rpy - tangent).cwiseAbs().maxCoeff(), 1e-2);
    const std::array<double, 36> row = ToPoseWithCovarianceArray(rpy);
    EXPECT_DOUBLE_EQ(row[3 * 6 + 5], rpy(3, 5));
    EXPECT_LT((FromPoseWithCovarianceArray(row) - rpy).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(TangentCovariance, PitchAtNinetyDegreesIsRefusedOrInfinite) {
  const Pose3 vertical = Pose(1, 2, 3, 0, 90, 0);
  EXPECT_THROW(XyzRpyFromTangentJacobian(vertical), Error);
  EXPECT_THROW(TangentCovarianceFromXyzRpy(vertical, Mat6::Identity()), Error);
  // The localiser's summary never throws: roll and yaw are undefined, the position is not.
  const Mat6 rpy = CovarianceXyzRpy(vertical, Mat6::Identity() * 4.0);
  EXPECT_EQ(rpy(0, 0), 4.0);
  EXPECT_EQ(rpy(2, 2), 4.0);
  EXPECT_TRUE(std::isinf(rpy(3, 3)));
  EXPECT_TRUE(std::isinf(rpy(0, 5)));
}

}  // namespace
}  // namespace verge
