#include "verge/measurement/verging.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/fixation_fit.hpp"

namespace verge::measurement {

namespace {

// S maps the symmetric DOF (pan, tilt, q3) to the four joints.
Eigen::Matrix<double, 4, 3> SymmetricSelection() {
  Eigen::Matrix<double, 4, 3> S = Eigen::Matrix<double, 4, 3>::Zero();
  S(0, 0) = S(1, 1) = S(2, 2) = S(3, 2) = 1.0;
  return S;
}

VergeStatus FromHead(HeadStatus s) {
  return s == HeadStatus::kJointLimit ? VergeStatus::kJointLimit : VergeStatus::kHeadFault;
}

bool WithinLimits(const HeadSpec& spec, const JointVector& target) {
  return (target.array() >= spec.min_rad.array()).all() &&
         (target.array() <= spec.max_rad.array()).all();
}

Vec4 ErrorFromPixels(const HeadCalibration& c, const Vec2& pl, const Vec2& pr) {
  Vec4 e;
  e.head<2>() = pl - c.left.Center();
  e.tail<2>() = pr - c.right.Center();
  return e;
}

// Pixel where the calibration's camera sees p_in_head at true angles q.
std::optional<Vec2> PredictPixel(const HeadCalibration& c, const HeadKinematics& k,
                                 const JointVector& q, const Vec3& p_in_head, Side side) {
  const Pose3 head_T_cam = k.HeadTCamera(q, side);
  const CameraIntrinsics& cam = side == Side::kLeft ? c.left : c.right;
  return cam.Project(head_T_cam.inverse() * p_in_head);
}

}  // namespace

// ---------------------------------------------------------------------------------------
SyntheticDetector::SyntheticDetector(TruthPixel truth, double sigma_px, std::uint64_t seed,
                                     int width, int height)
    : truth_(std::move(truth)), sigma_px_(sigma_px), rng_(seed), width_(width), height_(height) {
  VERGE_THROW_IF(!(sigma_px >= 0.0), "SyntheticDetector: sigma_px must be >= 0");
}

PixelDetection SyntheticDetector::Detect(const StereoFrame&, Side side, const Vec2&,
                                         const JointVector&) {
  PixelDetection d;
  d.sigma_px = sigma_px_;
  const std::optional<Vec2> px = truth_(side);
  if (!px || px->x() < 0 || px->y() < 0 || px->x() > width_ - 1 || px->y() > height_ - 1) {
    d.reason = "junction outside the image";
    return d;
  }
  const double nx = StandardNormal(rng_), ny = StandardNormal(rng_);
  d.pixel = *px + sigma_px_ * Vec2(nx, ny);
  d.found = true;
  return d;
}

// ---------------------------------------------------------------------------------------
const char* VergenceModeName(VergenceMode mode) {
  return mode == VergenceMode::kSymmetric ? "3dof" : "4dof";
}
const char* TableSourceName(TableSource source) {
  return source == TableSource::kModel ? "model" : "probe";
}

const char* VergeStatusName(VergeStatus status) {
  switch (status) {
    case VergeStatus::kConverged:
      return "CONVERGED";
    case VergeStatus::kNotConverged:
      return "NOT_CONVERGED";
    case VergeStatus::kJunctionNotFound:
      return "JUNCTION_NOT_FOUND";
    case VergeStatus::kJointLimit:
      return "JOINT_LIMIT";
    case VergeStatus::kHeadFault:
      return "HEAD_FAULT";
    case VergeStatus::kNoFixation:
      return "NO_FIXATION";
    case VergeStatus::kStereoMismatch:
      return "STEREO_MISMATCH";
  }
  return "?";
}

void VergeOptions::Validate() const {
  VERGE_THROW_IF(max_iterations < 1 || max_iterations > 10000,
                 "VergeOptions.max_iterations must be in [1, 10000], got " << max_iterations);
  VERGE_THROW_IF(!(probe_px > 0.5 && probe_px < 200),
                 "VergeOptions.probe_px must be in (0.5, 200) px, got " << probe_px);
  VERGE_THROW_IF(!(max_step_rad > 0 && max_step_rad <= 1.0),
                 "VergeOptions.max_step_rad must be in (0, 1] rad, got " << max_step_rad);
  VERGE_THROW_IF(window_half_size_px < 4,
                 "VergeOptions.window_half_size_px must be >= 4, got " << window_half_size_px);
  VERGE_THROW_IF(
      !(centring_sigma_px > 0 && centring_sigma_px < 100),
      "VergeOptions.centring_sigma_px must be in (0, 100) px, got " << centring_sigma_px);
  VERGE_THROW_IF(max_lost < 0, "VergeOptions.max_lost must be >= 0");
  VERGE_THROW_IF(settle_frames < 0, "VergeOptions.settle_frames must be >= 0");
  VERGE_THROW_IF(
      !(max_consistency_chi2 >= 0),
      "VergeOptions.max_consistency_chi2 must be >= 0 (0 disables), got " << max_consistency_chi2);
  VERGE_THROW_IF(
      !(calibration_sigma_px >= 0 && calibration_sigma_px < 100),
      "VergeOptions.calibration_sigma_px must be in [0, 100) px, got " << calibration_sigma_px);
}

std::string VergeSummary::BriefReport() const {
  std::ostringstream os;
  os << "verge " << VergeStatusName(status) << " (" << TableSourceName(table.source) << ", "
     << VergenceModeName(table.mode) << "): " << iterations << " iterations, " << frames
     << " frames, " << head_time_s << " s head time, final error " << final_error_px << " px";
  if (consistency_chi2 > 0) os << ", stereo chi2 " << consistency_chi2;
  if (status == VergeStatus::kConverged) {
    os << ", p_in_head (" << p_in_head.x() << ", " << p_in_head.y() << ", " << p_in_head.z()
       << ") m, depth sigma " << std::sqrt(covariance.eigenvalues().real().maxCoeff()) << " m";
  }
  if (!message.empty()) os << "; " << message;
  return os.str();
}

// ---------------------------------------------------------------------------------------
Eigen::Matrix4d ImageJacobian(const HeadCalibration& calibration, const JointVector& q_true,
                              const Vec3& p_in_head) {
  const HeadKinematics k(calibration.geometry);
  Eigen::Matrix4d J;
  k.Residual(q_true, p_in_head, &J, nullptr);
  const Vec4 f(calibration.left.fx, calibration.left.fy, calibration.right.fx,
               calibration.right.fy);
  return f.asDiagonal() * J;
}

Eigen::Matrix4d BehaviourFromJacobian(const Eigen::Matrix4d& J, VergenceMode mode) {
  if (mode == VergenceMode::kIndependent) return -PseudoInverse(J);
  const Eigen::Matrix<double, 4, 3> S = SymmetricSelection();
  const Eigen::Matrix<double, 4, 3> A = J * S;
  // Least squares over the four errors with three DOF.
  const Eigen::JacobiSVD<Eigen::Matrix<double, 4, 3>> svd(
      A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  Eigen::Matrix<double, 3, 4> pinv = Eigen::Matrix<double, 3, 4>::Zero();
  for (int i = 0; i < 3; ++i) {
    if (s[i] > 1e-9 * s[0]) {
      pinv += svd.matrixV().col(i) * (1.0 / s[i]) * svd.matrixU().col(i).transpose();
    }
  }
  return -S * pinv;
}

BehaviourTable ModelBehaviourTable(const HeadCalibration& calibration, const JointVector& q_true,
                                   const Vec3& p_in_head, VergenceMode mode) {
  BehaviourTable t;
  t.image_jacobian = ImageJacobian(calibration, q_true, p_in_head);
  t.M = BehaviourFromJacobian(t.image_jacobian, mode);
  t.source = TableSource::kModel;
  t.mode = mode;
  return t;
}

double DepthSigmaLimit(double range_m, double baseline_m, double vergence_resolution_rad,
                       double centring_sigma_px, double focal_px) {
  const double sigma_angle =
      std::sqrt(vergence_resolution_rad * vergence_resolution_rad / 12.0 +
                (centring_sigma_px / focal_px) * (centring_sigma_px / focal_px));
  return range_m * range_m / baseline_m * std::sqrt(2.0) * sigma_angle;
}

// ---------------------------------------------------------------------------------------
FixationMeasurement MeasureFixation(const HeadCalibration& calibration, const HeadSpec& spec,
                                    const JointVector& encoders, const Vec2& pixel_left,
                                    const Vec2& pixel_right, double centring_sigma_px,
                                    double calibration_sigma_px) {
  FixationMeasurement m;
  const HeadKinematics k(calibration.geometry);
  const JointVector q = k.TrueFromEncoder(encoders);
  const FixationPoint f = k.Fixate(q);
  if (!f.valid) return m;
  // Bearings of the last detection (undistorted normalised coordinates).
  const Vec2 xl = calibration.left.NormalizedFromPixel(pixel_left);
  const Vec2 xr = calibration.right.NormalizedFromPixel(pixel_right);
  const Vec4 xn(xl.x(), xl.y(), xr.x(), xr.y());
  // K(q) refined by one Gauss-Newton step of the point fit (FitFixationPoint, unweighted,
  // from K(q)) on the residual of the last detection: the loop stops within half an encoder
  // count, and that remainder is measured, not unknown.
  FixationFitOptions one_step;
  one_step.max_iterations = 1;
  const FixationFit fit = FitFixationPoint(k, q, xn, f.p_in_head, one_step);
  if (!fit.valid) return m;
  m.p_in_head = fit.p_in_head;
  m.miss_distance_m = f.miss_distance_m;
  // Covariance: encoder quantisation (the shaft is anywhere inside a count: res^2/12) moves
  // the axes, J_K Sigma_q J_K^T; centring noise moves the point off them, through the
  // pseudo-inverse of the residual's Jacobian in p (the step's, at K(q)).
  Eigen::Matrix4d Jq;
  Eigen::Matrix<double, 4, 3> Jp;
  k.Residual(q, f.p_in_head, &Jq, &Jp);
  const Eigen::Matrix<double, 3, 4> Jp_pinv = (Jp.transpose() * Jp).ldlt().solve(Jp.transpose());
  const Vec4 var_q = spec.resolution_rad.array().square() / 12.0;
  const Vec4 var_e = CentringVariance(calibration, centring_sigma_px);
  m.covariance = f.jacobian * var_q.asDiagonal() * f.jacobian.transpose() +
                 Jp_pinv * var_e.asDiagonal() * Jp_pinv.transpose();
  m.observation.encoders = encoders;
  m.observation.xn = xn;
  m.observation.covariance = BearingCovariance(Jq, spec.resolution_rad, var_e);
  m.observation.method = "verging";
  // Consistency: the stereo gate every bearing gets (BearingConsistencyChi2, from K(q)).
  m.consistency_chi2 =
      BearingConsistencyChi2(calibration, m.observation, f.p_in_head, calibration_sigma_px);
  // (+inf when its fit fails: the gate then rejects the pair.)
  m.valid = AllFinite(m.p_in_head) && AllFinite(m.covariance);
  return m;
}

double BearingConsistencyChi2(const HeadCalibration& calibration,
                              const BearingObservation& observation, const Vec3& p_in_head_start,
                              double calibration_sigma_px) {
  const HeadKinematics k(calibration.geometry);
  Eigen::Matrix4d S = observation.covariance;
  S.diagonal() += CentringVariance(calibration, calibration_sigma_px);
  const Eigen::Matrix4d W = S.inverse();
  FixationFitOptions o;
  o.max_iterations = 8;
  o.step_tolerance_m = 1e-9;
  o.relative_step_tolerance = 1e-9;
  o.weight = &W;
  const FixationFit fit = FitFixationPoint(k, k.TrueFromEncoder(observation.encoders),
                                           observation.xn, p_in_head_start, o);
  return fit.valid && std::isfinite(fit.chi2) ? fit.chi2 : std::numeric_limits<double>::infinity();
}

// ---------------------------------------------------------------------------------------
bool ProbeBehaviourTable(HeadDriver& head, JunctionDetector& detector,
                         const HeadCalibration& calibration, const Vec3& p_in_head,
                         const VergeOptions& options, BehaviourTable* table, int* frames,
                         std::string* message) {
  const HeadKinematics k(calibration.geometry);
  const HeadSpec& spec = head.spec();
  const JointVector enc0 = head.ReadEncoders();
  const JointVector q0 = k.TrueFromEncoder(enc0);
  const Eigen::Matrix4d J_model = ImageJacobian(calibration, q0, p_in_head);
  const std::optional<Vec2> pl0 = PredictPixel(calibration, k, q0, p_in_head, Side::kLeft);
  const std::optional<Vec2> pr0 = PredictPixel(calibration, k, q0, p_in_head, Side::kRight);
  if (!pl0 || !pr0) {
    *message = "probing: the junction is behind a camera";
    return false;
  }
  // Controlled DOF as joint-space directions.
  std::vector<JointVector> dofs;
  for (int j = 0; j < 2; ++j) dofs.push_back(JointVector::Unit(j));
  if (options.mode == VergenceMode::kSymmetric) {
    dofs.push_back(JointVector(0, 0, 1, 1));
  } else {
    dofs.push_back(JointVector::Unit(2));
    dofs.push_back(JointVector::Unit(3));
  }
  Eigen::Matrix4d J = Eigen::Matrix4d::Zero();
  for (size_t d = 0; d < dofs.size(); ++d) {
    const Vec4 motion = J_model * dofs[d];
    // Whole counts of the coarsest joint involved, at least one.
    double res = 0.0;
    for (int j = 0; j < 4; ++j) {
      if (dofs[d][j] != 0) res = std::max(res, spec.resolution_rad[j]);
    }
    const double per_rad = std::max(motion.norm(), 1e-9);
    const double counts = std::max(1.0, std::round(options.probe_px / per_rad / res));
    const double delta = counts * res;
    Vec4 e_pm[2];
    double enc_pm[2];
    for (int s = 0; s < 2; ++s) {
      const double sign = s == 0 ? 1.0 : -1.0;
      const JointVector target = enc0 + sign * delta * dofs[d];
      const HeadStatus hs = head.MoveTo(target);
      if (hs != HeadStatus::kOk) {
        *message = std::string("probing: move failed: ") + HeadStatusName(hs);
        head.MoveTo(enc0);
        return false;
      }
      StereoFrame frame;
      const HeadStatus gs = head.Grab(&frame);
      ++*frames;
      if (gs != HeadStatus::kOk) {
        *message = std::string("probing: grab failed: ") + HeadStatusName(gs);
        head.MoveTo(enc0);
        return false;
      }
      const JointVector q = k.TrueFromEncoder(frame.encoders);
      const Vec4 predicted_shift = J_model * (frame.encoders - enc0);
      const PixelDetection dl =
          detector.Detect(frame, Side::kLeft, *pl0 + predicted_shift.head<2>(), q);
      const PixelDetection dr =
          detector.Detect(frame, Side::kRight, *pr0 + predicted_shift.tail<2>(), q);
      if (!dl.found || !dr.found) {
        *message = "probing: junction not found (" + (dl.found ? dr.reason : dl.reason) + ")";
        head.MoveTo(enc0);
        return false;
      }
      e_pm[s] = ErrorFromPixels(calibration, dl.pixel, dr.pixel);
      enc_pm[s] = (frame.encoders - enc0).dot(dofs[d]) / dofs[d].squaredNorm();
    }
    const Vec4 column = (e_pm[0] - e_pm[1]) / (enc_pm[0] - enc_pm[1]);
    if (options.mode == VergenceMode::kSymmetric && d == 2) {
      // J S reproduces the measured symmetric column when both vergence columns are half.
      J.col(2) = J.col(3) = 0.5 * column;
    } else {
      J.col(static_cast<int>(d)) = column;
    }
  }
  const HeadStatus back = head.MoveTo(enc0);
  if (back != HeadStatus::kOk) {
    *message = std::string("probing: return move failed: ") + HeadStatusName(back);
    return false;
  }
  table->image_jacobian = J;
  table->M = BehaviourFromJacobian(J, options.mode);
  table->source = TableSource::kProbe;
  table->mode = options.mode;
  return true;
}

// ---------------------------------------------------------------------------------------
namespace {
// After a move the driver called OK, every encoder must read the commanded count (within
// one count). A stuck encoder or a motor that stopped short would otherwise make K(q)
// silently wrong. Returns "" when the head is where it was sent, else what is wrong.
std::string CheckReached(const HeadDriver& head, const HeadSpec& spec, const JointVector& target) {
  const JointVector enc = head.ReadEncoders();
  static const char* kNames[4] = {"pan", "tilt", "verge_left", "verge_right"};
  for (int j = 0; j < 4; ++j) {
    const double counts = std::abs(enc[j] - target[j]) / spec.resolution_rad[j];
    if (!(counts <= 1.5)) {
      std::ostringstream os;
      os << kNames[j] << " encoder reads " << enc[j] << " rad after a move to " << target[j]
         << " rad (" << counts << " counts off): stuck encoder or motor stopped short";
      return os.str();
    }
  }
  return "";
}
}  // namespace

namespace {

// Why a verging run stops early: the status and the message of the summary.
struct Stop {
  VergeStatus status;
  std::string message;
};

// Moves to `target` and checks that every encoder reads it; the messages start with
// `failed` (the driver refused) or `off` (an encoder reads elsewhere).
std::optional<Stop> MoveAndCheck(HeadDriver& head, const HeadSpec& spec, const JointVector& target,
                                 const char* failed, const char* off) {
  const HeadStatus hs = head.MoveTo(target);
  if (hs != HeadStatus::kOk) {
    return Stop{FromHead(hs), std::string(failed) + ": " + HeadStatusName(hs)};
  }
  if (const std::string bad = CheckReached(head, spec, target); !bad.empty()) {
    return Stop{VergeStatus::kHeadFault, std::string(off) + ": " + bad};
  }
  return std::nullopt;
}

// Step 1: the encoder target that fixates the predicted point (both vergence encoders moved
// together in the symmetric mode), inside the joint range.
std::optional<Stop> PointingTarget(const HeadKinematics& k, const HeadSpec& spec,
                                   const Vec3& p_in_head_predicted, VergenceMode mode,
                                   JointVector* target) {
  const std::optional<JointVector> q_point = k.InverseFixate(p_in_head_predicted);
  if (!q_point) return Stop{VergeStatus::kNoFixation, "the predicted point cannot be fixated"};
  *target = k.EncoderFromTrue(*q_point);
  if (mode == VergenceMode::kSymmetric) {
    const double v = 0.5 * ((*target)[kVergeLeft] + (*target)[kVergeRight]);
    const double half = 0.5 * ((*target)[kVergeLeft] - (*target)[kVergeRight]);
    (*target)[kVergeLeft] = v + half;
    (*target)[kVergeRight] = v - half;
  }
  if (!WithinLimits(spec, *target)) {
    return Stop{VergeStatus::kJointLimit, "the pointing target is outside the joint range"};
  }
  return std::nullopt;
}

// Mount pitch and roll (in the calibration) can keep the optical axes from meeting: at the
// best fixation each camera then sees the point off its centre, where the model projects
// K(q) (about +-half the skew angle vertically). The loop servos to those pixels, not to the
// centres, which no joint setting reaches (it would dither on the remainder).
Vec4 TargetError(const HeadCalibration& calibration, const HeadKinematics& k,
                 const JointVector& q) {
  Vec4 target_error = Vec4::Zero();
  if (const FixationPoint f = k.Fixate(q); f.valid) {
    const auto tl = PredictPixel(calibration, k, q, f.p_in_head, Side::kLeft);
    const auto tr = PredictPixel(calibration, k, q, f.p_in_head, Side::kRight);
    if (tl && tr) target_error = ErrorFromPixels(calibration, *tl, *tr);
  }
  return target_error;
}

// The settled loop's measurement into the summary: the fixation, its covariance and
// bearing, gated on stereo consistency.
std::optional<Stop> RecordFixation(const HeadCalibration& calibration, const HeadSpec& spec,
                                   const JointVector& enc, const PixelDetection& dl,
                                   const PixelDetection& dr, const VergeOptions& options,
                                   VergeSummary* sum) {
  const double sigma = std::max({dl.sigma_px, dr.sigma_px, 1e-6});
  const FixationMeasurement m =
      MeasureFixation(calibration, spec, enc, dl.pixel, dr.pixel,
                      std::max(sigma, options.centring_sigma_px), options.calibration_sigma_px);
  if (!m.valid) return Stop{VergeStatus::kNoFixation, "the optical axes do not meet"};
  sum->consistency_chi2 = m.consistency_chi2;
  if (options.max_consistency_chi2 > 0 && m.consistency_chi2 > options.max_consistency_chi2) {
    std::ostringstream os;
    os << "the left and right detections are not one point: consistency chi2 " << m.consistency_chi2
       << " > " << options.max_consistency_chi2 << " (the cameras locked onto different features)";
    return Stop{VergeStatus::kStereoMismatch, os.str()};
  }
  sum->p_in_head = m.p_in_head;
  sum->covariance = m.covariance;
  sum->miss_distance_m = m.miss_distance_m;
  sum->observation = m.observation;
  sum->observation.junction_id = options.junction_id;
  sum->point.junction_id = options.junction_id;
  sum->point.p_in_head = m.p_in_head;
  sum->point.covariance = m.covariance;
  sum->point.method = "verging";
  return std::nullopt;
}

// The correction in whole encoder counts, scaled to at most max_step_rad on any joint
// (and rounded to counts again).
JointVector LimitedStep(const Eigen::Matrix<double, 4, 1>& counts, const HeadSpec& spec,
                        double max_step_rad) {
  JointVector dq = counts.cwiseProduct(spec.resolution_rad);
  const double n = dq.cwiseAbs().maxCoeff();
  if (n > max_step_rad) {
    dq *= max_step_rad / n;
    for (int j = 0; j < 4; ++j) {
      dq[j] = std::round(dq[j] / spec.resolution_rad[j]) * spec.resolution_rad[j];
    }
  }
  return dq;
}

}  // namespace

VergeSummary Verge(HeadDriver& head, JunctionDetector& detector, const HeadCalibration& calibration,
                   const Vec3& p_in_head_predicted, const VergeOptions& options) {
  options.Validate();
  VergeSummary sum;
  const double t0 = head.HeadTime();
  const HeadSpec& spec = head.spec();
  const HeadKinematics k(calibration.geometry);
  auto finish = [&](VergeStatus status, const std::string& message) {
    sum.status = status;
    if (!message.empty()) sum.message = message;
    sum.head_time_s = head.HeadTime() - t0;
    options.logger.Debug(sum.BriefReport());
    return sum;
  };
  auto stop = [&](const Stop& s) { return finish(s.status, s.message); };
  sum.table.mode = options.mode;
  sum.table.source = options.table;

  // 1. Point the head at the predicted junction.
  JointVector target;
  if (auto s = PointingTarget(k, spec, p_in_head_predicted, options.mode, &target)) return stop(*s);
  if (auto s = MoveAndCheck(head, spec, target, "pointing move failed", "pointing move"))
    return stop(*s);
  JointVector enc = head.ReadEncoders();
  std::optional<Vec2> pl =
      PredictPixel(calibration, k, k.TrueFromEncoder(enc), p_in_head_predicted, Side::kLeft);
  std::optional<Vec2> pr =
      PredictPixel(calibration, k, k.TrueFromEncoder(enc), p_in_head_predicted, Side::kRight);
  if (!pl || !pr) return finish(VergeStatus::kNoFixation, "the junction is behind a camera");

  // 2. The behaviour table.
  if (options.table == TableSource::kProbe) {
    std::string message;
    if (!ProbeBehaviourTable(head, detector, calibration, p_in_head_predicted, options, &sum.table,
                             &sum.frames, &message)) {
      const bool lost = message.find("not found") != std::string::npos;
      return finish(lost ? VergeStatus::kJunctionNotFound : VergeStatus::kHeadFault, message);
    }
  } else {
    sum.table =
        ModelBehaviourTable(calibration, k.TrueFromEncoder(enc), p_in_head_predicted, options.mode);
  }

  // 3. The closed loop.
  int lost = 0, settled = 0;
  Vec2 last_l = *pl, last_r = *pr;
  for (int it = 0;; ++it) {
    StereoFrame frame;
    const HeadStatus hs = head.Grab(&frame);
    ++sum.frames;
    if (hs != HeadStatus::kOk) {
      return finish(FromHead(hs), std::string("grab failed: ") + HeadStatusName(hs));
    }
    enc = frame.encoders;
    const JointVector q = k.TrueFromEncoder(enc);
    const PixelDetection dl = detector.Detect(frame, Side::kLeft, *pl, q);
    const PixelDetection dr = detector.Detect(frame, Side::kRight, *pr, q);
    if (!dl.found || !dr.found) {
      if (++lost > options.max_lost) {
        return finish(VergeStatus::kJunctionNotFound,
                      std::string(dl.found ? "right" : "left") +
                          " camera: " + (dl.found ? dr.reason : dl.reason));
      }
      continue;  // grab again at the same position
    }
    lost = 0;
    last_l = dl.pixel;
    last_r = dr.pixel;
    sum.final_error = ErrorFromPixels(calibration, dl.pixel, dr.pixel);
    sum.final_error_px = sum.final_error.cwiseAbs().maxCoeff();
    sum.encoders = enc;

    // Model table around the current estimate of the point.
    if (options.table == TableSource::kModel && options.update_model_table) {
      const FixationPoint f = k.Fixate(q);
      const Vec3 p =
          (f.valid && (f.p_in_head - p_in_head_predicted).norm() < 0.5 * p_in_head_predicted.norm())
              ? f.p_in_head
              : p_in_head_predicted;
      sum.table = ModelBehaviourTable(calibration, q, p, options.mode);
    }
    const JointVector dq = sum.table.M * (sum.final_error - TargetError(calibration, k, q));
    Eigen::Matrix<double, 4, 1> counts;
    for (int j = 0; j < 4; ++j) counts[j] = std::round(dq[j] / spec.resolution_rad[j]);
    settled = counts.cwiseAbs().maxCoeff() <= 1.0 ? settled + 1 : 0;
    const bool settled_enough = options.settle_frames > 0 && settled >= options.settle_frames;
    if (counts.isZero() || settled_enough) {
      if (auto s = RecordFixation(calibration, spec, enc, dl, dr, options, &sum)) return stop(*s);
      return finish(VergeStatus::kConverged,
                    counts.isZero() ? "" : "settled within one count (noise-limited)");
    }
    if (it >= options.max_iterations) {
      return finish(
          VergeStatus::kNotConverged,
          "no convergence after " + std::to_string(options.max_iterations) + " iterations");
    }
    target = enc + LimitedStep(counts, spec, options.max_step_rad);
    if (!WithinLimits(spec, target)) {
      return finish(VergeStatus::kJointLimit, "a correction leaves the joint range");
    }
    if (auto s = MoveAndCheck(head, spec, target, "move failed", "correction move"))
      return stop(*s);
    ++sum.iterations;
    // Track: the next window sits at the last detection moved by the predicted motion.
    const Vec4 shift = sum.table.image_jacobian * (head.ReadEncoders() - enc);
    pl = last_l + shift.head<2>();
    pr = last_r + shift.tail<2>();
    const double margin = -options.window_half_size_px;
    if (!calibration.left.InImage(*pl, margin) || !calibration.right.InImage(*pr, margin)) {
      return finish(VergeStatus::kJunctionNotFound, "the junction left the image");
    }
  }
}

}  // namespace verge::measurement
