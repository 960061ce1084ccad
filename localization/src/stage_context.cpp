#include "stage_context.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>

namespace verge::localization::internal {

double BinomialTailAtLeast(int k, int n, double q) {
  if (k <= 0) return 1.0;
  if (k > n || q <= 0.0) return 0.0;
  if (q >= 1.0) return 1.0;
  double sum = 0.0;
  for (int i = k; i <= n; ++i) {
    sum += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) +
                    i * std::log(q) + (n - i) * std::log1p(-q));
  }
  return std::min(1.0, sum);
}

double Mahalanobis2(const Eigen::VectorXd& r, const Eigen::Matrix<double, Eigen::Dynamic, 6>& H,
                    const Mat6& P, double sign, const Eigen::MatrixXd& A) {
  const int n = static_cast<int>(r.size());
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(n, n) + sign * H * P * H.transpose();
  if (A.cols() > 0 && A.rows() == n) S += A * A.transpose();
  S = 0.5 * (S + S.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  // A residual covariance squeezed to (almost) zero: the measurement determines its own
  // fit; fall back to the plain whitened norm rather than divide by nothing.
  if (eig.eigenvalues().minCoeff() < 1e-3) return r.squaredNorm();
  return r.dot(S.ldlt().solve(r));
}

double LocalizerContext::MotionBound(const Candidate& c) const {
  return spec.MotionTime(measurer->CurrentEncoders(), c.encoders) + spec.frame_time_s;
}

JunctionReport ReportOf(const Candidate& c, const JunctionMeasurement& m, JunctionStage stage) {
  JunctionReport rep;
  rep.junction_id = c.junction_id;
  rep.stage = stage;
  rep.outcome = JunctionOutcome::kMeasured;
  rep.measure_status = m.status;
  rep.head_time_s = m.head_time_s;
  rep.distance_m = c.distance_m;
  rep.message = m.message;
  return rep;
}

PoseMeasurement ToPoseMeasurement(const Candidate& c, const JunctionMeasurement& m) {
  return m.kind == PoseMeasurement::Kind::kBearing
             ? PoseMeasurement::Bearing(c.p_in_world, m.bearing)
             : PoseMeasurement::Point(c.p_in_world, m.point);
}

PoseMeasurement LocalizerContext::ToPose(const Candidate& c, const JunctionMeasurement& m) const {
  PoseMeasurement pm = ToPoseMeasurement(c, m);
  if (const MapJunction* j = map->Find(c.junction_id))
    pm.model_error = ModelErrorTerms(*j, options.model_tolerance);
  return pm;
}

JunctionMeasurement LocalizerContext::Read(JunctionMeasurement m) const {
  if (refined && m.status == MeasureStatus::kOk && m.kind == PoseMeasurement::Kind::kBearing)
    m.bearing = RereadBearing(m.bearing, measured_with, calibration);
  return m;
}

double LocalizerContext::PredictedRadiusPx(const Candidate& c, const Pose3& world_T_robot,
                                           const Mat6& P) const {
  measurement::BearingObservation probe;
  probe.encoders = c.encoders;
  probe.covariance = Eigen::Matrix4d::Identity();  // unwhitened Jacobian
  Eigen::Matrix<double, Eigen::Dynamic, 6> J;
  WhitenedResidual(PoseMeasurement::Bearing(c.p_in_world, probe), calibration, world_T_robot, &J);
  const Eigen::Matrix4d S = J * P * J.transpose();
  return 3.0 * std::sqrt(std::max(S.diagonal().maxCoeff(), 0.0)) * calibration.left.fx;
}

double LocalizerContext::SearchHalfSizePx(const Candidate& c, const Pose3& world_T_robot,
                                          const Mat6& P) const {
  return std::clamp(PredictedRadiusPx(c, world_T_robot, P), options.search_window.min_half_size_px,
                    options.search_window.max_half_size_px);
}

bool LocalizerContext::HeadPoint(const JunctionMeasurement& m, const Vec3& p_in_head_start,
                                 Vec3* p_in_head) const {
  if (m.kind == PoseMeasurement::Kind::kPoint) {
    *p_in_head = m.point.p_in_head;
    return AllFinite(*p_in_head);
  }
  return TriangulateBearing(calibration, m.bearing, p_in_head_start, p_in_head);
}

CoarsePoint LocalizerContext::PointOf(const PooledObservation& ob) const {
  CoarsePoint point;
  point.p_in_robot = calibration.robot_T_head * ob.p_in_head;
  point.range_m = ob.p_in_head.norm();
  point.line_sigma_rad = ob.line_sigma_rad;
  const Mat3 robot_R_head = calibration.robot_T_head.linear();
  for (const MeasuredLine& l : ob.lines)
    point.lines.push_back(
        {{robot_R_head * l.normal_in_head[0], robot_R_head * l.normal_in_head[1]}});
  return point;
}

bool LocalizerContext::Explained(const PooledObservation& ob, const Pose3& world_T_robot,
                                 const Mat6& P) const {
  const Vec3 w = world_T_robot * (calibration.robot_T_head * ob.p_in_head);
  const bool lines = options.coarse.check_lines && !ob.lines.empty();
  const CoarsePoint point = lines ? PointOf(ob) : CoarsePoint{};
  double line_tol = 0.0;
  if (lines) {
    const Eigen::SelfAdjointEigenSolver<Mat3> er(P.bottomRightCorner<3, 3>());
    line_tol =
        LineTolerance(point, std::sqrt(std::max(0.0, er.eigenvalues().maxCoeff())), options.coarse);
  }
  // Candidate junctions: generously around the triangulated point (the depth of a
  // fixation is its least certain direction); the gate decides.
  const double radius = InlierTolerance(ob.p_in_head.norm());
  const double gate = ChiSquareQuantile(options.gate_probability, ob.measurement.dimension());
  for (int id : map->Within(w, 2.0 * radius)) {
    const MapJunction* j = map->Find(id);
    if (!j || (lines && !LinesAgree(*j, point, world_T_robot.linear(), line_tol))) continue;
    PoseMeasurement m = ob.measurement;
    m.p_in_world = j->p_in_world;
    m.model_error = ModelErrorTerms(*j, options.model_tolerance);
    Eigen::Matrix<double, Eigen::Dynamic, 6> H;
    const Eigen::VectorXd r = WhitenedResidual(m, calibration, world_T_robot, &H);
    if (AllFinite(r) &&
        Mahalanobis2(r, H, P, +1.0, NuisanceSensitivity(m, calibration, world_T_robot, H)) <= gate)
      return true;
  }
  return false;
}

void MissHistory::Record(int junction_id, bool missed) {
  Counts& c = counts_[junction_id];
  c.visits += 1.0;
  c.misses += missed ? 1.0 : 0.0;
}

void MissHistory::Age(double keep) {
  for (auto& entry : counts_) {
    entry.second.visits *= keep;
    entry.second.misses *= keep;
  }
}

double MissHistory::MissProbability(int junction_id, double q, double n0) const {
  const auto it = counts_.find(junction_id);
  if (it == counts_.end() || n0 <= 0) return q;
  return (q * n0 + it->second.misses) / (n0 + it->second.visits);
}

}  // namespace verge::localization::internal
