#include "verge/localization/pose_solver.hpp"

#include <ceres/ceres.h>
#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/normal_prior.h>
#include <ceres/rotation.h>
#include <Eigen/Eigenvalues>

#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/statistics.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {
namespace {

using measurement::HeadCalibration;
using measurement::HeadGeometry;

// Parameter block layout: quaternion (x, y, z, w; Eigen's storage order, as
// EigenQuaternionManifold expects) then translation: 7 numbers.
constexpr int kPoseSize = 7;
using PoseManifold =
    ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>;

void PoseToParameters(const Pose3& pose, double* x) {
  Eigen::Quaterniond q(pose.linear());
  q.normalize();
  x[0] = q.x();
  x[1] = q.y();
  x[2] = q.z();
  x[3] = q.w();
  x[4] = pose.translation().x();
  x[5] = pose.translation().y();
  x[6] = pose.translation().z();
}

Pose3 PoseFromParameters(const double* x) {
  Eigen::Quaterniond q(x[3], x[0], x[1], x[2]);
  q.normalize();
  return PoseFromTranslationQuaternion(Vec3(x[4], x[5], x[6]), q);
}

// p_in_head of a world point for world_T_robot given as parameters (templated).
template <typename T>
Eigen::Matrix<T, 3, 1> HeadPoint(const T* x, const Pose3& head_T_robot,
                                 const Eigen::Matrix<T, 3, 1>& p_in_world) {
  const Eigen::Quaternion<T> q(x[3], x[0], x[1], x[2]);
  const Eigen::Matrix<T, 3, 1> t(x[4], x[5], x[6]);
  // robot_T_world * p = R^T (p - t); the quaternion is kept unit by the manifold.
  const Eigen::Matrix<T, 3, 1> p_in_robot = q.conjugate() * (p_in_world - t);
  return head_T_robot.linear().cast<T>() * p_in_robot + head_T_robot.translation().cast<T>();
}

// The CAD position moved by the parts' offsets: p + sum_k D_k u_k, the u_k being the
// parameter blocks p[first + k].
template <typename T>
Eigen::Matrix<T, 3, 1> MovedPoint(const Vec3& p_in_world,
                                  const std::vector<Eigen::Matrix<double, 3, 6>>& D,
                                  T const* const* p, int first) {
  Eigen::Matrix<T, 3, 1> out = p_in_world.cast<T>();
  for (size_t k = 0; k < D.size(); ++k) {
    const T* u = p[first + static_cast<int>(k)];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 6; ++j) out[i] += T(D[k](i, j)) * u[j];
  }
  return out;
}

struct BearingCost {
  HeadGeometry geometry;
  Pose3 head_T_robot;
  Vec3 p_in_world;
  measurement::JointVector q_true;  // encoders - joint_zero
  Vec4 xn;
  Eigen::Matrix4d sqrt_information;

  // Whitened residual at pose parameters x, with the vergence joints moved by the shared
  // offset dv (rad) when dv is not null, of the junction at p (world, metres).
  template <typename T>
  Eigen::Matrix<T, 4, 1> Whitened(const T* x, const T* dv, const Eigen::Matrix<T, 3, 1>& p) const {
    const Eigen::Matrix<T, 3, 1> p_in_head = HeadPoint<T>(x, head_T_robot, p);
    T q[4] = {T(q_true[0]), T(q_true[1]), T(q_true[2]), T(q_true[3])};
    if (dv != nullptr) {
      q[2] += dv[0];
      q[3] += dv[1];
    }
    const Eigen::Matrix<T, 4, 1> predicted =
        measurement::FixationResidual<T>(geometry, q, T(geometry.baseline_m), p_in_head);
    return sqrt_information.cast<T>() * (predicted - xn.cast<T>());
  }
  template <typename T>
  Eigen::Matrix<T, 4, 1> Whitened(const T* x, const T* dv) const {
    return Whitened<T>(x, dv, Eigen::Matrix<T, 3, 1>(p_in_world.cast<T>()));
  }
  template <typename T>
  bool operator()(const T* x, T* residual) const {
    Eigen::Map<Eigen::Matrix<T, 4, 1>> r(residual);
    r = Whitened<T>(x, nullptr);
    return true;
  }
};

// A bearing with shared nuisances (parameter blocks after the pose): a vergence offset dv
// (2 numbers, see BearingObservation::vergence_group) and/or the calibration error z (k
// numbers, whitened: delta = S z, see CalibrationErrorFactor). The calibration enters
// linearised, r + A z, with A the whitened sensitivity at the start of the solve (the
// errors are small against the scale over which A changes).
// Block order: pose, dv (when has_dv), one u per model-error term (D), z (when A has
// columns).
struct NuisanceBearingCost {
  BearingCost bearing;
  bool has_dv = false;
  Eigen::MatrixXd A;                           // 4 x k; k = 0 without the calibration nuisance
  std::vector<Eigen::Matrix<double, 3, 6>> D;  // the model-error terms' d_p_d_u

  template <typename T>
  bool operator()(T const* const* p, T* residual) const {
    Eigen::Map<Eigen::Matrix<T, 4, 1>> r(residual);
    const int first_u = has_dv ? 2 : 1;
    r = bearing.Whitened<T>(p[0], has_dv ? p[1] : nullptr,
                            MovedPoint<T>(bearing.p_in_world, D, p, first_u));
    if (A.cols() > 0) {
      const T* z = p[first_u + static_cast<int>(D.size())];
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < A.cols(); ++j) r[i] += T(A(i, j)) * z[j];
    }
    return true;
  }
};

