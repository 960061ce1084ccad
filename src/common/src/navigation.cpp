#include "verge/common/navigation.hpp"

namespace verge {

Pose3 MapFromOdom(const Pose3& map_T_base_link, const Pose3& odom_T_base_link) {
  return map_T_base_link * odom_T_base_link.inverse();
}

std::array<double, 36> ToPoseWithCovarianceArray(const Mat6& covariance) {
  const Mat6 sym = 0.5 * (covariance + covariance.transpose());
  std::array<double, 36> out{};
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) out[6 * r + c] = sym(r, c);
  }
  return out;
}

Mat6 FromPoseWithCovarianceArray(const std::array<double, 36>& row_major) {
  Mat6 m;
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) m(r, c) = row_major[6 * r + c];
  }
  return 0.5 * (m + m.transpose());
}

Mat6 MapFromOdomCovariance(const Pose3& map_T_base_link, const Pose3& odom_T_base_link,
                           const Mat6& cov) {
  // map_T_odom = (R, t) * (Rb, tb) = (R Rb, R tb + t). Perturb (R, t) on the left:
  // (Exp(dr) R Rb, Exp(dr) R tb + t + dt) = left perturbation of map_T_odom with rotation dr
  // and translation dt + dr x (R tb) to first order. So J = [[I, -[R tb]x], [0, I]].
  const Pose3 base_link_T_odom = odom_T_base_link.inverse();
  const Vec3 lever = map_T_base_link.linear() * base_link_T_odom.translation();
  Mat6 J = Mat6::Identity();
  J.block<3, 3>(0, 3) = -Skew(lever);
  return J * cov * J.transpose();
}

}  // namespace verge
