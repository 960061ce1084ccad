#include "verge/localization/localizer.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <set>
#include <sstream>
#include <tuple>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// P(X >= k) for X ~ Binomial(n, q): the chance of at least k misses in n searches at the
// miss rate q.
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

// Squared Mahalanobis distance of a whitened residual r with whitened Jacobian H under
// pose covariance P: r^T (I + A A^T + s H P H^T)^-1 r, with s = +1 for an innovation (the
// measurement is not yet in P) and s = -1 for a residual of a measurement inside P; A is
// the residual's whitened sensitivity to the calibration error (CalibrationSensitivity,
// 0 columns when the calibration is taken as exact).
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

}  // namespace

const char* LocalizationStatusName(LocalizationStatus status) {
  switch (status) {
    case LocalizationStatus::kOk:
      return "OK";
    case LocalizationStatus::kDegraded:
      return "DEGRADED";
    case LocalizationStatus::kLost:
      return "LOST";
    case LocalizationStatus::kRejected:
      return "REJECTED";
  }
  return "?";
}

Mat6 DiagonalCovariance(double sigma_translation_m, double sigma_rotation_rad) {
  Vec6 d;
  d << Vec3::Constant(sigma_translation_m * sigma_translation_m),
      Vec3::Constant(sigma_rotation_rad * sigma_rotation_rad);
  return d.asDiagonal();
}

void LocalizerOptions::Validate() const {
  VERGE_THROW_IF(max_junctions < 1,
                 "LocalizerOptions.max_junctions must be >= 1, got " << max_junctions);
  VERGE_THROW_IF(max_attempts < max_junctions,
                 "LocalizerOptions.max_attempts must be >= max_junctions, got " << max_attempts);
  VERGE_THROW_IF(
      min_junctions < 2 || min_junctions > max_junctions,
      "LocalizerOptions.min_junctions must be in [2, max_junctions], got " << min_junctions);
  VERGE_THROW_IF(initial_batch < 2,
                 "LocalizerOptions.initial_batch must be >= 2, got " << initial_batch);
  VERGE_THROW_IF(batch < 1, "LocalizerOptions.batch must be >= 1, got " << batch);
  VERGE_THROW_IF(!(gate_probability > 0.5 && gate_probability < 1),
                 "LocalizerOptions.gate_probability must be in (0.5, 1), got " << gate_probability);
  VERGE_THROW_IF(!(consistency_probability > 0.5 && consistency_probability < 1),
                 "LocalizerOptions.consistency_probability must be in (0.5, 1), got "
                     << consistency_probability);
  VERGE_THROW_IF(!(max_outlier_fraction >= 0 && max_outlier_fraction < 1),
                 "LocalizerOptions.max_outlier_fraction must be in [0, 1)");
  VERGE_THROW_IF(!(guess_sigma_translation_m > 0) || !(guess_sigma_rotation_rad > 0),
                 "LocalizerOptions.guess_sigma_* must be positive");
  VERGE_THROW_IF(!(target_sigma_translation_m >= 0),
                 "LocalizerOptions.target_sigma_translation_m must be >= 0");
  VERGE_THROW_IF(
      !(min_search_half_size_px > 0) || !(max_search_half_size_px >= min_search_half_size_px),
      "LocalizerOptions: need 0 < min_search_half_size_px <= max_search_half_size_px");
  solver.Validate();
  selection.Validate();
  coarse.Validate();
}

std::string LocalizationSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  const double st = std::sqrt(std::max(0.0, covariance.topLeftCorner<3, 3>().trace()));
  const double sr = std::sqrt(std::max(0.0, covariance.bottomRightCorner<3, 3>().trace()));
  os << LocalizationStatusName(status) << " (" << method << "): " << junctions_used.size()
     << " junctions used, " << junctions_rejected.size() << " rejected, " << junctions.size()
     << " tried; sigma " << st * 1e3 << " mm, " << RadToDeg(sr) << " deg; head " << head_time_s
     << " s, compute " << compute_time_s * 1e3 << " ms";
  if (!reason.empty()) os << "; " << reason;
  return os.str();
}

// The report of a coarse or probe measurement of candidate c; status prefix + MeasureStatus.
JunctionReport ReportOf(const Candidate& c, const JunctionMeasurement& m, const char* prefix) {
  JunctionReport rep;
  rep.junction_id = c.junction_id;
  rep.head_time_s = m.head_time_s;
  rep.distance_m = c.distance_m;
  rep.message = m.message;
  rep.status = std::string(prefix) + MeasureStatusName(m.status);
  return rep;
}

// A measurement of some junction (which one is not trusted): the raw observation and the
// point it triangulates to in the head frame (metres).
struct PooledObservation {
  PoseMeasurement measurement;
  Vec3 p_in_head = Vec3::Zero();
};

struct Localizer::Impl {
  std::shared_ptr<const JunctionMap> map;
  std::shared_ptr<JunctionMeasurer> measurer;
  measurement::HeadCalibration calibration;
  measurement::HeadSpec spec;
  LocalizerOptions options;
  bool has_estimate = false;
  Pose3 estimate = Pose3::Identity();
  Mat6 estimate_covariance = Mat6::Identity();
  // The calibration the measurer reads its pixels through (the one given); `calibration`
  // departs from it once refined along a walk (LocalizerOptions::refine_calibration).
  measurement::HeadCalibration measured_with{};
  bool refined = false;

  // A measurement as this localiser's calibration reads it (its bearing's pixels read
  // again through the refined intrinsics once the calibration was refined).
  JunctionMeasurement Read(JunctionMeasurement m) const {
    if (refined && m.status == MeasureStatus::kOk && m.kind == PoseMeasurement::Kind::kBearing)
      m.bearing = RereadBearing(m.bearing, measured_with, calibration);
    return m;
  }

  // 3-sigma radius (px) of the predicted pixel of candidate c under pose covariance P.
  double PredictedRadiusPx(const Candidate& c, const Pose3& world_T_robot, const Mat6& P) const {
    measurement::BearingObservation probe;
    probe.encoders = c.encoders;
    probe.covariance = Eigen::Matrix4d::Identity();  // unwhitened Jacobian
    Eigen::Matrix<double, Eigen::Dynamic, 6> J;
    WhitenedResidual(PoseMeasurement::Bearing(c.p_in_world, probe), calibration, world_T_robot, &J);
    const Eigen::Matrix4d S = J * P * J.transpose();
    return 3.0 * std::sqrt(std::max(S.diagonal().maxCoeff(), 0.0)) * calibration.left.fx;
  }
  // The fine stage (the sequential loop), from `guess`, skipping the junctions in `tried`.
  // Appends every successful measurement (used, gated or rejected) to `observations` when
  // not null, with the head-frame point it triangulates to.
  LocalizationSummary Fine(const Pose3& guess, const Mat6& guess_covariance, std::set<int> tried,
                           int attempted, std::vector<PooledObservation>* observations = nullptr,
                           int max_attempts = 0) const;
  // The head-frame point a measurement sees (pose independent); false when it cannot be
  // triangulated. p_in_head_start: where the junction was predicted.
  bool HeadPoint(const JunctionMeasurement& m, const Vec3& p_in_head_start, Vec3* p_in_head) const {
    if (m.kind == PoseMeasurement::Kind::kPoint) {
      *p_in_head = m.point.p_in_head;
      return AllFinite(*p_in_head);
    }
    return TriangulateBearing(calibration, m.bearing, p_in_head_start, p_in_head);
  }
  // Whether some CAD junction explains observation `ob` under world_T_robot with tangent
  // covariance P: the squared Mahalanobis distance of its innovation (measurement plus
  // pose uncertainty) within the gate for the measurement's dimension.
  bool Explained(const PooledObservation& ob, const Pose3& world_T_robot, const Mat6& P) const;
};