// Prior of a shared vergence offset: dv / sigma.
struct VergenceOffsetPrior {
  Eigen::Vector2d sigma;
  template <typename T>
  bool operator()(const T* dv, T* residual) const {
    residual[0] = dv[0] / T(sigma[0]);
    residual[1] = dv[1] / T(sigma[1]);
    return true;
  }
};

struct PointCost {
  Pose3 head_T_robot;
  Vec3 p_in_world;
  Vec3 p_in_head;
  Mat3 sqrt_information;

  template <typename T>
  bool operator()(const T* x, T* residual) const {
    const Eigen::Matrix<T, 3, 1> predicted =
        HeadPoint<T>(x, head_T_robot, Eigen::Matrix<T, 3, 1>(p_in_world.cast<T>()));
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = sqrt_information.cast<T>() * (predicted - p_in_head.cast<T>());
    return true;
  }
};

// A point measurement whose CAD position carries model-error terms (blocks: pose, then
// one u per term).
struct NuisancePointCost {
  PointCost point;
  std::vector<Eigen::Matrix<double, 3, 6>> D;
  template <typename T>
  bool operator()(T const* const* p, T* residual) const;
};

template <typename T>
bool NuisancePointCost::operator()(T const* const* p, T* residual) const {
  const Eigen::Matrix<T, 3, 1> predicted =
      HeadPoint<T>(p[0], point.head_T_robot, MovedPoint<T>(point.p_in_world, D, p, 1));
  Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
  r = point.sqrt_information.cast<T>() * (predicted - point.p_in_head.cast<T>());
  return true;
}

// Prior residual: sqrt_info * (t - t0, Log(R * R0^T)), the world-frame tangent difference.
struct PriorCost {
  Vec3 t0;
  Eigen::Quaterniond q0_inverse;
  Mat6 sqrt_information;

  template <typename T>
  bool operator()(const T* x, T* residual) const {
    const Eigen::Quaternion<T> q(x[3], x[0], x[1], x[2]);
    const Eigen::Quaternion<T> dq = q * q0_inverse.cast<T>();
    const T dq_wxyz[4] = {dq.w(), dq.x(), dq.y(), dq.z()};
    T omega[3];
    ceres::QuaternionToAngleAxis(dq_wxyz, omega);
    Eigen::Matrix<T, 6, 1> d;
    d << x[4] - T(t0.x()), x[5] - T(t0.y()), x[6] - T(t0.z()), omega[0], omega[1], omega[2];
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(residual);
    r = sqrt_information.cast<T>() * d;
    return true;
  }
};

// Cost function of one measurement; nullptr when its covariance is not positive definite.
ceres::CostFunction* MakeCost(const PoseMeasurement& m, const HeadCalibration& calibration) {
  if (m.kind == PoseMeasurement::Kind::kBearing) {
    Eigen::MatrixXd L;
    if (!SqrtInformation(m.bearing.covariance, &L)) return nullptr;
    auto* functor =
        new BearingCost{calibration.geometry, calibration.robot_T_head.inverse(),
                        m.p_in_world,         m.bearing.encoders - calibration.geometry.joint_zero,
                        m.bearing.xn,         L};
    return new ceres::AutoDiffCostFunction<BearingCost, 4, kPoseSize>(functor);
  }
  Eigen::MatrixXd L;
  if (!SqrtInformation(m.point.covariance, &L)) return nullptr;
  auto* functor =
      new PointCost{calibration.robot_T_head.inverse(), m.p_in_world, m.point.p_in_head, L};
  return new ceres::AutoDiffCostFunction<PointCost, 3, kPoseSize>(functor);
}

