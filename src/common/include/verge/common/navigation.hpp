// Navigation-stack conventions (ROS REP-103 axes, REP-105 frames) for a host that embeds
// verge: the CAD frame is `map`, the robot body is `base_link`, the odometry frame is `odom`.
//
//   map_T_base_link  the localisation result (world_T_robot in verge's names)
//   odom_T_base_link the host's odometry at the same instant
//   map_T_odom       the correction a localiser publishes: map_T_base_link * odom_T_base_link^-1
//
// Covariances (tangent.hpp): verge's solvers report the tangent covariance, over
// (dt, dtheta) with T = (Exp(dtheta) R, t + dt) in the parent frame;
// geometry_msgs/PoseWithCovariance carries the xyz_rpy covariance, over (x, y, z, roll,
// pitch, yaw). CovarianceXyzRpy converts the first to the second (the localiser's
// LocalizationSummary::covariance_xyzrpy is already converted).
#pragma once

#include <array>

#include "verge/common/geometry.hpp"
#include "verge/common/tangent.hpp"

namespace verge {

// map_T_odom = map_T_base_link * odom_T_base_link^-1.
Pose3 MapFromOdom(const Pose3& map_T_base_link, const Pose3& odom_T_base_link);

// The row-major 36 numbers of geometry_msgs/PoseWithCovariance::covariance from an
// xyz_rpy covariance (CovarianceXyzRpy, or LocalizationSummary::covariance_xyzrpy), and
// back; both symmetrise.
std::array<double, 36> ToPoseWithCovarianceArray(const Mat6& covariance);
Mat6 FromPoseWithCovarianceArray(const std::array<double, 36>& row_major);

// Tangent covariance of map_T_odom from the tangent covariance of map_T_base_link, treating
// odometry as exact.
// With map_T_odom = map_T_base_link * B (B = odom_T_base_link^-1 fixed), a perturbation
// (dt, dr) of map_T_base_link moves map_T_odom by (dt - [l]x dr, dr), l = R_map_base * t_B:
// J = [[I, -[l]x], [0, I]] and the result is J * cov * J^T (first order).
Mat6 MapFromOdomCovariance(const Pose3& map_T_base_link, const Pose3& odom_T_base_link,
                           const Mat6& map_T_base_link_covariance);

}  // namespace verge
