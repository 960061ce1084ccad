#include "verge/simulation/geometric_head.hpp"

#include <algorithm>
#include <cmath>

#include "verge/common/error.hpp"

namespace verge::simulation {

using measurement::HeadCalibration;
using measurement::HeadSpec;
using measurement::HeadStatus;
using measurement::JointVector;
using measurement::ProfileTime;
using measurement::Side;
using measurement::StereoFrame;

GeometricHead::GeometricHead(HeadCalibration truth, HeadSpec spec, std::uint64_t seed,
                             double hard_stop_margin_rad, double settle_time_s)
    : truth_(std::move(truth)),
      kinematics_(truth_.geometry),
      spec_(std::move(spec)),
      rng_(seed),
      margin_(hard_stop_margin_rad),
      settle_s_(settle_time_s) {
  VERGE_THROW_IF(!(spec_.resolution_rad.array() > 0).all(),
                 "GeometricHead: encoder resolutions must be positive");
  VERGE_THROW_IF(!(margin_ >= 0), "GeometricHead: hard_stop_margin_rad must be >= 0");
  counts_.setZero();
  q_true_ = -truth_.geometry.joint_zero;
}

HeadStatus GeometricHead::MoveTo(const JointVector& target) {
  if (!AllFinite(target) || (target.array() < spec_.min_rad.array() - 1e-12).any() ||
      (target.array() > spec_.max_rad.array() + 1e-12).any()) {
    return HeadStatus::kJointLimit;
  }
  double t = 0;
  bool moved = false;
  for (int j = 0; j < 4; ++j) {
    const double res = spec_.resolution_rad[j];
    const long long c = std::llround(target[j] / res);
    if (c == counts_[j] && !at_stop_[j]) continue;
    const double q_new = c * res - truth_.geometry.joint_zero[j] + Uniform(rng_, -0.5, 0.5) * res;
    t = std::max(t,
                 ProfileTime(q_new - q_true_[j], spec_.max_velocity[j], spec_.max_acceleration[j]));
    q_true_[j] = q_new;
    counts_[j] = c;
    at_stop_[j] = false;
    moved = true;
  }
  if (moved) time_s_ += t + settle_s_;
  return HeadStatus::kOk;
}

JointVector GeometricHead::ReadEncoders() const {
  return counts_.cast<double>().cwiseProduct(spec_.resolution_rad);
}

HeadStatus GeometricHead::Grab(StereoFrame* frame) {
  ++frames_;
  time_s_ += spec_.frame_time_s;
  frame->left = Image();
  frame->right = Image();
  frame->encoders = ReadEncoders();
  frame->timestamp_s = time_s_;
  return HeadStatus::kOk;
}

HeadStatus GeometricHead::SeekHardStop(int joint, int direction, double* encoder_at_stop) {
  VERGE_THROW_IF(joint < 0 || joint > 3 || (direction != 1 && direction != -1),
                 "SeekHardStop: joint must be 0..3 and direction +-1");
  const double stop = direction * (spec_.max_rad[joint] + margin_);
  const double v = 0.1 * spec_.max_velocity[joint];
  time_s_ += std::abs(stop - q_true_[joint]) / v + settle_s_;
  q_true_[joint] = stop;
  counts_[joint] =
      std::llround((stop + truth_.geometry.joint_zero[joint]) / spec_.resolution_rad[joint]);
  at_stop_[joint] = true;
  *encoder_at_stop = counts_[joint] * spec_.resolution_rad[joint];
  return HeadStatus::kOk;
}

std::optional<Vec2> GeometricHead::TruePixel(const Vec3& p_in_head, Side side) const {
  const CameraIntrinsics& cam = side == Side::kLeft ? truth_.left : truth_.right;
  return cam.Project(HeadTCameraTrue(side).inverse() * p_in_head);
}

}  // namespace verge::simulation
