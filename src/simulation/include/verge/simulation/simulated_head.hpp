// The simulated Euro-Head behind the HeadDriver interface (paper section II):
//  * Encoder quantisation: MoveTo rounds the target to encoder counts; the motor's true
//    angle is counts * resolution - joint_zero plus a uniform offset in +-resolution/2 drawn
//    (seeded) for each joint that moves: the encoder cannot tell where inside a count the
//    shaft is. A joint commanded to its current count does not move.
//  * Joint limits: a target outside [min_rad, max_rad] (encoder angles) is kJointLimit and
//    nothing moves. Mechanical hard stops sit hard_stop_margin beyond the soft limits,
//    symmetric in TRUE angles, so that the encoder midpoint of the two stops is joint_zero
//    (section II.B).
//  * Motion time: trapezoidal (or triangular, when the velocity limit is not reached)
//    profile per joint from Table 1's velocity and acceleration; the joints move together,
//    the move takes the slowest joint's time plus the settle time. Grab adds frame_time_s.
//  * Grab renders both cameras with the TRUE calibration (mount misalignment, focal
//    mismatch, principal offset, distortion) at the true joint angles, from
//    world_T_robot * robot_T_head; noise comes from an Rng derived from (seed, frame
//    counter, camera), so the same seed and call sequence give bit-identical images.
// Thread safety: one thread at a time (as every HeadDriver).
#pragma once

#include <memory>
#include <vector>

#include "verge/cad/mesh.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/random.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/simulation/renderer.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::simulation {

class SimulatedHead : public measurement::HeadDriver {
 public:
  // Renders `mesh` (world frame, metres). Throws verge::Error on an invalid scene.
  SimulatedHead(std::shared_ptr<const cad::TriangleMesh> mesh, const Scene& scene);
  // Renders the model's mesh (the model is kept alive).
  SimulatedHead(std::shared_ptr<const cad::Model> model, const Scene& scene)
      : SimulatedHead(std::shared_ptr<const cad::TriangleMesh>(model, &model->mesh()), scene) {}

  // Ground truth, not part of HeadDriver.
  void SetRobotPose(const Pose3& world_T_robot) { world_T_robot_ = world_T_robot; }
  const Pose3& robot_pose() const { return world_T_robot_; }
  void SetTargets(std::vector<PlanarTarget> targets);  // calibration targets in the world
  const std::vector<PlanarTarget>& targets() const { return targets_; }
  const Scene& scene() const { return scene_; }
  const Renderer& renderer() const { return renderer_; }
  measurement::JointVector TrueJointAngles() const { return q_true_; }  // for tests/benchmarks only
  // True camera poses in the world at the current true joint angles.
  Pose3 WorldTCamera(measurement::Side side) const;
  // Moves the true joints directly (bypasses the encoders and time): tests only.
  void SetTrueJointAnglesForTest(const measurement::JointVector& q_true);
  int frames_grabbed() const { return frame_counter_; }

  // HeadDriver.
  const measurement::HeadSpec& spec() const override { return scene_.spec; }
  measurement::HeadStatus MoveTo(const measurement::JointVector& target) override;
  measurement::JointVector ReadEncoders() const override;
  measurement::HeadStatus Grab(measurement::StereoFrame* frame) override;
  measurement::HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override;
  double HeadTime() const override { return head_time_s_; }

  // Duration of a point-to-point move: measurement::ProfileTime.
  static double ProfileTime(double distance_rad, double v, double a) {
    return measurement::ProfileTime(distance_rad, v, a);
  }

 private:
  Scene scene_;
  measurement::HeadKinematics truth_kinematics_;
  Renderer renderer_;
  std::vector<PlanarTarget> targets_;
  Pose3 world_T_robot_;
  Eigen::Matrix<long long, 4, 1> counts_;  // commanded encoder counts
  measurement::JointVector q_true_;
  Rng motion_rng_;
  int frame_counter_ = 0;
  double head_time_s_ = 0.0;
};

}  // namespace verge::simulation