Localizer::Localizer(std::shared_ptr<const JunctionMap> map,
                     std::shared_ptr<JunctionMeasurer> measurer,
                     measurement::HeadCalibration calibration, measurement::HeadSpec spec,
                     LocalizerOptions options) {
  VERGE_THROW_IF(!map, "Localizer: null junction map");
  VERGE_THROW_IF(!measurer, "Localizer: null measurer");
  options.Validate();
  calibration.left.Validate("Localizer calibration.left");
  calibration.right.Validate("Localizer calibration.right");
  impl_ = std::make_unique<Impl>(Impl{std::move(map), std::move(measurer), std::move(calibration),
                                      std::move(spec), std::move(options)});
  impl_->measured_with = impl_->calibration;
}

Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;
void ComposeOdometry(const Pose3& world_T_previous, const Mat6& previous_covariance,
                     const Pose3& previous_T_current, const Mat6& odometry_covariance,
                     Pose3* world_T_current, Mat6* current_covariance) {
  VERGE_THROW_IF(!AllFinite(previous_T_current.matrix()) || !AllFinite(odometry_covariance),
                 "ComposeOdometry: odometry pose or covariance is not finite");
  const Pose3 current = world_T_previous * previous_T_current;
  // The previous error moves the end point by -[R t_delta]x dtheta; the odometry noise
  // rotates into the world by R_previous (translation) and R_current (rotation).
  Mat6 A = Mat6::Identity();
  A.block<3, 3>(0, 3) = -Skew(world_T_previous.linear() * previous_T_current.translation());
  Mat6 B = Mat6::Zero();
  B.block<3, 3>(0, 0) = world_T_previous.linear();
  B.block<3, 3>(3, 3) = current.linear();
  Mat6 P = A * previous_covariance * A.transpose() + B * odometry_covariance * B.transpose();
  *current_covariance = 0.5 * (P + P.transpose());
  *world_T_current = current;
}

void Localizer::SetEstimate(const Pose3& world_T_robot, const Mat6& covariance) {
  VERGE_THROW_IF(!AllFinite(world_T_robot.matrix()) || !AllFinite(covariance),
                 "Localizer::SetEstimate: pose or covariance is not finite");
  impl_->estimate = world_T_robot;
  impl_->estimate_covariance = 0.5 * (covariance + covariance.transpose());
  impl_->has_estimate = true;
}

void Localizer::AddOdometry(const Pose3& previous_T_current, const Mat6& odometry_covariance) {
  VERGE_THROW_IF(!impl_->has_estimate,
                 "Localizer::AddOdometry: no estimate yet (call SetEstimate first)");
  ComposeOdometry(impl_->estimate, impl_->estimate_covariance, previous_T_current,
                  odometry_covariance, &impl_->estimate, &impl_->estimate_covariance);
}

LocalizationSummary Localizer::LocalizeTracked() {
  if (!impl_->has_estimate) {
    LocalizationSummary out;
    out.status = LocalizationStatus::kLost;
    out.reason = "no estimate to start from: call SetEstimate with a first guess";
    return out;
  }
  LocalizationSummary out = Localize(impl_->estimate, impl_->estimate_covariance);
  if (out.usable()) {
    impl_->estimate = out.world_T_robot;
    impl_->estimate_covariance = out.covariance;
  }
  return out;
}

bool Localizer::has_estimate() const { return impl_->has_estimate; }
Pose3 Localizer::estimate() const {
  return impl_->has_estimate ? impl_->estimate : Pose3::Identity();
}
Mat6 Localizer::estimate_covariance() const { return impl_->estimate_covariance; }

const LocalizerOptions& Localizer::options() const { return impl_->options; }
const measurement::HeadCalibration& Localizer::calibration() const { return impl_->calibration; }

LocalizationSummary Localizer::Localize(const Pose3& world_T_robot_guess) {
  return Localize(world_T_robot_guess, DiagonalCovariance(impl_->options.guess_sigma_translation_m,
                                                          impl_->options.guess_sigma_rotation_rad));
}

LocalizationSummary Localizer::Localize(const Pose3& guess, const Mat6& guess_covariance) {
  LocalizationSummary out = LocalizeOnce(guess, guess_covariance);
  // The calibration's posterior becomes the next fix's prior. Only OK fixes: a DEGRADED
  // one does not determine its pose, so its calibration estimate is not worth adopting.
  // The next fix's pose prior (this estimate composed with the odometry) is correlated
  // with this calibration estimate; the correlation is dropped, which is harmless while the
  // odometry's noise (centimetres per stop) dwarfs the fix's (sub-millimetre).
  if (impl_->options.refine_calibration && out.status == LocalizationStatus::kOk &&
      out.calibration_error.size() == measurement::kCalibrationErrorSize &&
      out.calibration_error_covariance.rows() == measurement::kCalibrationErrorSize) {
    measurement::HeadCalibration refined =
        measurement::PerturbedCalibration(impl_->calibration, out.calibration_error);
    refined.error_covariance = out.calibration_error_covariance;
    refined.vergence_zero_sigma_rad = Eigen::Vector2d(
        std::sqrt(refined.error_covariance(0, 0)),
        std::sqrt(refined.error_covariance(measurement::kCalibrationErrorPerCamera,
                                           measurement::kCalibrationErrorPerCamera)));
    if (measurement::CheckErrorCovariance(refined.error_covariance).empty()) {
      impl_->calibration = std::move(refined);
      impl_->refined = true;
    }
  }
  return out;
}

