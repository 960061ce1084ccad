#include "verge/common/geometry.hpp"

#include "verge/common/tangent.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge {

Mat3 RotationFromRpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
          Eigen::AngleAxisd(roll, Vec3::UnitX()))
      .toRotationMatrix();
}

Vec3 RpyFromRotation(const Mat3& R) {
  const double pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  double roll, yaw;
  if (std::abs(std::cos(pitch)) > 1e-9) {
    roll = std::atan2(R(2, 1), R(2, 2));
    yaw = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock: put everything in yaw
    roll = 0.0;
    yaw = std::atan2(-R(0, 1), R(1, 1));
  }
  return {roll, pitch, yaw};
}

Pose3 PoseFromXyzRpy(const Vec3& xyz, const Vec3& rpy) {
  Pose3 pose = Pose3::Identity();
  pose.linear() = RotationFromRpy(rpy.x(), rpy.y(), rpy.z());
  pose.translation() = xyz;
  return pose;
}

Vec6 XyzRpyFromPose(const Pose3& pose) {
  Vec6 v;
  v.head<3>() = pose.translation();
  v.tail<3>() = RpyFromRotation(pose.linear());
  return v;
}

Pose3 PoseFromTranslationQuaternion(const Vec3& t, const Eigen::Quaterniond& q) {
  Pose3 pose = Pose3::Identity();
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = t;
  return pose;
}

Pose3 ParsePose(const std::string& text, const std::string& what) {
  std::string s = text;
  for (char& c : s) {
    if (c == ',' || c == ';' || c == '\t') c = ' ';
  }
  std::istringstream is(s);
  std::vector<double> v;
  std::string token;
  while (is >> token) {
    try {
      size_t used = 0;
      const double x = std::stod(token, &used);
      if (used != token.size()) throw std::invalid_argument(token);
      v.push_back(x);
    } catch (const std::exception&) {
      throw Error(what + ": '" + token + "' is not a number in pose '" + text +
                  "' (expected x,y,z,roll,pitch,yaw in m and deg, or x,y,z,qx,qy,qz,qw)");
    }
  }
  for (double x : v) {
    VERGE_THROW_IF(!std::isfinite(x), what << ": pose '" << text << "' has a non-finite number");
  }
  if (v.size() == 6) {
    return PoseFromXyzRpy({v[0], v[1], v[2]}, {DegToRad(v[3]), DegToRad(v[4]), DegToRad(v[5])});
  }
  if (v.size() == 7) {
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    VERGE_THROW_IF(std::abs(q.norm() - 1.0) > 1e-3, what << ": quaternion in pose '" << text
                                                         << "' has norm " << q.norm()
                                                         << ", expected 1");
    return PoseFromTranslationQuaternion({v[0], v[1], v[2]}, q);
  }
  throw Error(what + ": pose '" + text + "' has " + std::to_string(v.size()) +
              " numbers; expected 6 (x,y,z,roll,pitch,yaw in m and deg) or 7 "
              "(x,y,z,qx,qy,qz,qw)");
}

std::string FormatPose(const Pose3& pose, int precision) {
  const Vec6 v = XyzRpyFromPose(pose);
  std::ostringstream os;
  os.precision(precision);
  os << v[0] << "," << v[1] << "," << v[2] << "," << RadToDeg(v[3]) << "," << RadToDeg(v[4]) << ","
     << RadToDeg(v[5]);
  return os.str();
}

Pose3 CameraLookingAt(const Vec3& eye, const Vec3& target) {
  const Vec3 z = target - eye;
  VERGE_THROW_IF(!(z.norm() >= 1e-9), "look-at: the target coincides with the camera position");
  const Vec3 zc = z.normalized();
  Vec3 up(0, 0, 1);
  if (std::abs(zc.dot(up)) > 0.999) up = Vec3(0, 1, 0);
  const Vec3 xc = zc.cross(up).normalized();  // right
  Pose3 pose = Pose3::Identity();
  pose.linear().col(0) = xc;
  pose.linear().col(1) = zc.cross(xc);  // down
  pose.linear().col(2) = zc;
  pose.translation() = eye;
  return pose;
}

double RotationAngleBetween(const Mat3& a, const Mat3& b) {
  const Eigen::AngleAxisd aa(a.transpose() * b);
  return std::abs(aa.angle());
}

PoseError PoseDifference(const Pose3& estimate, const Pose3& truth) {
  return {(estimate.translation() - truth.translation()).norm(),
          RotationAngleBetween(estimate.linear(), truth.linear())};
}

Mat3 Skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Mat3 ExpSO3(const Vec3& omega) {
  const double theta = omega.norm();
  if (theta < 1e-12) return Mat3::Identity() + Skew(omega);
  return Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
}

Vec3 LogSO3(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

Pose3 PoseFromTangent(const Pose3& pose, const Vec6& delta) {
  Pose3 out = Pose3::Identity();
  out.linear() = ExpSO3(delta.tail<3>()) * pose.linear();
  out.translation() = pose.translation() + delta.head<3>();
  return out;
}

Vec6 TangentBetween(const Pose3& from, const Pose3& to) {
  Vec6 d;
  d.head<3>() = to.translation() - from.translation();
  d.tail<3>() = LogSO3(to.linear() * from.linear().transpose());
  return d;
}

Mat6 XyzRpyFromTangentJacobian(const Pose3& world_T_robot) {
  const Vec3 rpy = RpyFromRotation(world_T_robot.linear());
  VERGE_THROW_IF(std::abs(rpy.y()) > DegToRad(89.9),
                 "xyz_rpy covariance: pitch at +-90 deg, where roll and yaw are not defined");
  // World-frame angular increment of an Euler-angle increment (R = Rz Ry Rx):
  // dtheta = d_yaw e_z + d_pitch Rz e_y + d_roll Rz Ry e_x.
  const Mat3 rz = RotationFromRpy(0.0, 0.0, rpy.z());
  const Mat3 rzy = RotationFromRpy(0.0, rpy.y(), rpy.z());
  Mat3 e;
  e.col(0) = rzy * Vec3::UnitX();
  e.col(1) = rz * Vec3::UnitY();
  e.col(2) = Vec3::UnitZ();
  Mat6 j = Mat6::Identity();
  j.bottomRightCorner<3, 3>() = e.inverse();
  return j;
}

Mat6 CovarianceXyzRpy(const Pose3& world_T_robot, const Mat6& tangent_covariance) {
  if (std::abs(RpyFromRotation(world_T_robot.linear()).y()) > DegToRad(89.9)) {
    Mat6 out = Mat6::Constant(std::numeric_limits<double>::infinity());
    out.topLeftCorner<3, 3>() = tangent_covariance.topLeftCorner<3, 3>();
    return out;
  }
  const Mat6 j = XyzRpyFromTangentJacobian(world_T_robot);
  const Mat6 out = j * tangent_covariance * j.transpose();
  return 0.5 * (out + out.transpose());
}

Mat6 TangentCovarianceFromXyzRpy(const Pose3& world_T_robot, const Mat6& xyz_rpy_covariance) {
  const Mat6 j_inv = XyzRpyFromTangentJacobian(world_T_robot).inverse();
  const Mat6 out = j_inv * xyz_rpy_covariance * j_inv.transpose();
  return 0.5 * (out + out.transpose());
}

}  // namespace verge