// The calibration error as a whitened nuisance: delta = S z with z ~ N(0, I) and
// S S^T = HeadCalibration::error_covariance, S from its eigen-decomposition (a covariance of
// lower rank, a direction the calibration could not see, just gives fewer columns).
// 22 x 0 when the calibration has no (usable) error covariance.
Eigen::MatrixXd CalibrationErrorFactor(const HeadCalibration& c) {
  if (c.error_covariance.size() == 0 ||
      !measurement::CheckErrorCovariance(c.error_covariance).empty()) {
    return Eigen::MatrixXd(measurement::kCalibrationErrorSize, 0);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(
      0.5 * (c.error_covariance + c.error_covariance.transpose()));
  const double largest = eig.eigenvalues().maxCoeff();
  std::vector<int> kept;
  for (int i = 0; i < eig.eigenvalues().size(); ++i)
    if (largest > 0 && eig.eigenvalues()[i] > 1e-12 * largest) kept.push_back(i);
  Eigen::MatrixXd S(measurement::kCalibrationErrorSize, static_cast<int>(kept.size()));
  for (size_t j = 0; j < kept.size(); ++j)
    S.col(static_cast<int>(j)) =
        eig.eigenvectors().col(kept[j]) * std::sqrt(eig.eigenvalues()[kept[j]]);
  return S;
}

// d(predicted - measured)/dz (4 x k, not whitened) of a bearing at p_in_head: the prediction
// through the perturbed zeros and mounts, the measurement read again from its pixels (the
// believed intrinsics' image of xn) through the perturbed intrinsics. Central differences
// at +-half a sigma along each column of S (the map is smooth on that scale).
Eigen::Matrix<double, 4, Eigen::Dynamic> BearingCalibrationJacobian(
    const measurement::BearingObservation& b, const HeadCalibration& c, const Eigen::MatrixXd& S,
    const Vec3& p_in_head) {
  auto f = [&](const Eigen::VectorXd& delta) -> Vec4 {
    const HeadCalibration pc = measurement::PerturbedCalibration(c, delta);
    const measurement::JointVector q = b.encoders - pc.geometry.joint_zero;
    const Vec4 predicted = measurement::FixationResidual<double>(pc.geometry, q.data(),
                                                                 pc.geometry.baseline_m, p_in_head);
    const CameraIntrinsics* believed[2] = {&c.left, &c.right};
    const CameraIntrinsics* perturbed[2] = {&pc.left, &pc.right};
    Vec4 measured;
    for (int k = 0; k < 2; ++k) {
      const Vec2 pixel = believed[k]->PixelFromNormalized(b.xn.segment<2>(2 * k));
      measured.segment<2>(2 * k) = perturbed[k]->NormalizedFromPixel(pixel);
    }
    return predicted - measured;
  };
  constexpr double h = 0.5;
  Eigen::Matrix<double, 4, Eigen::Dynamic> J(4, S.cols());
  for (int j = 0; j < S.cols(); ++j) {
    const Eigen::VectorXd step = h * S.col(j);
    J.col(j) = (f(step) - f(-step)) / (2.0 * h);
  }
  return J;
}

// Whitened sensitivity of a measurement to z: L * J (dimension x k); 0 columns for points.
Eigen::MatrixXd WhitenedSensitivity(const PoseMeasurement& m, const HeadCalibration& c,
                                    const Eigen::MatrixXd& S, const Pose3& world_T_robot) {
  if (m.kind != PoseMeasurement::Kind::kBearing || S.cols() == 0) {
    return Eigen::MatrixXd(m.dimension(), 0);
  }
  Eigen::MatrixXd L;
  if (!SqrtInformation(m.bearing.covariance, &L)) return Eigen::MatrixXd(4, 0);
  const Vec3 p_in_head = c.robot_T_head.inverse() * (world_T_robot.inverse() * m.p_in_world);
  const Eigen::MatrixXd A = L * BearingCalibrationJacobian(m.bearing, c, S, p_in_head);
  if (!A.allFinite()) return Eigen::MatrixXd(4, 0);
  return A;
}

// Ceres' quaternion manifold updates q <- [cos|d|, sin|d| d/|d|] * q: its tangent d is
// HALF the world-frame rotation vector, and the product manifold orders it before the
// translation. T maps the Ceres tangent (d, dt) to this module's (dt, dtheta = 2 d).
Mat6 CeresToTangent() {
  Mat6 T = Mat6::Zero();
  T.block<3, 3>(0, 3).setIdentity();
  T.block<3, 3>(3, 0) = 2.0 * Mat3::Identity();
  return T;
}

}  // namespace

PoseMeasurement PoseMeasurement::Bearing(const Vec3& p_in_world,
                                         measurement::BearingObservation obs) {
  PoseMeasurement m;
  m.kind = Kind::kBearing;
  m.p_in_world = p_in_world;
  m.bearing = std::move(obs);
  return m;
}

PoseMeasurement PoseMeasurement::Point(const Vec3& p_in_world, measurement::PointObservation obs) {
  PoseMeasurement m;
  m.kind = Kind::kPoint;
  m.p_in_world = p_in_world;
  m.point = std::move(obs);
  return m;
}

const char* RobustLossName(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kNone:
      return "none";
    case RobustLoss::kHuber:
      return "huber";
    case RobustLoss::kCauchy:
      return "cauchy";
  }
  return "?";
}

RobustLoss ParseRobustLoss(const std::string& name) {
  if (name == "none") return RobustLoss::kNone;
  if (name == "huber") return RobustLoss::kHuber;
  if (name == "cauchy") return RobustLoss::kCauchy;
  throw Error("robust loss '" + name + "' is not one of none, huber, cauchy");
}

const char* SolveStatusName(SolveStatus status) {
  switch (status) {
    case SolveStatus::kOk:
      return "OK";
    case SolveStatus::kDegraded:
      return "DEGRADED";
    case SolveStatus::kNoSolution:
      return "NO_SOLUTION";
  }
  return "?";
}

void PoseSolverOptions::Validate() const {
  VERGE_THROW_IF(!(loss_scale > 0) || !std::isfinite(loss_scale),
                 "PoseSolverOptions.loss_scale must be positive, got " << loss_scale);
  VERGE_THROW_IF(max_iterations < 1,
                 "PoseSolverOptions.max_iterations must be >= 1, got " << max_iterations);
  VERGE_THROW_IF(!(function_tolerance > 0) || !(parameter_tolerance > 0),
                 "PoseSolverOptions tolerances must be positive");
  VERGE_THROW_IF(!(min_reciprocal_condition_number > 0 && min_reciprocal_condition_number < 1),
                 "PoseSolverOptions.min_reciprocal_condition_number must be in (0, 1)");
  VERGE_THROW_IF(!(max_sigma_translation_m > 0) || !(max_sigma_rotation_rad > 0),
                 "PoseSolverOptions.max_sigma_* must be positive");
}

measurement::BearingObservation RereadBearing(const measurement::BearingObservation& bearing,
                                              const HeadCalibration& read_with,
                                              const HeadCalibration& now) {
  measurement::BearingObservation out = bearing;
  const CameraIntrinsics* before[2] = {&read_with.left, &read_with.right};
  const CameraIntrinsics* after[2] = {&now.left, &now.right};
  for (int k = 0; k < 2; ++k) {
    const Vec2 pixel = before[k]->PixelFromNormalized(bearing.xn.segment<2>(2 * k));
    out.xn.segment<2>(2 * k) = after[k]->NormalizedFromPixel(pixel);
  }
  return out;
}

