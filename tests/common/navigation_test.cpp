#include "verge/common/navigation.hpp"

#include "support/test_support.hpp"
#include "verge/common/random.hpp"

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
    const Pose3 mo = MapFromOdom(PerturbPose(map_T_base, d), odom_T_base);
    Vec6 e;
    e.head<3>() = mo.translation() - nominal.translation();
    e.tail<3>() = LogSO3(mo.linear() * nominal.linear().transpose());
    sample += e * e.transpose() / n;
  }
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(sample(k, k), predicted(k, k), 0.05 * predicted(k, k)) << k;
  }
}

}  // namespace
}  // namespace verge
