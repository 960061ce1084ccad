// Tangent-space helpers for poses: the world-frame perturbation (dt, dtheta) every
// estimator in verge uses, and covariances over it.
#pragma once

#include "verge/common/geometry.hpp"

namespace verge {

// Tangent of a pose, world frame: (dt_x, dt_y, dt_z, dtheta_x, dtheta_y, dtheta_z), metres
// and radians, pose = (Exp(dtheta) * R, t + dt). TangentBetween(a, b) is the delta with
// PoseFromTangent(a, delta) == b.
Pose3 PoseFromTangent(const Pose3& pose, const Vec6& delta);
Vec6 TangentBetween(const Pose3& from, const Pose3& to);

// The two 6x6 pose covariances verge hands out, named for what they are:
//  * tangent: over (dt, dtheta) above, the rotation a small rotation about the world's fixed
//    axes applied on the left. Every solver and filter in verge works in it
//    (LocalizationSummary::covariance).
//  * xyz_rpy: over (x, y, z, roll, pitch, yaw) of the REP-103 Euler angles,
//    R = Rz(yaw) Ry(pitch) Rx(roll): what robot_localization and AMCL read from (and write
//    into) geometry_msgs/PoseWithCovariance::covariance (LocalizationSummary::
//    covariance_xyzrpy, /initialpose).
// The translation blocks are the same; the rotation blocks agree only at yaw = pitch = 0
// (at yaw 90 deg a rotation about the world's X axis is a pitch, not a roll).
//
// d(x, y, z, roll, pitch, yaw) / d(tangent) at `world_T_robot`, first order:
// d(rpy) = E(rpy)^-1 dtheta, with dtheta = E(rpy) d(rpy) the world-frame angular increment of
// an Euler-angle increment. Precondition: |pitch| < 89.9 deg (roll and yaw are undefined at
// +-90 deg); throws verge::Error otherwise.
Mat6 XyzRpyFromTangentJacobian(const Pose3& world_T_robot);
// tangent covariance -> xyz_rpy covariance (J P J^T, symmetrised), and the inverse map.
// CovarianceXyzRpy does not throw: at |pitch| > 89.9 deg every entry but the translation
// block is +inf. TangentCovarianceFromXyzRpy throws there.
Mat6 CovarianceXyzRpy(const Pose3& world_T_robot, const Mat6& tangent_covariance);
Mat6 TangentCovarianceFromXyzRpy(const Pose3& world_T_robot, const Mat6& xyz_rpy_covariance);

}  // namespace verge