Eigen::MatrixXd CalibrationSensitivity(const PoseMeasurement& m, const HeadCalibration& calibration,
                                       const Pose3& world_T_robot) {
  return WhitenedSensitivity(m, calibration, CalibrationErrorFactor(calibration), world_T_robot);
}

std::vector<ModelErrorTerm> ModelErrorTerms(const MapJunction& j, const ModelTolerance& tolerance) {
  std::vector<ModelErrorTerm> terms;
  if (tolerance.exact() || j.parts.empty() || j.parts.size() != j.part_centroids.size())
    return terms;
  const double w = 1.0 / static_cast<double>(j.parts.size());
  for (size_t k = 0; k < j.parts.size(); ++k) {
    ModelErrorTerm t;
    t.part = j.parts[k];
    // d(delta + omega x (p - c)) = [I, -[p - c]x] (delta, omega), scaled by the sigmas.
    const Vec3 r = j.p_in_world - j.part_centroids[k];
    Mat3 cross;
    cross << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    t.d_p_d_u.leftCols<3>() = w * tolerance.part_shift_sigma_m * Mat3::Identity();
    t.d_p_d_u.rightCols<3>() = -w * tolerance.part_rotation_sigma_rad * cross;
    terms.push_back(t);
  }
  return terms;
}

Eigen::MatrixXd ModelErrorSensitivity(const PoseMeasurement& m, const HeadCalibration& calibration,
                                      const Pose3& world_T_robot) {
  if (m.model_error.empty()) return Eigen::MatrixXd(m.dimension(), 0);
  Eigen::Matrix<double, Eigen::Dynamic, 6> J;
  const Eigen::VectorXd r = WhitenedResidual(m, calibration, world_T_robot, &J);
  if (!AllFinite(r)) return Eigen::MatrixXd(m.dimension(), 0);
  return ModelErrorSensitivity(m, J);
}

Eigen::MatrixXd ModelErrorSensitivity(
    const PoseMeasurement& m, const Eigen::Matrix<double, Eigen::Dynamic, 6>& pose_jacobian) {
  if (m.model_error.empty() || pose_jacobian.rows() != m.dimension() || !AllFinite(pose_jacobian))
    return Eigen::MatrixXd(m.dimension(), 0);
  // t is the world translation of the pose, which this module's tangent moves by dt.
  const Eigen::MatrixXd d_r_d_p = -pose_jacobian.leftCols<3>();
  Eigen::MatrixXd B(m.dimension(), 6 * static_cast<int>(m.model_error.size()));
  for (size_t k = 0; k < m.model_error.size(); ++k)
    B.middleCols<6>(6 * static_cast<int>(k)) = d_r_d_p * m.model_error[k].d_p_d_u;
  return B;
}

Eigen::MatrixXd NuisanceSensitivity(const PoseMeasurement& m, const HeadCalibration& calibration,
                                    const Pose3& world_T_robot,
                                    const Eigen::Matrix<double, Eigen::Dynamic, 6>& pose_jacobian) {
  const Eigen::MatrixXd A = CalibrationSensitivity(m, calibration, world_T_robot);
  const Eigen::MatrixXd B = ModelErrorSensitivity(m, pose_jacobian);
  if (B.cols() == 0) return A;
  if (A.cols() == 0) return B;
  Eigen::MatrixXd AB(A.rows(), A.cols() + B.cols());
  AB << A, B;
  return AB;
}

Eigen::VectorXd WhitenedResidual(const PoseMeasurement& m, const HeadCalibration& calibration,
                                 const Pose3& world_T_robot,
                                 Eigen::Matrix<double, Eigen::Dynamic, 6>* jacobian) {
  std::unique_ptr<ceres::CostFunction> cost(MakeCost(m, calibration));
  const int n = m.dimension();
  if (!cost) {
    if (jacobian) jacobian->setZero(n, 6);
    return Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  }
  double x[kPoseSize];
  PoseToParameters(world_T_robot, x);
  Eigen::VectorXd r(n);
  Eigen::Matrix<double, Eigen::Dynamic, kPoseSize, Eigen::RowMajor> J_ambient(n, kPoseSize);
  const double* params[1] = {x};
  double* jacs[1] = {J_ambient.data()};
  cost->Evaluate(params, r.data(), jacobian ? jacs : nullptr);
  if (jacobian) {
    PoseManifold manifold;
    Eigen::Matrix<double, kPoseSize, 6, Eigen::RowMajor> plus_jacobian;
    manifold.PlusJacobian(x, plus_jacobian.data());
    const Eigen::Matrix<double, Eigen::Dynamic, 6> J_tangent = J_ambient * plus_jacobian;
    jacobian->resize(n, 6);
    // d r / d(dt, dtheta) = d r / d(d, dt) * T^-1.
    *jacobian = J_tangent * CeresToTangent().inverse();
  }
  return r;
}

