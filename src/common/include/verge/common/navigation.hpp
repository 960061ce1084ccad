// Navigation-stack conventions (ROS REP-103 axes, REP-105 frames) for a host that embeds
// verge: the CAD frame is `map`, the robot body is `base_link`, the odometry frame is `odom`.
//
//   map_T_base_link  the localisation result (world_T_robot in verge's names)
//   odom_T_base_link the host's odometry at the same instant
//   map_T_odom       the correction a localiser publishes: map_T_base_link * odom_T_base_link^-1
//
// Covariances: verge's solvers report a 6x6 covariance of a pose over the tangent vector
// (dx, dy, dz, droll, dpitch, dyaw) with the translation perturbed in the parent frame and
// the rotation as small roll/pitch/yaw about the parent's fixed axes applied on the left:
//   T = (Exp([dr]) * R, t + dt).
// This is the layout of geometry_msgs/PoseWithCovariance: row-major 6x6 over
// (x, y, z, rotation about X, rotation about Y, rotation about Z), in the parent frame.
#pragma once

#include <array>

#include "verge/common/geometry.hpp"

namespace verge {

// map_T_odom = map_T_base_link * odom_T_base_link^-1.
Pose3 MapFromOdom(const Pose3& map_T_base_link, const Pose3& odom_T_base_link);

// Row-major 36 numbers of geometry_msgs/PoseWithCovariance::covariance from a 6x6
// covariance in verge's layout (identical layout; this fixes the ordering and symmetry).
std::array<double, 36> ToPoseWithCovarianceArray(const Mat6& covariance);
Mat6 FromPoseWithCovarianceArray(const std::array<double, 36>& row_major);

// Covariance of map_T_odom from that of map_T_base_link, treating odometry as exact.
// With map_T_odom = map_T_base_link * B (B = odom_T_base_link^-1 fixed), a perturbation
// (dt, dr) of map_T_base_link moves map_T_odom by (dt - [l]x dr, dr), l = R_map_base * t_B:
// J = [[I, -[l]x], [0, I]] and the result is J * cov * J^T (first order).
Mat6 MapFromOdomCovariance(const Pose3& map_T_base_link, const Pose3& odom_T_base_link,
                           const Mat6& map_T_base_link_covariance);

// Applies a tangent perturbation in verge's covariance layout: (Exp(dr) R, t + dt).
Pose3 PerturbPose(const Pose3& pose, const Vec6& delta);

}  // namespace verge
