// What a measurement of a junction hands to the localisation solver. Both the verging
// method and the photogrammetry baseline produce these, so the methods meet the solver
// on equal terms.
#pragma once

#include <string>

#include "verge/common/geometry.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::measurement {

// A junction seen by both cameras from one head configuration: its undistorted normalised
// coordinates in each camera (zero for a converged verging fixation up to the residual
// error of the last image), with the covariance of those four numbers including the
// effect of encoder quantisation and centring noise. The solver predicts them from the
// robot pose through the head kinematics at `encoders`.
struct BearingObservation {
  int junction_id = -1;
  JointVector encoders = JointVector::Zero();  // encoder readings (rad)
  Vec4 xn = Vec4::Zero();                      // (xl, yl, xr, yr)
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity();
  std::string method;  // "verging" or "photogrammetry"
  // Shots taken without moving the vergence joints share their true angles inside the
  // encoder count: an error common to all of them, which `covariance` must not hold. Shots
  // with the same group id >= 0 share one unknown offset of (verge_left, verge_right) with
  // this sigma (rad, 1 sigma: resolution / sqrt(12)); the pose solver estimates it with
  // the pose. -1: no shared offset (the vergence moved for this shot, as when verging).
  int vergence_group = -1;
  Eigen::Vector2d vergence_group_sigma_rad = Eigen::Vector2d::Zero();
};

// A junction as a 3D point in the head frame with its covariance (formula (1) of the
// paper, or a triangulation).
struct PointObservation {
  int junction_id = -1;
  Vec3 p_in_head = Vec3::Zero();
  Mat3 covariance = Mat3::Identity();
  std::string method;
};

}  // namespace verge::measurement