namespace {

// True when a measurement is a bearing of a vergence group with a usable offset prior.
bool Grouped(const PoseMeasurement& m) {
  return m.kind == PoseMeasurement::Kind::kBearing && m.bearing.vergence_group >= 0 &&
         m.bearing.vergence_group_sigma_rad.minCoeff() > 0 &&
         AllFinite(m.bearing.vergence_group_sigma_rad);
}

// The shared nuisances of one solve: a vergence offset (2-vector) per group, in order of
// first appearance, with its prior; and the calibration's whitened error z (delta = S z)
// with each measurement's sensitivity to it, evaluated once at the initial pose (nz = 0
// when no bearing is sensitive).
struct Nuisances {
  std::map<int, int> group_index;
  std::vector<Eigen::Vector2d> group_sigma;
  // The model's parts: block index of each part named by a ModelErrorTerm, in order of
  // first appearance (a 6-vector u each, unit normal prior).
  std::map<int, int> part_index;
  std::vector<int> part_ids;
  int parts() const { return static_cast<int>(part_ids.size()); }
  Eigen::MatrixXd S;
  std::vector<Eigen::MatrixXd> sensitivity;
  int nz = 0;
  int groups() const { return static_cast<int>(group_sigma.size()); }
};

Nuisances CollectNuisances(const std::vector<PoseMeasurement>& measurements,
                           const HeadCalibration& calibration, const Pose3& initial) {
  Nuisances n;
  for (const PoseMeasurement& m : measurements) {
    if (!Grouped(m) || n.group_index.count(m.bearing.vergence_group)) continue;
    n.group_index[m.bearing.vergence_group] = static_cast<int>(n.group_sigma.size());
    n.group_sigma.push_back(m.bearing.vergence_group_sigma_rad);
  }
  for (const PoseMeasurement& m : measurements) {
    for (const ModelErrorTerm& t : m.model_error) {
      if (n.part_index.count(t.part)) continue;
      n.part_index[t.part] = n.parts();
      n.part_ids.push_back(t.part);
    }
  }
  n.S = CalibrationErrorFactor(calibration);
  n.sensitivity.resize(measurements.size());
  bool any_sensitive = false;
  for (size_t i = 0; i < measurements.size(); ++i) {
    n.sensitivity[i] = WhitenedSensitivity(measurements[i], calibration, n.S, initial);
    any_sensitive = any_sensitive || n.sensitivity[i].cols() > 0;
  }
  n.nz = any_sensitive ? static_cast<int>(n.S.cols()) : 0;
  return n;
}

ceres::LossFunction* MakeLoss(const PoseSolverOptions& options) {
  switch (options.loss) {
    case RobustLoss::kNone:
      return nullptr;
    case RobustLoss::kHuber:
      return new ceres::HuberLoss(options.loss_scale);
    case RobustLoss::kCauchy:
      return new ceres::CauchyLoss(options.loss_scale);
  }
  return nullptr;
}

// The least-squares problem of one solve. Every parameter lives in ONE buffer, in a fixed
// layout (pose, group offsets, part offsets, z): ceres::Covariance orders parameter blocks by their
// addresses, so blocks in separate allocations would make the rounding, and the last bits
// of the covariance, depend on the heap's history.
class PoseProblem {
 public:
  PoseProblem(const std::vector<PoseMeasurement>& measurements, const HeadCalibration& calibration,
              const Pose3& initial)
      : measurements_(measurements),
        calibration_(calibration),
        n_(CollectNuisances(measurements, calibration, initial)),
        parameters_(static_cast<size_t>(kPoseSize + 2 * n_.groups() + 6 * n_.parts() + n_.nz), 0.0),
        problem_(ProblemOptions()) {
    PoseToParameters(initial, pose());
    problem_.AddParameterBlock(pose(), kPoseSize, new PoseManifold);
    for (const auto& [group, index] : n_.group_index) {
      double* dv = pose() + kPoseSize + 2 * index;
      problem_.AddParameterBlock(dv, 2);
      problem_.AddResidualBlock(new ceres::AutoDiffCostFunction<VergenceOffsetPrior, 2, 2>(
                                    new VergenceOffsetPrior{n_.group_sigma[index]}),
                                nullptr, dv);
    }
    for (int k = 0; k < n_.parts(); ++k) {
      problem_.AddParameterBlock(part_offset(k), 6);
      problem_.AddResidualBlock(
          new ceres::NormalPrior(Eigen::MatrixXd::Identity(6, 6), Eigen::VectorXd::Zero(6)),
          nullptr, part_offset(k));
    }
    if (n_.nz > 0) {
      problem_.AddParameterBlock(z(), n_.nz);
      problem_.AddResidualBlock(new ceres::NormalPrior(Eigen::MatrixXd::Identity(n_.nz, n_.nz),
                                                       Eigen::VectorXd::Zero(n_.nz)),
                                nullptr, z());
    }
  }

  ceres::Problem& problem() { return problem_; }
  const Nuisances& nuisances() const { return n_; }
  double* pose() { return parameters_.data(); }
  double* part_offset(int index) { return pose() + kPoseSize + 2 * n_.groups() + 6 * index; }
  double* z() { return pose() + kPoseSize + 2 * n_.groups() + 6 * n_.parts(); }
  const double* group_offset(int index) { return pose() + kPoseSize + 2 * index; }
  // Index of the first part-offset parameter in Ceres' tangent (the pose has 6).
  int part_tangent_start() const { return 6 + 2 * n_.groups(); }

