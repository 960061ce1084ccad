#include "verge/simulation/simulated_head.hpp"

#include <cmath>
#include <thread>

#include "verge/common/error.hpp"

namespace verge::simulation {

using measurement::HeadSpec;
using measurement::HeadStatus;
using measurement::JointVector;
using measurement::ProfileTime;
using measurement::Side;
using measurement::StereoFrame;

namespace {
// Rng streams of a scene seed.
constexpr std::uint64_t kMotionStream = 1;
constexpr std::uint64_t kFrameStreamBase = 1000;
}  // namespace

SimulatedHead::SimulatedHead(std::shared_ptr<const cad::TriangleMesh> mesh, const Scene& scene)
    : scene_(scene),
      truth_kinematics_(scene.truth.geometry),
      renderer_(std::move(mesh), scene.render),
      world_T_robot_(scene.world_T_robot),
      motion_rng_(DeriveSeed(scene.seed, kMotionStream)) {
  scene_.Validate();
  // Power-up at encoder count zero; the shaft is somewhere inside that count.
  counts_.setZero();
  for (int j = 0; j < 4; ++j) {
    const double res = scene_.spec.resolution_rad[j];
    q_true_[j] = -scene_.truth.geometry.joint_zero[j] + Uniform(motion_rng_, -0.5 * res, 0.5 * res);
  }
}

void SimulatedHead::SetTargets(std::vector<PlanarTarget> targets) {
  for (size_t k = 0; k < targets.size(); ++k) targets[k].Validate("target " + std::to_string(k));
  targets_ = std::move(targets);
}

Pose3 SimulatedHead::WorldTCamera(Side side) const {
  return world_T_robot_ * scene_.truth.robot_T_head * truth_kinematics_.HeadTCamera(q_true_, side);
}

void SimulatedHead::SetTrueJointAnglesForTest(const JointVector& q_true) { q_true_ = q_true; }

HeadStatus SimulatedHead::MoveTo(const JointVector& target) {
  const HeadSpec& s = scene_.spec;
  for (int j = 0; j < 4; ++j) {
    if (!std::isfinite(target[j]) || target[j] < s.min_rad[j] || target[j] > s.max_rad[j]) {
      return HeadStatus::kJointLimit;
    }
  }
  // Draw four offsets every move so that the stream does not depend on which joints moved.
  double offsets[4];
  for (int j = 0; j < 4; ++j) offsets[j] = Uniform(motion_rng_, -0.5, 0.5);
  double duration = 0.0;
  for (int j = 0; j < 4; ++j) {
    const double res = s.resolution_rad[j];
    const auto count = static_cast<long long>(std::llround(target[j] / res));
    if (count == counts_[j]) continue;  // the motor is already inside that count
    const double q_new = count * res - scene_.truth.geometry.joint_zero[j] + offsets[j] * res;
    duration = std::max(duration,
                        ProfileTime(q_new - q_true_[j], s.max_velocity[j], s.max_acceleration[j]));
    counts_[j] = count;
    q_true_[j] = q_new;
  }
  if (duration > 0) head_time_s_ += duration + scene_.mechanics.settle_time_s;
  return HeadStatus::kOk;
}

JointVector SimulatedHead::ReadEncoders() const {
  JointVector e;
  for (int j = 0; j < 4; ++j)
    e[j] = static_cast<double>(counts_[j]) * scene_.spec.resolution_rad[j];
  return e;
}

HeadStatus SimulatedHead::Grab(StereoFrame* frame) {
  if (frame == nullptr) return HeadStatus::kFault;
  const std::uint64_t frame_seed = DeriveSeed(scene_.seed, kFrameStreamBase + frame_counter_);
  ++frame_counter_;
  const Pose3 world_T_left = WorldTCamera(Side::kLeft);
  const Pose3 world_T_right = WorldTCamera(Side::kRight);
  Rng rng_left(DeriveSeed(frame_seed, 0)), rng_right(DeriveSeed(frame_seed, 1));
  // The two cameras are independent: render the right one on a second thread.
  std::exception_ptr right_error;
  std::thread right([&] {
    try {
      frame->right = renderer_.Render(scene_.truth.right, world_T_right, &rng_right, targets_);
    } catch (...) {
      right_error = std::current_exception();
    }
  });
  try {
    frame->left = renderer_.Render(scene_.truth.left, world_T_left, &rng_left, targets_);
  } catch (...) {
    right.join();
    throw;
  }
  right.join();
  if (right_error) std::rethrow_exception(right_error);
  head_time_s_ += scene_.spec.frame_time_s;
  frame->timestamp_s = head_time_s_;
  frame->encoders = ReadEncoders();
  return HeadStatus::kOk;
}

HeadStatus SimulatedHead::SeekHardStop(int joint, int direction, double* encoder_at_stop) {
  if (joint < 0 || joint > 3 || (direction != 1 && direction != -1)) return HeadStatus::kFault;
  const HeadSpec& s = scene_.spec;
  const double res = s.resolution_rad[joint];
  const double zero = scene_.truth.geometry.joint_zero[joint];
  // Hard stops symmetric in TRUE angles, margin beyond the soft limits (taken as symmetric
  // about the mechanical centre): the encoder midpoint of the two stops is joint_zero.
  const double half_range = 0.5 * (s.max_rad[joint] - s.min_rad[joint]);
  const double centre = 0.5 * (s.max_rad[joint] + s.min_rad[joint]);
  const double q_stop = centre + direction * (half_range + scene_.mechanics.hard_stop_margin_rad);
  const double v = scene_.mechanics.seek_velocity_fraction * s.max_velocity[joint];
  head_time_s_ += ProfileTime(q_stop - q_true_[joint], v, s.max_acceleration[joint]) +
                  scene_.mechanics.settle_time_s;
  q_true_[joint] = q_stop;
  // The encoder counts the shaft position: the count the stop lies in.
  counts_[joint] = static_cast<long long>(std::llround((q_stop + zero) / res));
  if (encoder_at_stop) *encoder_at_stop = static_cast<double>(counts_[joint]) * res;
  return HeadStatus::kOk;
}

}  // namespace verge::simulation
