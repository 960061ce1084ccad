// Geometric fakes for the verging, calibration and photogrammetry tests: a head that moves
// true joints through the TRUE calibration (encoder quantisation with the shaft anywhere
// inside a count, limits, hard stops, motion time) but grabs no images, and detectors that
// project the truth with Gaussian noise.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "verge/common/random.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::measurement::test {

class FakeHead : public HeadDriver {
 public:
  FakeHead(HeadCalibration truth, std::uint64_t seed, double hard_stop_margin_rad = 0.03)
      : truth_(std::move(truth)), kin_(truth_.geometry), spec_(HeadSpec::EuroHead()),
        rng_(seed), margin_(hard_stop_margin_rad) {
    counts_.setZero();
    q_true_ = -truth_.geometry.joint_zero;
  }
  const HeadSpec& spec() const override { return spec_; }
  HeadStatus MoveTo(const JointVector& target) override {
    if ((target.array() < spec_.min_rad.array() - 1e-12).any() ||
        (target.array() > spec_.max_rad.array() + 1e-12).any()) {
      return HeadStatus::kJointLimit;
    }
    double t = 0;
    bool moved = false;
    for (int j = 0; j < 4; ++j) {
      const long long c = std::llround(target[j] / spec_.resolution_rad[j]);
      if (c == counts_[j] && !at_stop_[j]) continue;
      const double res = spec_.resolution_rad[j];
      const double q_new = c * res - truth_.geometry.joint_zero[j] + Uniform(rng_, -0.5, 0.5) * res;
      t = std::max(t, std::abs(q_new - q_true_[j]) / spec_.max_velocity[j]);
      q_true_[j] = q_new;
      counts_[j] = c;
      at_stop_[j] = false;
      moved = true;
    }
    if (moved) time_ += t + 0.02;
    return HeadStatus::kOk;
  }
  JointVector ReadEncoders() const override {
    return counts_.cast<double>().cwiseProduct(spec_.resolution_rad);
  }
  HeadStatus Grab(StereoFrame* frame) override {
    ++frames_;
    time_ += spec_.frame_time_s;
    frame->encoders = ReadEncoders();
    frame->timestamp_s = time_;
    return HeadStatus::kOk;
  }
  HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override {
    // Stops symmetric in TRUE angles, margin beyond the soft limit.
    const double stop = direction * (spec_.max_rad[joint] + margin_);
    q_true_[joint] = stop;
    counts_[joint] =
        std::llround((stop + truth_.geometry.joint_zero[joint]) / spec_.resolution_rad[joint]);
    at_stop_[joint] = true;
    time_ += 2.0;
    *encoder_at_stop = counts_[joint] * spec_.resolution_rad[joint];
    return HeadStatus::kOk;
  }
  double HeadTime() const override { return time_; }

  Pose3 HeadTCameraTrue(Side side) const { return kin_.HeadTCamera(q_true_, side); }
  std::optional<Vec2> TruePixel(const Vec3& p_in_head, Side side) const {
    const CameraIntrinsics& cam = side == Side::kLeft ? truth_.left : truth_.right;
    return cam.Project(HeadTCameraTrue(side).inverse() * p_in_head);
  }
  const JointVector& true_joints() const { return q_true_; }
  const HeadCalibration& truth() const { return truth_; }
  int frames() const { return frames_; }

 private:
  HeadCalibration truth_;
  HeadKinematics kin_;
  HeadSpec spec_;
  Rng rng_;
  double margin_;
  Eigen::Matrix<long long, 4, 1> counts_;
  bool at_stop_[4] = {false, false, false, false};
  JointVector q_true_;
  double time_ = 0;
  int frames_ = 0;
};

// The synthetic detector of a fixed point in the head frame through the fake's truth.
inline SyntheticDetector PointDetector(const FakeHead& head, const Vec3& p_in_head,
                                       double sigma_px, std::uint64_t seed) {
  return SyntheticDetector([&head, p_in_head](Side s) { return head.TruePixel(p_in_head, s); },
                           sigma_px, seed, head.truth().left.width, head.truth().left.height);
}

// Three crosses spaced `spacing` along head y through p_centre (head frame).
inline SyntheticCrossDetector CrossesDetector(const FakeHead& head, const Vec3& p_centre,
                                              double spacing, double sigma_px,
                                              std::uint64_t seed) {
  return SyntheticCrossDetector(
      [&head, p_centre, spacing](Side s) -> std::optional<std::array<Vec2, 3>> {
        std::array<Vec2, 3> px;
        // Increasing image x = decreasing head y for a forward-looking camera.
        for (int k = 0; k < 3; ++k) {
          const auto p = head.TruePixel(p_centre + Vec3(0, spacing * (1 - k), 0), s);
          if (!p) return std::nullopt;
          px[k] = *p;
        }
        return px;
      },
      sigma_px, seed);
}

}  // namespace verge::measurement::test