  // The cost of measurement i and its parameter blocks; nullptr for an invalid covariance.
  ceres::CostFunction* MakeCost(size_t i, std::vector<double*>* blocks) {
    const PoseMeasurement& m = measurements_[i];
    blocks->assign(1, pose());
    const bool in_group = Grouped(m);
    const Eigen::MatrixXd& sensitivity = n_.sensitivity[i];
    std::vector<Eigen::Matrix<double, 3, 6>> D;
    std::vector<double*> part_blocks;
    for (const ModelErrorTerm& t : m.model_error) {
      D.push_back(t.d_p_d_u);
      part_blocks.push_back(part_offset(n_.part_index.at(t.part)));
    }
    if (!in_group && sensitivity.cols() == 0 && D.empty())
      return localization::MakeCost(m, calibration_);
    if (m.kind == PoseMeasurement::Kind::kPoint) {
      Eigen::MatrixXd Lp;
      if (!SqrtInformation(m.point.covariance, &Lp)) return nullptr;
      auto* functor = new NuisancePointCost{
          PointCost{calibration_.robot_T_head.inverse(), m.p_in_world, m.point.p_in_head, Lp}, D};
      auto* cost = new ceres::DynamicAutoDiffCostFunction<NuisancePointCost, 4>(functor);
      cost->AddParameterBlock(kPoseSize);
      for (double* u : part_blocks) {
        cost->AddParameterBlock(6);
        blocks->push_back(u);
      }
      cost->SetNumResiduals(3);
      return cost;
    }
    Eigen::MatrixXd L;
    if (!SqrtInformation(m.bearing.covariance, &L)) return nullptr;
    auto* functor = new NuisanceBearingCost{
        BearingCost{calibration_.geometry, calibration_.robot_T_head.inverse(), m.p_in_world,
                    m.bearing.encoders - calibration_.geometry.joint_zero, m.bearing.xn, L},
        in_group, sensitivity, D};
    auto* cost = new ceres::DynamicAutoDiffCostFunction<NuisanceBearingCost, 4>(functor);
    cost->AddParameterBlock(kPoseSize);
    if (in_group) {
      cost->AddParameterBlock(2);
      blocks->push_back(pose() + kPoseSize + 2 * n_.group_index.at(m.bearing.vergence_group));
    }
    for (double* u : part_blocks) {
      cost->AddParameterBlock(6);
      blocks->push_back(u);
    }
    if (sensitivity.cols() > 0) {
      cost->AddParameterBlock(n_.nz);
      blocks->push_back(z());
    }
    cost->SetNumResiduals(4);
    return cost;
  }

  // Adds every measurement with a valid covariance (robust loss from the options); returns
  // their dimensions, counts the skipped ones.
  int AddMeasurements(const PoseSolverOptions& options, int* skipped) {
    int dims = 0;
    for (size_t i = 0; i < measurements_.size(); ++i) {
      std::vector<double*> blocks;
      ceres::CostFunction* cost = MakeCost(i, &blocks);
      if (!cost) {
        ++*skipped;
        continue;
      }
      problem_.AddResidualBlock(cost, MakeLoss(options), blocks);
      dims += measurements_[i].dimension();
    }
    return dims;
  }

  // Adds the Gaussian prior on the pose; false when its covariance is not SPD.
  bool AddPrior(const PosePrior& prior) {
    Eigen::MatrixXd L;
    if (!SqrtInformation(prior.covariance, &L)) return false;
    const Eigen::Quaterniond q0(prior.world_T_robot.linear());
    auto* functor =
        new PriorCost{prior.world_T_robot.translation(), q0.normalized().inverse(), Mat6(L)};
    problem_.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 6, kPoseSize>(functor),
                              nullptr, pose());
    return true;
  }

  // Squared whitened residual of every measurement (without loss, NaN when it has no valid
  // cost) at the current parameters, and chi2: their sum plus the nuisances' priors (one
  // residual per parameter: the dof do not change).
  void EvaluateChi2(PoseSolution* out) {
    out->residual_chi2.reserve(measurements_.size());
    out->chi2 = 0.0;
    for (size_t i = 0; i < measurements_.size(); ++i) {
      double c = std::numeric_limits<double>::quiet_NaN();
      std::vector<double*> blocks;
      std::unique_ptr<ceres::CostFunction> cost(MakeCost(i, &blocks));
      if (cost) {
        Eigen::VectorXd r(measurements_[i].dimension());
        std::vector<const double*> params(blocks.begin(), blocks.end());
        if (cost->Evaluate(params.data(), r.data(), nullptr) && AllFinite(r)) c = r.squaredNorm();
      }
      out->residual_chi2.push_back(c);
      if (std::isfinite(c)) out->chi2 += c;
    }
    for (int g = 0; g < n_.groups(); ++g) {
      const double* dv = group_offset(g);
      out->chi2 +=
          std::pow(dv[0] / n_.group_sigma[g][0], 2) + std::pow(dv[1] / n_.group_sigma[g][1], 2);
    }
    for (int k = 0; k < n_.parts(); ++k) {
      const double* u = part_offset(k);
      for (int i = 0; i < 6; ++i) out->chi2 += u[i] * u[i];
    }
    const double* zp = z();
    for (int i = 0; i < n_.nz; ++i) out->chi2 += zp[i] * zp[i];
  }

 private:
  static ceres::Problem::Options ProblemOptions() {
    ceres::Problem::Options o;
    o.manifold_ownership = ceres::TAKE_OWNERSHIP;
    return o;
  }

  const std::vector<PoseMeasurement>& measurements_;
  const HeadCalibration& calibration_;
  Nuisances n_;
  std::vector<double> parameters_;
  ceres::Problem problem_;
};

ceres::Solver::Summary RunSolver(ceres::Problem* problem, const PoseSolverOptions& options) {
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem, &summary);
  return summary;
}

// J^T J of the whole problem (every parameter, Ceres' tangent coordinates) at the current
// parameters.
Eigen::MatrixXd ProblemInformation(ceres::Problem* problem) {
  ceres::CRSMatrix crs;
  problem->Evaluate(ceres::Problem::EvaluateOptions(), nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row)
    for (int k = crs.rows[row]; k < crs.rows[row + 1]; ++k) J(row, crs.cols[k]) = crs.values[k];
  return J.transpose() * J;
}