LocalizationSummary Localizer::LocalizeOnce(const Pose3& guess, const Mat6& guess_covariance) {
  const Impl& s = *impl_;
  const LocalizerOptions& o = s.options;
  VERGE_THROW_IF(!AllFinite(guess.matrix()), "Localizer::Localize: non-finite guess");
  Eigen::MatrixXd check;
  VERGE_THROW_IF(!SqrtInformation(guess_covariance, &check),
                 "Localizer::Localize: the guess covariance is not symmetric positive definite");
  // The fine stage first: from a good guess it is all there is to do. Its measurements are
  // kept: they are of real junctions, if not of the ones predicted.
  std::vector<PooledObservation> pooled;
  LocalizationSummary fine = s.Fine(guess, guess_covariance, {}, 0, &pooled);
  const size_t fine_pooled = pooled.size();
  if (!o.coarse.enabled) return fine;
  // The coarse stage when the guess is too poor for the fine windows (the median predicted
  // 3-sigma radius of the candidates beyond the largest window), whether or not the fine
  // stage found a fix: from such a guess a consistent fix may be a periodic copy of the
  // truth (the window held the neighbouring junction each time), so a usable fix only
  // competes with the coarse hypotheses below.
  const std::vector<Candidate> candidates =
      PredictCandidates(*s.map, s.calibration, s.spec, guess, o.selection, {});
  std::vector<double> radii;
  for (const Candidate& c : candidates) {
    radii.push_back(s.PredictedRadiusPx(c, guess, guess_covariance));
  }
  if (radii.empty()) return fine;
  std::nth_element(radii.begin(), radii.begin() + static_cast<long>(radii.size() / 2), radii.end());
  if (radii[radii.size() / 2] <= o.max_search_half_size_px && fine.usable()) return fine;
  const auto t_start = Clock::now();
  Clock::duration measuring{0};
  Eigen::MatrixXd prior_sqrt;
  SqrtInformation(guess_covariance, &prior_sqrt);
  const std::vector<int> order =
      OrderVisits(candidates,
                  SelectDOptimal(candidates, prior_sqrt.transpose() * prior_sqrt,
                                 std::min(2 * o.coarse.junctions, o.max_attempts)),
                  s.measurer->CurrentEncoders(), s.spec);
  // The points: those the fine stage from the guess measured (real junctions, if not the
  // predicted ones; no head time), then the coarse stage's own until it has
  // CoarseOptions::junctions of them or has tried twice as many. A point within 2 cm of one
  // already there is the same junction again and is not added twice.
  std::vector<CoarsePoint> points;
  auto add_point = [&](const Vec3& p_in_head) {
    const Vec3 p = s.calibration.robot_T_head * p_in_head;
    for (const CoarsePoint& q : points)
      if ((q.p_in_robot - p).norm() < 0.02) return;
    points.push_back({p, p_in_head.norm()});
  };
  for (const PooledObservation& ob : pooled) add_point(ob.p_in_head);
  int coarse_ok = 0;
  std::vector<JunctionReport> reports;
  double head_time = 0.0;
  const Pose3 world_T_head = guess * s.calibration.robot_T_head;
  int done = 0;
  for (int idx : order) {
    if (coarse_ok >= o.coarse.junctions) break;
    const Candidate& c = candidates[idx];
    const auto t0 = Clock::now();
    const JunctionMeasurement m = s.Read(s.measurer->Measure(
        c.junction_id, c.p_in_world, world_T_head, o.coarse.search_half_size_px));
    measuring += Clock::now() - t0;
    head_time += m.head_time_s;
    JunctionReport rep = ReportOf(c, m, "coarse_");
    if (o.progress) o.progress(static_cast<size_t>(++done), order.size(), "localize (coarse)");
    if (m.status == MeasureStatus::kOk) {
      Vec3 p_in_head = Vec3::Zero();
      if (s.HeadPoint(m, c.p_in_head, &p_in_head)) {
        ++coarse_ok;
        add_point(p_in_head);
        const PoseMeasurement pm = m.kind == PoseMeasurement::Kind::kBearing
                                       ? PoseMeasurement::Bearing(c.p_in_world, m.bearing)
                                       : PoseMeasurement::Point(c.p_in_world, m.point);
        pooled.push_back({pm, p_in_head});
      }
    }
    reports.push_back(rep);
  }
  const CoarseResult coarse = AlignPoints(*s.map, points, guess, guess_covariance, o.coarse);
  o.logger.Info("localize: " + coarse.message);
  double compute = Seconds(Clock::now() - t_start - measuring);
  LocalizationSummary out = fine;
  out.junctions.insert(out.junctions.end(), reports.begin(), reports.end());
  out.head_time_s += head_time;
  out.compute_time_s += compute;
  if (coarse.hypotheses.empty() && !fine.usable()) {
    out.reason = fine.reason + "; " + coarse.message;
    return out;
  }
  // A poorly determined fix from a poor guess that no coarse hypothesis confirms: where the
  // measurements leave the pose loose, the solution is the guess's prior, and the guess is
  // poor (FarGuess seed 14: 4 junctions on one wall, DEGRADED 1.06 m off with a 0.20 m
  // sigma). LOST, never usable.
  if (coarse.hypotheses.empty() && fine.status == LocalizationStatus::kDegraded) {
    out.status = LocalizationStatus::kLost;
    out.world_T_robot = guess;
    out.covariance = guess_covariance;
    out.covariance_xyzrpy = CovarianceXyzRpy(guess, guess_covariance);
    out.reason = "the fix from the guess is poorly determined (" + fine.reason +
                 ") and the coarse stage cannot confirm it: " + coarse.message;
    return out;
  }
  // The fine stage from each hypothesis (the coarse pose, with the coarse uncertainty). A
  // fix counts when usable and inside the first guess's 99.9 % ellipsoid (otherwise it is a
  // consistent mis-association). Every measurement of every stage is pooled: each is of a
  // real junction, so the true pose explains (almost) all of them, and a wrong pose of a
  // periodic structure fails on those near the ends of the period or on other walls.
  const Mat6 guess_information = guess_covariance.inverse();
  const double same_gate = ChiSquareQuantile(0.999, 6);
  const int margin = o.coarse.min_explained_margin;
  // Evidence against a pose: the pooled measurements no CAD junction explains under it,
  // plus (for a fix) the discriminating junctions it predicted and that were not found.
  auto unexplained = [&](const Pose3& pose, const Mat6& P) {
    int n = 0;
    for (const PooledObservation& ob : pooled) n += s.Explained(ob, pose, P) ? 0 : 1;
    return n;
  };
  struct Trial {
    LocalizationSummary fix;
    int hypothesis = -1;  // index into coarse.hypotheses; -1: the fine stage from the guess
    bool counts = false;  // usable and inside the first guess's ellipsoid
    int missed = 0;       // its discriminating predictions (probes below) NOT_FOUND
    int against = 0;      // unexplained (final pool) + missed
    // pooled[pool_begin, pool_end): the measurements its own fine stage made.
    size_t pool_begin = 0, pool_end = 0;
  };
  std::vector<Trial> trials;
  if (fine.usable()) {
    Trial t;
    t.fix = fine;
    t.pool_end = fine_pooled;
    const Vec6 moved = TangentBetween(guess, fine.world_T_robot);
    t.counts = moved.dot(guess_information * moved) <= same_gate;
    trials.push_back(std::move(t));
  }
  std::vector<bool> pending(coarse.hypotheses.size(), true);
  std::vector<int> screened(coarse.hypotheses.size(), 0);  // unexplained under the hypothesis
  // Fine stages from the hypotheses, the most promising first (fewest pooled measurements
  // left unexplained by the coarse pose with the coarse uncertainty), while one may still
  // compete with the best fix so far: the head only visits what can change the decision.
  // A hypothesis inside the 99.9 % region of a fix already made would converge to it.
  const int trial_attempts = o.max_junctions + 4;
  for (;;) {
    int best_fix = -1;
    for (size_t i = 0; i < trials.size(); ++i) {
      if (!trials[i].counts) continue;
      trials[i].against =
          trials[i].missed + unexplained(trials[i].fix.world_T_robot, trials[i].fix.covariance);
      if (best_fix < 0 || trials[i].against < trials[best_fix].against)
        best_fix = static_cast<int>(i);
    }
    int next = -1;
    for (size_t h = 0; h < coarse.hypotheses.size(); ++h) {
      if (!pending[h]) continue;
      const Pose3& hp = coarse.hypotheses[h].world_T_robot;
      bool duplicate = false;
      for (const Trial& t : trials) {
        if (!t.counts) continue;
        const Vec6 d = TangentBetween(t.fix.world_T_robot, hp);
        const Mat6 S = t.fix.covariance + coarse.covariance;
        duplicate = duplicate || d.dot(S.ldlt().solve(d)) <= same_gate;
      }
      if (duplicate) {
        pending[h] = false;
        continue;
      }
      screened[h] = unexplained(hp, coarse.covariance);
      if (next < 0 || screened[h] < screened[next]) next = static_cast<int>(h);
    }
    if (next < 0) break;
    if (best_fix >= 0 && screened[next] >= trials[best_fix].against + margin) break;
    pending[next] = false;
    Trial t;
    t.hypothesis = next;
    t.pool_begin = pooled.size();
    t.fix = s.Fine(coarse.hypotheses[next].world_T_robot, coarse.covariance, {}, 0, &pooled,
                   trial_attempts);
    t.pool_end = pooled.size();
    const Vec6 moved = TangentBetween(guess, t.fix.world_T_robot);
    t.counts = t.fix.usable() && moved.dot(guess_information * moved) <= same_gate;
    if (t.fix.usable() && !t.counts) {
      t.fix.status = LocalizationStatus::kRejected;
      t.fix.reason =
          "the fix lies outside the first guess's stated uncertainty (" + t.fix.reason + ")";
    }
    trials.push_back(std::move(t));
  }
  // The winner: the counting fix with the least evidence against it (ties: more junctions
  // used). Every other distinct counting fix (beyond the 99.9 % ellipsoid of the two
  // covariances) must be CLEARLY worse, on both counts:
  //  - at least min_explained_margin more evidence against it (unexplained pooled
  //    measurements plus its discriminating predictions not found), and
  //  - at least min_explained_margin pooled measurements that the winner explains and it
  //    does not: positive evidence for the winner. A fix that was never put to the test
  //    (none of its own discriminating predictions probed) has nothing against it, and
  //    the others' failed probes are no evidence for it.
  // Otherwise it is a rival: probed further, and the fix is refused (LOST) while one remains.
  // explained[i][k]: pooled measurement k is explained under trial i's fix.
  std::vector<std::vector<char>> explained;
  auto support = [&](int a, int b) {  // pooled measurements explained by a and not by b
    int n = 0;
    for (size_t k = 0; k < pooled.size(); ++k)
      n += explained[static_cast<size_t>(a)][k] && !explained[static_cast<size_t>(b)][k] ? 1 : 0;
    return n;
  };
  auto distinct_from = [&](int a, int b) {
    const Vec6 d = TangentBetween(trials[a].fix.world_T_robot, trials[b].fix.world_T_robot);
    const Mat6 S = trials[a].fix.covariance + trials[b].fix.covariance;
    return !AllFinite(d) || d.dot(S.ldlt().solve(d)) > same_gate;
  };
  // Whether trial b is clearly worse than the winner w.
  auto clearly_worse = [&](int w, int b) {
    return trials[b].against >= trials[w].against + margin && support(w, b) >= margin;
  };
  int winner = -1, rival = -1;
  std::vector<int> rivals;  // every distinct counting fix not clearly worse than the winner
  auto decide = [&]() {
    winner = rival = -1;
    rivals.clear();
    explained.assign(trials.size(), std::vector<char>(pooled.size(), 0));
    for (size_t i = 0; i < trials.size(); ++i) {
      Trial& t = trials[i];
      if (!t.counts) continue;
      int unexplained_here = 0;
      for (size_t k = 0; k < pooled.size(); ++k) {
        explained[i][k] = s.Explained(pooled[k], t.fix.world_T_robot, t.fix.covariance) ? 1 : 0;
        unexplained_here += explained[i][k] ? 0 : 1;
      }
      t.against = t.missed + unexplained_here;
      if (winner < 0 || t.against < trials[winner].against ||
          (t.against == trials[winner].against &&
           t.fix.junctions_used.size() > trials[winner].fix.junctions_used.size())) {
        winner = static_cast<int>(i);
      }
    }
    if (winner < 0) return;
    for (size_t i = 0; i < trials.size(); ++i) {
      const int b = static_cast<int>(i);
      if (b == winner || !trials[i].counts || !distinct_from(winner, b)) continue;
      if (clearly_worse(winner, b)) continue;
      rivals.push_back(b);
      // The strongest rival: least evidence against it, then most support over the winner.
      if (rival < 0 || trials[i].against < trials[rival].against ||
          (trials[i].against == trials[rival].against &&
           support(b, winner) > support(rival, winner))) {
        rival = b;
      }
    }
  };
  // Active disambiguation (the paper's one junction at a time): while a rival remains,
  // each contender (the winner and every rival: distinct fixes not clearly worse) verges on
  // the junctions it predicts where other contenders put no junction, most discriminating
  // first. Found, the measurement is pooled (explained by the one, not by the others); not
  // found, it counts against the contender that predicted it.
  double probe_head = 0.0;
  std::vector<JunctionReport> probe_reports;
  std::vector<std::set<int>> probed(trials.size());  // per fix: the same id elsewhere is
                                                     // another place
  decide();
  for (int round = 0; round < o.coarse.probe_rounds && rival >= 0; ++round) {
    std::vector<int> contenders = {winner};
    contenders.insert(contenders.end(), rivals.begin(), rivals.end());
    int measured_now = 0;
    for (int ai : contenders) {
      Trial& a = trials[ai];
      const std::vector<Candidate> cs =
          PredictCandidates(*s.map, s.calibration, s.spec, a.fix.world_T_robot, o.selection,
                            probed[static_cast<size_t>(ai)]);
      // (number of contenders it discriminates against, -distance, index): largest first.
      std::vector<std::tuple<int, double, int>> ranked;
      for (size_t ci = 0; ci < cs.size(); ++ci) {
        const Candidate& c = cs[ci];
        const double tol =
            o.coarse.inlier_base_m + o.coarse.inlier_per_m2 * c.distance_m * c.distance_m;
        int against_others = 0;
        for (int bi : contenders) {
          if (bi == ai) continue;
          // Where b says the head would be looking: a junction there does not discriminate.
          const Vec3 elsewhere =
              trials[bi].fix.world_T_robot * (a.fix.world_T_robot.inverse() * c.p_in_world);
          if (s.map->Within(elsewhere, tol).empty()) ++against_others;
        }
        if (against_others > 0)
          ranked.emplace_back(against_others, -c.distance_m, -static_cast<int>(ci));
      }
      std::sort(ranked.begin(), ranked.end(), std::greater<>());
      for (size_t k = 0; k < ranked.size() && static_cast<int>(k) < o.coarse.probes_per_round;
           ++k) {
        const Candidate& c = cs[static_cast<size_t>(-std::get<2>(ranked[k]))];
        probed[static_cast<size_t>(ai)].insert(c.junction_id);
        const auto t0 = Clock::now();
        const double search_px =
            std::clamp(s.PredictedRadiusPx(c, a.fix.world_T_robot, a.fix.covariance),
                       o.min_search_half_size_px, o.max_search_half_size_px);
        const JunctionMeasurement m = s.Read(
            s.measurer->Measure(c.junction_id, c.p_in_world,
                                a.fix.world_T_robot * s.calibration.robot_T_head, search_px));
        measuring += Clock::now() - t0;
        probe_head += m.head_time_s;
        JunctionReport rep = ReportOf(c, m, "probe_");
        probe_reports.push_back(rep);
        Vec3 p_in_head = Vec3::Zero();
        if (m.status == MeasureStatus::kOk && s.HeadPoint(m, c.p_in_head, &p_in_head)) {
          const PoseMeasurement pm = m.kind == PoseMeasurement::Kind::kBearing
                                         ? PoseMeasurement::Bearing(c.p_in_world, m.bearing)
                                         : PoseMeasurement::Point(c.p_in_world, m.point);
          pooled.push_back({pm, p_in_head});
          ++measured_now;
        } else if (m.status == MeasureStatus::kNotFound) {
          ++a.missed;
          ++measured_now;
        }
      }
    }
    if (measured_now == 0) break;  // nothing left that tells them apart
    decide();
  }
  const auto t_score = Clock::now();
  const int n_pooled = static_cast<int>(pooled.size());
  std::ostringstream why;
  int hypotheses_tried = 0;
  for (const Trial& t : trials) hypotheses_tried += t.hypothesis >= 0 ? 1 : 0;
  why << coarse.message << "; " << hypotheses_tried << " of " << coarse.hypotheses.size()
      << " hypotheses tried, " << probe_reports.size() << " discriminating junctions probed, "
      << n_pooled << " measurements pooled";
  for (const Trial& t : trials) {
    if (t.hypothesis < 0) {
      why << "; the guess's fix: " << LocalizationStatusName(t.fix.status);
    } else {
      why << "; #" << t.hypothesis << " (" << coarse.hypotheses[t.hypothesis].inliers
          << " inliers): " << LocalizationStatusName(t.fix.status);
    }
    if (t.counts) why << ", " << t.against << " against (" << t.missed << " probes not found)";
  }
  const int explained_by_winner =
      winner >= 0 ? n_pooled - (trials[winner].against - trials[winner].missed) : 0;
  compute += Seconds(Clock::now() - t_score);
  double trials_head = 0.0, trials_compute = 0.0;
  std::vector<JunctionReport> trial_reports;
  for (const Trial& t : trials) {
    if (t.hypothesis < 0) continue;  // the fine stage from the guess, counted below
    trials_head += t.fix.head_time_s;
    trials_compute += t.fix.compute_time_s;
    trial_reports.insert(trial_reports.end(), t.fix.junctions.begin(), t.fix.junctions.end());
  }
  auto finish = [&](LocalizationSummary r, const std::string& tail) {
    // Every junction tried, in visiting order: the fine stage from the guess, the coarse
    // stage, the fine stage from each hypothesis tried, the probes. used/rejected: the fix's.
    r.junctions = fine.junctions;
    r.junctions.insert(r.junctions.end(), reports.begin(), reports.end());
    r.junctions.insert(r.junctions.end(), trial_reports.begin(), trial_reports.end());
    r.junctions.insert(r.junctions.end(), probe_reports.begin(), probe_reports.end());
    r.head_time_s = fine.head_time_s + head_time + trials_head + probe_head;
    r.compute_time_s = fine.compute_time_s + compute + trials_compute;
    r.reason = "fine stage from the guess: " + fine.reason + "; " + why.str() + "; " + tail;
    o.logger.Info("localize: " + r.reason);
    return r;
  };
  if (winner < 0) {
    // No hypothesis gave a usable fix: report the first one's (the best coarse pose's).
    LocalizationSummary r = trials.front().fix;
    if (r.usable()) r.status = LocalizationStatus::kRejected;
    return finish(r, "no hypothesis gives a consistent fix (" + trials.front().fix.reason + ")");
  }
  auto label = [](const Trial& t) {
    return t.hypothesis < 0 ? std::string("the guess's fix") : "#" + std::to_string(t.hypothesis);
  };
  const Trial& w = trials[winner];
  if (rival >= 0) {
    // Ambiguous: LOST at the guess (no pose is asserted).
    LocalizationSummary r;
    r.method = fine.method;
    r.status = LocalizationStatus::kLost;
    r.world_T_robot = guess;
    r.covariance = guess_covariance;
    r.covariance_xyzrpy = CovarianceXyzRpy(guess, guess_covariance);
    r.solves = fine.solves;
    r.solver_iterations = fine.solver_iterations;
    std::ostringstream tail;
    auto where = [](const Pose3& p) {
      char b[96];
      std::snprintf(b, sizeof b, "(%.3f, %.3f, %.3f m, yaw %.2f deg)", p.translation().x(),
                    p.translation().y(), p.translation().z(),
                    RadToDeg(std::atan2(p.linear()(1, 0), p.linear()(0, 0))));
      return std::string(b);
    };
    tail << "ambiguous: " << label(w) << " at " << where(w.fix.world_T_robot) << " (" << w.against
         << " measurements against it) is not clearly better than";
    for (size_t k = 0; k < rivals.size(); ++k) {
      const int b = rivals[k];
      tail << (k ? "," : "") << " " << label(trials[b]) << " at "
           << where(trials[b].fix.world_T_robot) << " (" << trials[b].against << " against, "
           << support(winner, b) << " measurements explained by " << label(w) << " only, "
           << support(b, winner) << " by it only)";
    }
    tail << "; each rival needs " << margin << " more against it and " << margin
         << " measurements only the winner explains";
    return finish(r, tail.str());
  }
  // Every pooled measurement the winner leaves unexplained must be accounted for by the
  // winner's own fine stage: a re-measurement (the same point in the robot frame, within
  // the inlier tolerance; the robot does not move while localising) of a junction it
  // measured itself, either used (the other measurement's noise, not the pose, is at fault)
  // or rejected as a near miss of the junction it was requested for (a mis-detection: the
  // tracker locked on something next to the predicted junction), or a near miss of any
  // junction (within the coarse inlier tolerance of one under the fix). Anything else is a
  // real junction, measured by another stage, where the fix puts none: evidence that it is
  // a consistent wrong pose (a periodic copy that its own windows could not expose), which
  // the count thresholds below do not weigh. REJECTED then, never OK.
  {
    auto tolerance = [&](const PooledObservation& ob) {
      const double r = ob.p_in_head.norm();
      return o.coarse.inlier_base_m + o.coarse.inlier_per_m2 * r * r;
    };
    const std::set<int> used(w.fix.junctions_used.begin(), w.fix.junctions_used.end());
    const std::set<int> rejected(w.fix.junctions_rejected.begin(), w.fix.junctions_rejected.end());
    std::vector<size_t> own;  // the winner's own measurements: used, or near-miss outliers
    std::ostringstream diag;
    for (size_t k = w.pool_begin; k < w.pool_end && k < pooled.size(); ++k) {
      const PooledObservation& ob = pooled[k];
      const int id = ob.measurement.junction_id();
      if (used.count(id)) {
        own.push_back(k);
        continue;
      }
      if (!rejected.count(id)) continue;
      const Vec3 p = w.fix.world_T_robot * (s.calibration.robot_T_head * ob.p_in_head);
      const double off = (p - ob.measurement.p_in_world).norm();
      diag << "; its outlier " << id << " is " << off << " m from that junction";
      if (off <= 2.0 * tolerance(ob)) own.push_back(k);
    }
    int unaccounted = 0;
    for (size_t k = 0; k < pooled.size(); ++k) {
      if (explained[static_cast<size_t>(winner)][k]) continue;
      const Vec3 p = s.calibration.robot_T_head * pooled[k].p_in_head;
      bool accounted = false;
      for (size_t q : own) {
        const Vec3 pq = s.calibration.robot_T_head * pooled[q].p_in_head;
        accounted = accounted || (p - pq).norm() <= tolerance(pooled[k]);
      }
      if (accounted) continue;
      // Within the coarse inlier tolerance of a CAD junction under the fix: explained at the
      // coarse stage's resolution, inconsistent only at the gate's (a biased or mis-detected
      // measurement; measured on rendered images: 3.6 mm from the very junction requested,
      // at 2 m). A consistent wrong pose leaves real junctions where it has none, tens of
      // centimetres from any (0.18-0.5 m in the FarGuess rooms).
      const Vec3 p_in_world = w.fix.world_T_robot * p;
      double nearest = std::numeric_limits<double>::infinity();
      for (int id : s.map->Within(p_in_world, tolerance(pooled[k]))) {
        if (const MapJunction* j = s.map->Find(id))
          nearest = std::min(nearest, (j->p_in_world - p_in_world).norm());
      }
      if (std::isfinite(nearest)) {
        diag << "; pooled measurement " << k << " (requested as junction "
             << pooled[k].measurement.junction_id() << ") is outside the gate but " << nearest
             << " m from a junction: a near miss";
        continue;
      }
      ++unaccounted;
      diag << "; pooled measurement " << k << " (requested as junction "
           << pooled[k].measurement.junction_id() << ") is farther than " << tolerance(pooled[k])
           << " m from every junction";
    }
    // The winner's own predictions not found: a fine stage from a coarse hypothesis searches
    // tight windows (the coarse covariance, then the fix's), in which the true pose misses
    // what it predicts visible only at the measurer's miss rate; a wrong pose consistent
    // with what it did find predicts junctions where there are none. More misses than that
    // rate explains at CoarseOptions::miss_alpha: REJECTED. (Not for the guess's own fix:
    // its first windows were the guess's, in which a miss says little; the count above
    // covers it.)
    int not_found = 0, searched = 0;
    if (w.hypothesis >= 0) {
      for (const JunctionReport& rep : w.fix.junctions) {
        const bool missed = rep.status == MeasureStatusName(MeasureStatus::kNotFound);
        not_found += missed ? 1 : 0;
        searched += (missed || rep.status == "used" || rep.status == "outlier") ? 1 : 0;
      }
    }
    const double q_miss = s.measurer->miss_probability();
    const double p_misses = BinomialTailAtLeast(not_found, searched, q_miss);
    if (not_found > 0 && p_misses < o.coarse.miss_alpha) {
      LocalizationSummary r = w.fix;
      r.status = LocalizationStatus::kRejected;
      std::ostringstream tail;
      tail << "the best fix (" << label(w) << ") did not find " << not_found << " of " << searched
           << " junction(s) it predicted in tight windows (probability " << p_misses
           << " at the measurer's miss rate " << q_miss << "): a consistent wrong pose, not a fix"
           << diag.str();
      return finish(r, tail.str());
    }
    // Spurious detections (of no junction) happen at the measurer's rate; more than that
    // rate explains at miss_alpha: REJECTED (with a rate of 0, any one).
    const double q_spurious = s.measurer->spurious_probability();
    const double p_spurious =
        BinomialTailAtLeast(unaccounted, static_cast<int>(pooled.size()), q_spurious);
    if (unaccounted > 0 && p_spurious < o.coarse.miss_alpha) {
      LocalizationSummary r = w.fix;
      r.status = LocalizationStatus::kRejected;
      std::ostringstream tail;
      tail << "the best fix (" << label(w) << ") leaves " << unaccounted << " of " << pooled.size()
           << " pooled measurement(s) far from every junction that its own fine stage did not "
              "measure (probability "
           << p_spurious << " at the measurer's spurious rate " << q_spurious
           << "): a consistent wrong pose, not a fix" << diag.str();
      return finish(r, tail.str());
    }
  }
  if (explained_by_winner < o.coarse.min_explained_fraction * n_pooled) {
    LocalizationSummary r = w.fix;
    r.status = LocalizationStatus::kRejected;
    std::ostringstream tail;
    tail << "the best fix (" << label(w) << ") explains only " << explained_by_winner << " of "
         << n_pooled << " measurements";
    return finish(r, tail.str());
  }
  std::ostringstream tail;
  tail << label(w) << " wins (" << w.against << " measurements against it): " << w.fix.reason;
  return finish(w.fix, tail.str());
}

