#include "verge/localization/noise_model.hpp"

#include <algorithm>
#include <cmath>

namespace verge::localization {

Eigen::Matrix4d BearingCovariance(const measurement::HeadKinematics& kinematics,
                                  const measurement::JointVector& q, const Vec3& p_in_head,
                                  const measurement::JointVector& resolution_rad,
                                  double centring_sigma) {
  Eigen::Matrix4d d_dq;
  kinematics.Residual(q, p_in_head, &d_dq, nullptr);
  const Eigen::Vector4d var = resolution_rad.array().square() / 12.0;
  Eigen::Matrix4d cov = d_dq * var.asDiagonal() * d_dq.transpose();
  cov.diagonal().array() += centring_sigma * centring_sigma;
  return 0.5 * (cov + cov.transpose());
}

double MotionTime(const measurement::JointVector& from, const measurement::JointVector& to,
                  const measurement::HeadSpec& spec) {
  double t = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double d = std::abs(to[i] - from[i]);
    const double v = spec.max_velocity[i];
    const double a = spec.max_acceleration[i];
    if (!(v > 0) || !(a > 0)) continue;
    const double ti = d <= v * v / a ? 2.0 * std::sqrt(d / a) : d / v + v / a;
    t = std::max(t, ti);
  }
  return t;
}

}  // namespace verge::localization