// The pose's information in this module's tangent order: the pose block comes first; the
// shared nuisances (vergence offsets, calibration error) are marginalised out by the Schur
// complement (their priors make their block positive definite).
Mat6 PoseInformation(const Eigen::MatrixXd& JtJ) {
  Mat6 pose_information = JtJ.topLeftCorner<6, 6>();
  if (JtJ.cols() > 6) {
    const int nv = static_cast<int>(JtJ.cols()) - 6;
    const Eigen::MatrixXd Ipv = JtJ.topRightCorner(6, nv);
    const Eigen::MatrixXd Ivv = JtJ.bottomRightCorner(nv, nv);
    pose_information -= Ipv * Ivv.ldlt().solve(Ipv.transpose());
  }
  const Mat6 T_inv = CeresToTangent().inverse();
  return T_inv.transpose() * pose_information * T_inv;
}

// The pose's covariance and rank, by ONE computation: ceres::Covariance (DENSE_SVD) of the
// whole problem, pose block, in this module's tangent order (dt, dtheta; m, rad).
//
// Rank: the eigenvalues of the pose's marginal information (`information`, the nuisances
// marginalised) above options.min_reciprocal_condition_number times the largest one. The
// test is on the pose alone, in metres and radians: the nuisances' priors (vergence
// offsets, the whitened calibration error) neither count towards the pose's rank nor set
// the scale of the floor.
//
// Full rank: the covariance is Ceres' (the pose block of the inverse of the whole
// information, which is the inverse of the marginal information).
//
// Rank deficient (DEGRADED): the problem first gets a gauge prior lambda * N N^T on the
// null directions N of the marginal information A (lambda its largest eigenvalue, the
// residual zero at the solution), which makes the problem full rank without changing what
// the measurements say about the observable directions: (A + lambda N N^T)^-1 = A^+ +
// N N^T / lambda. Ceres' covariance C of that problem then becomes
// (I - N N^T) C (I - N N^T) + kUnobservableVariance N N^T: the pseudo-inverse of the marginal
// information on its observable subspace and "unknown" along the null directions. (Ceres'
// pseudo-inverse of the whole, singular problem is not that: its null vectors have
// nuisance components, and its pose block does not say "unknown" along N.)
//
// Ceres' floor on the whole problem is the same fraction, of the whole information's largest
// eigenvalue (Ceres' tangent, nuisances included); it drops no direction the rank test keeps
// while no nuisance prior outweighs the pose's information by orders of magnitude. Ceres
// failing (non-finite Jacobians) leaves kUnobservableVariance * I, not full rank.
void SetCovariance(ceres::Problem* problem, double* x, const Mat6& information,
                   const PoseSolverOptions& options, PoseSolution* out) {
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(information);
  const double largest = std::max(eig.eigenvalues().maxCoeff(), 0.0);
  const double floor = options.min_reciprocal_condition_number * largest;
  Mat6 null_projector = Mat6::Zero();
  int rank = 0;
  for (int i = 0; i < 6; ++i) {
    const Vec6 v = eig.eigenvectors().col(i);
    if (largest > 0 && eig.eigenvalues()[i] > floor) {
      ++rank;
    } else {
      null_projector += v * v.transpose();
    }
  }
  out->information_rank = rank;
  if (rank < 6) {
    const double lambda = largest > 0 ? largest : 1.0;
    Eigen::Quaterniond q0(x[3], x[0], x[1], x[2]);
    auto* gauge = new PriorCost{Vec3(x[4], x[5], x[6]), q0.normalized().inverse(),
                                std::sqrt(lambda) * null_projector};
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 6, kPoseSize>(gauge),
                              nullptr, x);
  }
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::DENSE_SVD;
  cov_options.min_reciprocal_condition_number = options.min_reciprocal_condition_number;
  cov_options.null_space_rank = -1;
  cov_options.num_threads = 1;
  ceres::Covariance covariance(cov_options);
  const std::vector<std::pair<const double*, const double*>> blocks = {{x, x}};
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> c;
  const bool computed = covariance.Compute(blocks, problem) &&
                        covariance.GetCovarianceMatrixInTangentSpace({x}, c.data());
  out->covariance_full_rank = computed && rank == 6;
  Mat6 cov_tangent = Mat6::Identity() * kUnobservableVariance;
  if (computed) {
    const Mat6 T = CeresToTangent();
    cov_tangent = T * Mat6(c) * T.transpose();
    if (rank < 6) {
      const Mat6 observable = Mat6::Identity() - null_projector;
      cov_tangent = observable * cov_tangent * observable + kUnobservableVariance * null_projector;
    }
  }
  out->covariance = 0.5 * (cov_tangent + cov_tangent.transpose());
}

// The calibration error's posterior: the z block (the last nz parameters) of the inverse
// information, the pose and the vergence offsets marginalised by the Schur complement,
// mapped by S.
void SetCalibrationPosterior(const Eigen::MatrixXd& JtJ, const Eigen::MatrixXd& S, const double* z,
                             int nz, PoseSolution* out) {
  const int nr = static_cast<int>(JtJ.cols()) - nz;
  const Eigen::MatrixXd Irz = JtJ.topRightCorner(nr, nz);
  const Eigen::MatrixXd Izz = JtJ.bottomRightCorner(nz, nz);
  const Eigen::MatrixXd Iz = Izz - Irz.transpose() * JtJ.topLeftCorner(nr, nr).ldlt().solve(Irz);
  const Eigen::MatrixXd Pzz = Iz.ldlt().solve(Eigen::MatrixXd::Identity(nz, nz));
  const Eigen::VectorXd zhat = Eigen::Map<const Eigen::VectorXd>(z, nz);
  if (Pzz.allFinite() && zhat.allFinite()) {
    out->calibration_error = S * zhat;
    const Eigen::MatrixXd P = S * Pzz * S.transpose();
    out->calibration_error_covariance = 0.5 * (P + P.transpose());
  }
}