bool Localizer::Impl::Explained(const PooledObservation& ob, const Pose3& world_T_robot,
                                const Mat6& P) const {
  const Vec3 w = world_T_robot * (calibration.robot_T_head * ob.p_in_head);
  // Candidate junctions: generously around the triangulated point (the depth of a
  // fixation is its least certain direction); the gate decides.
  const double range = ob.p_in_head.norm();
  const double radius = options.coarse.inlier_base_m + options.coarse.inlier_per_m2 * range * range;
  const double gate = ChiSquareQuantile(options.gate_probability, ob.measurement.dimension());
  for (int id : map->Within(w, 2.0 * radius)) {
    const MapJunction* j = map->Find(id);
    if (!j) continue;
    PoseMeasurement m = ob.measurement;
    m.p_in_world = j->p_in_world;
    Eigen::Matrix<double, Eigen::Dynamic, 6> H;
    const Eigen::VectorXd r = WhitenedResidual(m, calibration, world_T_robot, &H);
    if (AllFinite(r) &&
        Mahalanobis2(r, H, P, +1.0, CalibrationSensitivity(m, calibration, world_T_robot)) <= gate)
      return true;
  }
  return false;
}

LocalizationSummary Localizer::Impl::Fine(const Pose3& guess, const Mat6& guess_covariance,
                                          std::set<int> tried, int attempted,
                                          std::vector<PooledObservation>* observations,
                                          int max_attempts) const {
  const Impl& s = *this;
  const LocalizerOptions& o = s.options;
  const Logger& log = o.logger;
  LocalizationSummary out;
  out.method = s.measurer->method();
  out.world_T_robot = guess;
  out.covariance = guess_covariance;
  out.covariance_xyzrpy = CovarianceXyzRpy(guess, guess_covariance);
  Eigen::MatrixXd prior_sqrt;
  VERGE_THROW_IF(!AllFinite(guess.matrix()), "Localizer::Localize: non-finite guess");
  VERGE_THROW_IF(!SqrtInformation(guess_covariance, &prior_sqrt),
                 "Localizer::Localize: the guess covariance is not symmetric positive definite");
  const Mat6 prior_information = prior_sqrt.transpose() * prior_sqrt;
  const PosePrior prior{guess, guess_covariance};

  const auto t_start = Clock::now();
  Clock::duration measuring{0};
  Pose3 estimate = guess;
  Mat6 P = guess_covariance;
  std::vector<PoseMeasurement> kept;
  std::vector<size_t> kept_report;     // index into out.junctions
  std::vector<PoseMeasurement> gated;  // rejected at the gate (may be re-examined)
  std::vector<size_t> gated_report;
  bool solved = false;
  PoseSolution solution;

  // Chi-square of a solution: measurements plus the prior's residual; dof = dims (+6 - 6).
  auto total_chi2 = [&](const PoseSolution& sol, int* dof) {
    double c = sol.chi2;
    *dof = 0;
    for (const PoseMeasurement& m : kept) *dof += m.dimension();
    if (o.use_prior) {
      const Vec6 d = TangentBetween(guess, sol.world_T_robot);
      c += d.dot(prior_information * d);
    } else {
      *dof -= 6;
    }
    return c;
  };
  auto solve_with = [&](const std::vector<PoseMeasurement>& ms) {
    PoseSolution sol =
        SolvePose(ms, s.calibration, estimate, o.use_prior ? &prior : nullptr, o.solver);
    ++out.solves;
    out.solver_iterations += sol.iterations;
    return sol;
  };
  auto reject = [&](size_t i, const std::string& why) {
    JunctionReport& rep = out.junctions[kept_report[i]];
    rep.status = "outlier";
    rep.message = why;
    log.Debug("junction " + std::to_string(rep.junction_id) + " rejected: " + why);
    kept.erase(kept.begin() + static_cast<long>(i));
    kept_report.erase(kept_report.begin() + static_cast<long>(i));
  };
  auto solve = [&]() {
    for (;;) {
      solution = solve_with(kept);
      if (solution.status == SolveStatus::kNoSolution) return;
      for (size_t i = 0; i < kept.size(); ++i) {
        Eigen::Matrix<double, Eigen::Dynamic, 6> H;
        const Eigen::VectorXd r =
            WhitenedResidual(kept[i], s.calibration, solution.world_T_robot, &H);
        out.junctions[kept_report[i]].mahalanobis2 =
            Mahalanobis2(r, H, solution.covariance, -1.0,
                         CalibrationSensitivity(kept[i], s.calibration, solution.world_T_robot));
      }
      int dof = 0;
      const double chi2 = total_chi2(solution, &dof);
      if (kept.size() <= 2 || dof < 1 || chi2 <= ChiSquareQuantile(o.gate_probability, dof)) break;
      // Inconsistent: leave each measurement out in turn (robust to the masking a single
      // gross error causes in a small batch) and drop the one whose removal explains most
      // of the excess, if that drop is itself significant.
      int worst = -1;
      double best_drop = 0.0;
      for (size_t i = 0; i < kept.size(); ++i) {
        std::vector<PoseMeasurement> others = kept;
        others.erase(others.begin() + static_cast<long>(i));
        const PoseSolution sol_i = solve_with(others);
        if (sol_i.status == SolveStatus::kNoSolution) continue;
        double chi2_i = sol_i.chi2;
        if (o.use_prior) {
          const Vec6 d = TangentBetween(guess, sol_i.world_T_robot);
          chi2_i += d.dot(prior_information * d);
        }
        const double drop = chi2 - chi2_i;
        if (drop > ChiSquareQuantile(o.gate_probability, kept[i].dimension()) && drop > best_drop) {
          worst = static_cast<int>(i);
          best_drop = drop;
        }
      }
      if (worst < 0) break;
      reject(static_cast<size_t>(worst),
             "leaving it out removes a chi2 of " + std::to_string(best_drop) + " from the fix");
    }
    estimate = solution.world_T_robot;
    P = solution.covariance;
    solved = true;
  };

  int measured_count = 0;  // kept or rejected as outliers
  // Junctions tried at most (failed measurements included): the options', or fewer.
  const int attempts_cap =
      max_attempts > 0 ? std::min(max_attempts, o.max_attempts) : o.max_attempts;
  while (attempted < attempts_cap && measured_count < o.max_junctions) {
    const int want = std::min({solved ? o.batch : o.initial_batch, o.max_junctions - measured_count,
                               attempts_cap - attempted});
    const std::vector<Candidate> candidates =
        PredictCandidates(*s.map, s.calibration, s.spec, estimate, o.selection, tried);
    if (candidates.empty()) {
      log.Debug("no more candidate junctions from the current estimate");
      break;
    }
    Mat6 info = prior_information;
    if (solved) {
      Eigen::MatrixXd Ls;
      if (SqrtInformation(P, &Ls)) info = Ls.transpose() * Ls;
    }
    const std::vector<int> order = OrderVisits(candidates, SelectDOptimal(candidates, info, want),
                                               s.measurer->CurrentEncoders(), s.spec);
    int gated_in_batch = 0, measured_in_batch = 0;
    for (int idx : order) {
      const Candidate& c = candidates[idx];
      tried.insert(c.junction_id);
      ++attempted;
      const auto t0 = Clock::now();
      // Search window: 3 sigma of the predicted pixel under the current uncertainty.
      const double search_px = std::clamp(s.PredictedRadiusPx(c, estimate, P),
                                          o.min_search_half_size_px, o.max_search_half_size_px);
      const JunctionMeasurement m = s.Read(s.measurer->Measure(
          c.junction_id, c.p_in_world, estimate * s.calibration.robot_T_head, search_px));
      measuring += Clock::now() - t0;
      JunctionReport rep;
      rep.junction_id = c.junction_id;
      rep.head_time_s = m.head_time_s;
      rep.distance_m = c.distance_m;
      rep.message = m.message;
      out.head_time_s += m.head_time_s;
      if (o.progress) o.progress(static_cast<size_t>(attempted), attempts_cap, "localize");
      if (m.status != MeasureStatus::kOk) {
        rep.status = MeasureStatusName(m.status);
        out.junctions.push_back(rep);
        continue;
      }
      const PoseMeasurement pm = m.kind == PoseMeasurement::Kind::kBearing
                                     ? PoseMeasurement::Bearing(c.p_in_world, m.bearing)
                                     : PoseMeasurement::Point(c.p_in_world, m.point);
      if (observations) {
        Vec3 p_in_head = Vec3::Zero();
        if (s.HeadPoint(m, c.p_in_head, &p_in_head)) observations->push_back({pm, p_in_head});
      }
      Eigen::Matrix<double, Eigen::Dynamic, 6> H;
      const Eigen::VectorXd r = WhitenedResidual(pm, s.calibration, estimate, &H);
      if (!AllFinite(r)) {
        rep.status = "invalid";
        rep.message = "measurement covariance not positive definite";
        out.junctions.push_back(rep);
        continue;
      }
      ++measured_count;
      rep.mahalanobis2 =
          Mahalanobis2(r, H, P, +1.0, CalibrationSensitivity(pm, s.calibration, estimate));
      if (rep.mahalanobis2 > ChiSquareQuantile(o.gate_probability, pm.dimension())) {
        rep.status = "outlier";
        rep.message = "innovation beyond the gate";
        out.junctions.push_back(rep);
        gated.push_back(pm);
        gated_report.push_back(out.junctions.size() - 1);
        ++gated_in_batch;
        ++measured_in_batch;
        continue;
      }
      ++measured_in_batch;
      rep.status = "used";
      out.junctions.push_back(rep);
      kept.push_back(pm);
      kept_report.push_back(out.junctions.size() - 1);
    }
    // Most of a batch gated out: the estimate itself may be wrong (a gross error that a
    // small first batch could not expose). Pool everything and let the leave-one-out
    // snooping decide again.
    if (solved && gated_in_batch > 0 && 2 * gated_in_batch >= measured_in_batch) {
      log.Debug("most of the batch gated out: re-examining all measurements together");
      for (size_t i = 0; i < gated.size(); ++i) {
        out.junctions[gated_report[i]].status = "used";
        out.junctions[gated_report[i]].message = "re-admitted";
        kept.push_back(gated[i]);
        kept_report.push_back(gated_report[i]);
      }
      gated.clear();
      gated_report.clear();
      estimate = guess;
      P = guess_covariance;
    }
    // The first solve waits for three measurements, so that leaving one out can expose a
    // gross error in it.
    if (kept.size() >= 3 || (solved && !kept.empty())) solve();
    if (solved && o.target_sigma_translation_m > 0 &&
        std::sqrt(P.topLeftCorner<3, 3>().eigenvalues().real().maxCoeff()) <
            o.target_sigma_translation_m)
      break;
  }

  for (const JunctionReport& rep : out.junctions) {
    if (rep.status == "used") out.junctions_used.push_back(rep.junction_id);
    if (rep.status == "outlier") out.junctions_rejected.push_back(rep.junction_id);
  }
  out.compute_time_s = Seconds(Clock::now() - t_start - measuring);
  const int measured = static_cast<int>(out.junctions_used.size() + out.junctions_rejected.size());
  std::ostringstream reason;
  if (static_cast<int>(kept.size()) < o.min_junctions || !solved) {
    out.status = LocalizationStatus::kLost;
    reason << "only " << kept.size() << " junction(s) measured and kept of " << attempted
           << " tried (need " << o.min_junctions << ")";
    out.reason = reason.str();
    log.Warning("localize: " + out.reason);
    return out;
  }
  out.world_T_robot = estimate;
  out.covariance = P;
  out.covariance_xyzrpy = CovarianceXyzRpy(estimate, P);
  // Consistency: the measurements' residuals plus the prior's, against chi-square.
  int dof = 0;
  const double chi2 = total_chi2(solution, &dof);
  out.chi2 = chi2;
  out.dof = dof;
  out.calibration_error = solution.calibration_error;
  out.calibration_error_covariance = solution.calibration_error_covariance;
  const double fraction_rejected =
      measured > 0 ? static_cast<double>(out.junctions_rejected.size()) / measured : 0.0;
  const Vec6 moved = TangentBetween(guess, estimate);
  const double prior_d2 = moved.dot(prior_information * moved);
  if (prior_d2 > ChiSquareQuantile(o.gate_probability, 6)) {
    // The fix lies outside what the guess covariance allows: a consistent set of
    // mis-associations (a periodic structure) rather than a correction of the guess.
    out.status = LocalizationStatus::kRejected;
    reason << "the fix is " << std::sqrt(prior_d2)
           << " sigma from the guess: outside its stated uncertainty";
  } else if (fraction_rejected > o.max_outlier_fraction) {
    out.status = LocalizationStatus::kRejected;
    reason << out.junctions_rejected.size() << " of " << measured
           << " measured junctions are outliers";
  } else if (dof >= 1 && chi2 > ChiSquareQuantile(o.consistency_probability, dof)) {
    out.status = LocalizationStatus::kRejected;
    reason.precision(4);
    reason << "inconsistent fix: chi2 " << chi2 << " > "
           << ChiSquareQuantile(o.consistency_probability, dof) << " (" << dof << " dof)";
  } else if (solution.status == SolveStatus::kDegraded) {
    out.status = LocalizationStatus::kDegraded;
    reason << solution.message;
  } else {
    out.status = LocalizationStatus::kOk;
    reason << solution.message;
  }
  out.reason = reason.str();
  log.Info("localize: " + out.BriefReport());
  return out;
}

}  // namespace verge::localization
