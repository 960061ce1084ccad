// Geometry conventions, stated once for the whole project.
//
// * Right-handed frames, metres, radians.
// * Bodies follow ROS REP-103: x forward, y left, z up. Camera optical frames follow
//   OpenCV: z forward (optical axis), x right, y down.
// * A pose a_T_b maps points in frame b to frame a: p_in_a = a_T_b * p_in_b. Names say the
//   frames: world_T_robot, robot_T_head, head_T_cam_left. The CAD file's frame is the world.
// * Rotations in text are roll, pitch, yaw (degrees at the edges) with
//   R = Rz(yaw) * Ry(pitch) * Rx(roll), as in REP-103. Quaternions are Eigen's (w, x, y, z)
//   internally and written as qx qy qz qw in TUM files.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

namespace verge {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
// A rigid transform a_T_b (rotation and translation only).
using Pose3 = Eigen::Isometry3d;

// R = Rz(yaw) * Ry(pitch) * Rx(roll); angles in radians.
Mat3 RotationFromRpy(double roll, double pitch, double yaw);
// Inverse of RotationFromRpy: (roll, pitch, yaw) in radians, pitch in [-pi/2, pi/2].
Vec3 RpyFromRotation(const Mat3& R);

// Pose from translation (m) and roll, pitch, yaw (rad).
Pose3 PoseFromXyzRpy(const Vec3& xyz, const Vec3& rpy);
// (x, y, z, roll, pitch, yaw), metres and radians.
Vec6 XyzRpyFromPose(const Pose3& pose);
Pose3 PoseFromTranslationQuaternion(const Vec3& t, const Eigen::Quaterniond& q);

// Parses a pose given on a command line or in a file. Accepted forms, comma or space
// separated:
//   "x,y,z,roll,pitch,yaw"      metres and degrees (6 numbers)
//   "x,y,z,qx,qy,qz,qw"         metres and a unit quaternion (7 numbers, TUM order)
// Throws verge::Error naming `what` (e.g. "--pose") when the text is not one of these,
// has non-finite numbers, or a quaternion far from unit norm.
Pose3 ParsePose(const std::string& text, const std::string& what = "pose");
// "x,y,z,roll,pitch,yaw" in metres and degrees, the first form ParsePose reads.
std::string FormatPose(const Pose3& pose, int precision = 6);

// world_T_cam of a camera (optical frame: z forward, x right, y down) at `eye` looking at
// `target`, image up as close to world +z as possible (world +y when looking straight up
// or down). Throws verge::Error when target and eye coincide.
Pose3 CameraLookingAt(const Vec3& eye, const Vec3& target);

// Angle (rad) of the rotation a^-1 * b, in [0, pi].
double RotationAngleBetween(const Mat3& a, const Mat3& b);
// Translation distance (m) and rotation angle (rad) between two poses.
struct PoseError {
  double translation_m = 0.0;
  double rotation_rad = 0.0;
};
PoseError PoseDifference(const Pose3& estimate, const Pose3& truth);

// Skew-symmetric matrix of v: Skew(v) * w == v.cross(w).
Mat3 Skew(const Vec3& v);
// so(3) exponential (rotation vector -> rotation matrix) and logarithm.
Mat3 ExpSO3(const Vec3& omega);
Vec3 LogSO3(const Mat3& R);

// True when every coefficient is finite.
template <typename Derived>
bool AllFinite(const Eigen::MatrixBase<Derived>& m) {
  return ((m.array() - m.array()).array() == (m.array() - m.array()).array()).all();
}

}  // namespace verge