// Each part offset's posterior: its block of the inverse of the whole information
// (everything else marginalised), and its departure test (PoseSolution::PartOffset).
void SetPartPosteriors(const Eigen::MatrixXd& JtJ, PoseProblem* p, PoseSolution* out) {
  const int parts = p->nuisances().parts();
  if (parts == 0) return;
  const Eigen::MatrixXd P = JtJ.ldlt().solve(Eigen::MatrixXd::Identity(JtJ.rows(), JtJ.cols()));
  if (!P.allFinite()) return;
  for (int k = 0; k < parts; ++k) {
    PoseSolution::PartOffset po;
    po.part = p->nuisances().part_ids[k];
    po.u = Eigen::Map<const Vec6>(p->part_offset(k));
    const int at = p->part_tangent_start() + 6 * k;
    po.covariance = 0.5 * (P.block<6, 6>(at, at) + P.block<6, 6>(at, at).transpose());
    // The estimate's own covariance under the tolerance: I - P (what the data explained).
    const Eigen::SelfAdjointEigenSolver<Mat6> eig(Mat6::Identity() - po.covariance);
    for (int i = 0; i < 6; ++i) {
      if (eig.eigenvalues()[i] <= 1e-3) continue;
      const double c = eig.eigenvectors().col(i).dot(po.u);
      po.chi2 += c * c / eig.eigenvalues()[i];
      ++po.dof;
    }
    out->part_offsets.push_back(po);
  }
}

// Status and message from the rank and the largest standard deviations.
void SetVerdict(const PoseSolverOptions& options, int skipped, PoseSolution* out) {
  const double sigma_t =
      std::sqrt(out->covariance.topLeftCorner<3, 3>().eigenvalues().real().maxCoeff());
  const double sigma_r =
      std::sqrt(out->covariance.bottomRightCorner<3, 3>().eigenvalues().real().maxCoeff());
  std::ostringstream msg;
  msg.precision(3);
  if (!out->covariance_full_rank) {
    out->status = SolveStatus::kDegraded;
    msg << "information rank " << out->information_rank
        << " < 6: the junctions do not determine the pose";
  } else if (sigma_t > options.max_sigma_translation_m ||
             sigma_r > options.max_sigma_rotation_rad) {
    out->status = SolveStatus::kDegraded;
    msg << "poorly determined: largest sigma " << sigma_t * 1e3 << " mm, " << sigma_r * 180.0 / kPi
        << " deg";
  } else {
    out->status = SolveStatus::kOk;
    msg << "largest sigma " << sigma_t * 1e3 << " mm, " << sigma_r * 180.0 / kPi << " deg";
  }
  if (skipped > 0) msg << "; " << skipped << " measurement(s) with invalid covariance skipped";
  out->message = msg.str();
}

}  // namespace

PoseSolution SolvePose(const std::vector<PoseMeasurement>& measurements,
                       const HeadCalibration& calibration, const Pose3& initial,
                       const PosePrior* prior, const PoseSolverOptions& options) {
  options.Validate();
  const auto start = std::chrono::steady_clock::now();
  PoseSolution out;
  out.world_T_robot = initial;
  auto finish = [&](PoseSolution& s) -> PoseSolution& {
    s.compute_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return s;
  };
  if (measurements.empty() && prior == nullptr) {
    out.message = "no measurements and no prior";
    return finish(out);
  }
  PoseProblem p(measurements, calibration, initial);
  int skipped = 0;
  const int measurement_dims = p.AddMeasurements(options, &skipped);
  int prior_dims = 0;
  if (prior != nullptr) {
    if (!p.AddPrior(*prior)) {
      out.message = "prior covariance is not symmetric positive definite";
      return finish(out);
    }
    prior_dims = 6;
  }
  if (measurement_dims + prior_dims == 0) {
    out.message = "every measurement has an invalid covariance";
    return finish(out);
  }

  const ceres::Solver::Summary summary = RunSolver(&p.problem(), options);
  out.iterations = static_cast<int>(summary.iterations.size());
  out.initial_cost = summary.initial_cost;
  out.final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable() || !std::isfinite(summary.final_cost)) {
    out.message = "ceres: " + summary.message;
    return finish(out);
  }
  out.world_T_robot = PoseFromParameters(p.pose());
  p.EvaluateChi2(&out);
  out.dof = measurement_dims + prior_dims - 6;

  const Eigen::MatrixXd JtJ = ProblemInformation(&p.problem());
  SetCovariance(&p.problem(), p.pose(), PoseInformation(JtJ), options, &out);
  const int nz = p.nuisances().nz;
  if (nz > 0 && out.covariance_full_rank) {
    SetCalibrationPosterior(JtJ, p.nuisances().S, p.z(), nz, &out);
  }
  if (out.covariance_full_rank) SetPartPosteriors(JtJ, &p, &out);
  SetVerdict(options, skipped, &out);
  return finish(out);
}

}  // namespace verge::localization
