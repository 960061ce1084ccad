// A HeadDriver without images, for Monte Carlo studies of the loop and for tests: true
// joints through the TRUE calibration, encoder quantisation (the shaft anywhere inside a
// count: a uniform offset of +-res/2 drawn for every joint that moves), soft limits
// (kJointLimit, nothing moves), hard stops symmetric in true angles `hard_stop_margin`
// beyond the soft limits, and head time from the velocity limits plus a settle time.
// Grab returns empty images with the encoders: pair it with SyntheticDetector /
// SyntheticCrossDetector, which project the truth. The simulated head (simulated_head.hpp)
// is the one that renders.
#pragma once

#include <array>
#include <optional>

#include "verge/common/random.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::simulation {

class GeometricHead : public measurement::HeadDriver {
 public:
  GeometricHead(measurement::HeadCalibration truth, measurement::HeadSpec spec, std::uint64_t seed,
                double hard_stop_margin_rad = 0.0349066, double settle_time_s = 0.02);

  const measurement::HeadSpec& spec() const override { return spec_; }
  measurement::HeadStatus MoveTo(const measurement::JointVector& target) override;
  measurement::JointVector ReadEncoders() const override;
  measurement::HeadStatus Grab(measurement::StereoFrame* frame) override;
  measurement::HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override;
  double HeadTime() const override { return time_s_; }

  // Ground truth.
  const measurement::HeadCalibration& truth() const { return truth_; }
  const measurement::JointVector& true_joints() const { return q_true_; }
  Pose3 HeadTCameraTrue(measurement::Side side) const {
    return kinematics_.HeadTCamera(q_true_, side);
  }
  // Pixel where the true camera sees p_in_head (true intrinsics, with distortion).
  std::optional<Vec2> TruePixel(const Vec3& p_in_head, measurement::Side side) const;
  int frames() const { return frames_; }

 private:
  measurement::HeadCalibration truth_;
  measurement::HeadKinematics kinematics_;
  measurement::HeadSpec spec_;
  Rng rng_;
  double margin_, settle_s_;
  Eigen::Matrix<long long, 4, 1> counts_;
  std::array<bool, 4> at_stop_{false, false, false, false};
  measurement::JointVector q_true_;
  double time_s_ = 0;
  int frames_ = 0;
};

}  // namespace verge::simulation
