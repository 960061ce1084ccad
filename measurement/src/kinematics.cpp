#include "verge/measurement/kinematics.hpp"

#include <ceres/jet.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/lines.hpp"

namespace verge::measurement {

namespace {

// Closest point of the two optical axes at q (templated for forward-mode derivatives).
// Returns false when the axes are parallel or the point lies behind either camera.
template <typename T>
bool AxesClosestPoint(const HeadGeometry& g, const T* q, Eigen::Matrix<T, 3, 1>* p,
                      T* miss_distance) {
  Eigen::Matrix<T, 3, 3> Rl, Rr;
  Eigen::Matrix<T, 3, 1> ol, orr;
  const T baseline(g.baseline_m);
  HeadFromCamera<T>(g, q, baseline, Side::kLeft, &Rl, &ol);
  HeadFromCamera<T>(g, q, baseline, Side::kRight, &Rr, &orr);
  const Eigen::Matrix<T, 3, 1> dl = Rl.col(2), dr = Rr.col(2);
  T s, t;
  if (!ClosestPointsOfLines<T>(ol, dl, orr, dr, &s, &t)) return false;
  const Eigen::Matrix<T, 3, 1> pl = ol + s * dl, pr = orr + t * dr;
  *p = (pl + pr) * T(0.5);
  *miss_distance = (pl - pr).norm();
  return s > T(0) && t > T(0);
}

}  // namespace

Vec3 MountYprFromRotation(const Mat3& verge_R_cam) {
  const Mat3 N = MountRotation<double>(Vec3::Zero());
  const Mat3 M = verge_R_cam * N.transpose();  // Rz(yaw) Ry(-pitch) Rx(roll)
  const double b = std::asin(std::clamp(-M(2, 0), -1.0, 1.0));
  return Vec3(std::atan2(M(1, 0), M(0, 0)), -b, std::atan2(M(2, 1), M(2, 2)));
}

Eigen::Matrix4d PseudoInverse(const Eigen::Matrix4d& J, double relative_threshold) {
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vec4& s = svd.singularValues();
  Vec4 inv = Vec4::Zero();
  for (int i = 0; i < 4; ++i) {
    if (s[i] > relative_threshold * s[0]) inv[i] = 1.0 / s[i];
  }
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

namespace {
Pose3 PoseOf(const Mat3& R, const Vec3& t) {
  Pose3 pose = Pose3::Identity();
  pose.linear() = R;
  pose.translation() = t;
  return pose;
}
}  // namespace

Pose3 HeadKinematics::HeadTCamera(const JointVector& q, Side side) const {
  Mat3 R;
  Vec3 t;
  HeadFromCamera<double>(g_, q.data(), g_.baseline_m, side, &R, &t);
  return PoseOf(R, t);
}

Pose3 HeadKinematics::HeadTVerge(const JointVector& q, Side side) const {
  Mat3 R;
  Vec3 t;
  HeadFromVerge<double>(g_, q.data(), g_.baseline_m, side, &R, &t);
  return PoseOf(R, t);
}

FixationPoint HeadKinematics::Fixate(const JointVector& q) const {
  using Jet = ceres::Jet<double, 4>;
  Jet qj[4];
  for (int i = 0; i < 4; ++i) qj[i] = Jet(q[i], i);
  Eigen::Matrix<Jet, 3, 1> p;
  Jet miss;
  FixationPoint out;
  out.valid = AxesClosestPoint<Jet>(g_, qj, &p, &miss);
  for (int r = 0; r < 3; ++r) {
    out.p_in_head[r] = p[r].a;
    out.jacobian.row(r) = p[r].v.transpose();
  }
  out.miss_distance_m = miss.a;
  if (!AllFinite(out.p_in_head)) out.valid = false;
  return out;
}

namespace {

// FixationResidual with derivatives along the joints (kWithQ) and the point (kWithP) only.
// The value and each derivative are the same doubles whichever are asked for: a Jet's
// value never depends on its derivatives, and each derivative component is computed on
// its own. (Plain doubles would not do: a Jet divides by multiplying with the inverse.)
template <bool kWithQ, bool kWithP>
Vec4 ResidualWith(const HeadGeometry& g, const JointVector& q, const Vec3& p_in_head,
                  Eigen::Matrix4d* d_dq, Eigen::Matrix<double, 4, 3>* d_dp) {
  constexpr int kQ = kWithQ ? 4 : 0, kP = kWithP ? 3 : 0;
  using Jet = ceres::Jet<double, (kQ + kP > 0 ? kQ + kP : 1)>;
  Jet qj[4];
  for (int i = 0; i < 4; ++i) qj[i] = kWithQ ? Jet(q[i], i) : Jet(q[i]);
  Eigen::Matrix<Jet, 3, 1> pj;
  for (int i = 0; i < 3; ++i) pj[i] = kWithP ? Jet(p_in_head[i], kQ + i) : Jet(p_in_head[i]);
  const Eigen::Matrix<Jet, 4, 1> r = FixationResidual<Jet>(g, qj, Jet(g.baseline_m), pj);
  Vec4 out;
  for (int i = 0; i < 4; ++i) {
    out[i] = r[i].a;
    if constexpr (kWithQ) d_dq->row(i) = r[i].v.template head<4>().transpose();
    if constexpr (kWithP) d_dp->row(i) = r[i].v.template tail<3>().transpose();
  }
  return out;
}

}  // namespace

Vec4 HeadKinematics::Residual(const JointVector& q, const Vec3& p_in_head, Eigen::Matrix4d* d_dq,
                              Eigen::Matrix<double, 4, 3>* d_dp) const {
  if (d_dq && d_dp) return ResidualWith<true, true>(g_, q, p_in_head, d_dq, d_dp);
  if (d_dq) return ResidualWith<true, false>(g_, q, p_in_head, d_dq, d_dp);
  if (d_dp) return ResidualWith<false, true>(g_, q, p_in_head, d_dq, d_dp);
  return ResidualWith<false, false>(g_, q, p_in_head, d_dq, d_dp);
}

std::optional<JointVector> HeadKinematics::InverseFixate(const Vec3& p_in_head) const {
  // Closed-form start for the nominal geometry.
  const double horizontal = std::hypot(p_in_head.x(), p_in_head.y());
  if (horizontal < 1e-6) return std::nullopt;
  JointVector q;
  q[kPan] = std::atan2(p_in_head.y(), p_in_head.x());
  q[kTilt] = std::atan2(g_.tilt_axis_height_m + g_.camera_up_m - p_in_head.z(), horizontal);
  const double range = (p_in_head - Vec3(0, 0, g_.tilt_axis_height_m)).norm();
  if (range < 2.0 * g_.baseline_m) return std::nullopt;
  q[kVergeLeft] = q[kVergeRight] = std::atan2(0.5 * g_.baseline_m, range);
  // Least squares over the four residuals by Gauss-Newton with a truncated pseudo-inverse.
  // With misaligned cameras (different pitch) no q zeroes both y residuals: the weak
  // direction (yl - yr) is left alone, exactly as the 3-DOF loop of the paper does, and the
  // optical axes stay skew by the misalignment.
  double last = 0.0;
  for (int it = 0; it < 100; ++it) {
    Eigen::Matrix4d J;
    const Vec4 r = Residual(q, p_in_head, &J, nullptr);
    if (!AllFinite(r)) return std::nullopt;
    JointVector dq = -PseudoInverse(J) * r;
    const double n = dq.norm();
    if (n > 0.2) dq *= 0.2 / n;
    q += dq;
    last = n;
    if (n < 1e-14) break;
  }
  if (last > 1e-9) return std::nullopt;
  if (Residual(q, p_in_head).cwiseAbs().maxCoeff() > kMaxInverseResidual) return std::nullopt;
  // The point must be in front of both cameras.
  for (Side s : {Side::kLeft, Side::kRight}) {
    const Vec3 p_cam = HeadTCamera(q, s).inverse() * p_in_head;
    if (p_cam.z() <= 0) return std::nullopt;
  }
  return q;
}

const std::vector<std::string>& CalibrationErrorNames() {
  static const std::vector<std::string> names = [] {
    const char* per_camera[kCalibrationErrorPerCamera] = {"vergence_zero_rad",
                                                          "mount_pitch_rad",
                                                          "mount_roll_rad",
                                                          "offset_x_m",
                                                          "offset_y_m",
                                                          "offset_z_m",
                                                          "cx_px",
                                                          "cy_px",
                                                          "focal_scale",
                                                          "k1",
                                                          "k2",
                                                          "p1",
                                                          "p2"};
    static_assert(kCalibrationErrorPerCamera == 13, "one name per error parameter");
    std::vector<std::string> n;
    for (const char* side : {"left.", "right."})
      for (const char* p : per_camera) n.push_back(std::string(side) + p);
    return n;
  }();
  return names;
}

HeadCalibration PerturbedCalibration(const HeadCalibration& calibration,
                                     const Eigen::VectorXd& delta) {
  VERGE_THROW_IF(delta.size() != kCalibrationErrorSize,
                 "PerturbedCalibration: the error vector has " << delta.size() << " numbers, not "
                                                               << kCalibrationErrorSize);
  HeadCalibration c = calibration;
  HeadGeometry& g = c.geometry;
  for (int s = 0; s < 2; ++s) {
    const double* d = delta.data() + s * kCalibrationErrorPerCamera;
    const bool left = s == 0;
    g.joint_zero[left ? kVergeLeft : kVergeRight] += d[0];
    Vec3& ypr = left ? g.left_mount_ypr : g.right_mount_ypr;
    ypr.y() += d[1];
    ypr.z() += d[2];
    (left ? g.left_mount_offset_m : g.right_mount_offset_m) += Vec3(d[3], d[4], d[5]);
    CameraIntrinsics& cam = left ? c.left : c.right;
    cam.cx += d[6];
    cam.cy += d[7];
    cam.fx *= 1.0 + d[8];
    cam.fy *= 1.0 + d[8];
    cam.distortion[0] += d[9];
    cam.distortion[1] += d[10];
    cam.distortion[2] += d[11];
    cam.distortion[3] += d[12];
  }
  return c;
}

std::string CheckErrorCovariance(const Eigen::MatrixXd& covariance) {
  if (covariance.size() == 0) return "";
  std::ostringstream os;
  if (covariance.rows() != kCalibrationErrorSize || covariance.cols() != kCalibrationErrorSize) {
    os << "must be " << kCalibrationErrorSize << " x " << kCalibrationErrorSize << ", is "
       << covariance.rows() << " x " << covariance.cols();
    return os.str();
  }
  if (!covariance.allFinite()) return "has a non-finite entry";
  const double scale = covariance.cwiseAbs().maxCoeff();
  if ((covariance - covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
    return "is not symmetric";
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(
      0.5 * (covariance + covariance.transpose()), Eigen::EigenvaluesOnly);
  if (eig.eigenvalues().minCoeff() < -1e-9 * std::max(scale, 1e-300)) {
    os << "is not positive semi-definite (eigenvalue " << eig.eigenvalues().minCoeff() << ")";
    return os.str();
  }
  return "";
}

}  // namespace verge::measurement
