#include "verge/localization/localizer.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// Squared Mahalanobis distance of a whitened residual r with whitened Jacobian H under
// pose covariance P: r^T (I + s H P H^T)^-1 r, with s = +1 for an innovation (the
// measurement is not yet in P) and s = -1 for a residual of a measurement inside P.
double Mahalanobis2(const Eigen::VectorXd& r, const Eigen::Matrix<double, Eigen::Dynamic, 6>& H,
                    const Mat6& P, double sign) {
  const int n = static_cast<int>(r.size());
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(n, n) + sign * H * P * H.transpose();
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
    case LocalizationStatus::kOk: return "OK";
    case LocalizationStatus::kDegraded: return "DEGRADED";
    case LocalizationStatus::kLost: return "LOST";
    case LocalizationStatus::kRejected: return "REJECTED";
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
  VERGE_THROW_IF(max_junctions < 1, "LocalizerOptions.max_junctions must be >= 1, got "
                                        << max_junctions);
  VERGE_THROW_IF(min_junctions < 2 || min_junctions > max_junctions,
                 "LocalizerOptions.min_junctions must be in [2, max_junctions], got "
                     << min_junctions);
  VERGE_THROW_IF(initial_batch < 2, "LocalizerOptions.initial_batch must be >= 2, got "
                                        << initial_batch);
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
  solver.Validate();
  selection.Validate();
}

std::string LocalizationSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  const double st = std::sqrt(std::max(0.0, covariance.topLeftCorner<3, 3>().trace()));
  const double sr = std::sqrt(std::max(0.0, covariance.bottomRightCorner<3, 3>().trace()));
  os << LocalizationStatusName(status) << " (" << method << "): " << junctions_used.size()
     << " junctions used, " << junctions_rejected.size() << " rejected, "
     << junctions.size() << " tried; sigma " << st * 1e3 << " mm, " << RadToDeg(sr)
     << " deg; head " << head_time_s << " s, compute " << compute_time_s * 1e3 << " ms";
  if (!reason.empty()) os << "; " << reason;
  return os.str();
}

struct Localizer::Impl {
  std::shared_ptr<const JunctionMap> map;
  std::shared_ptr<JunctionMeasurer> measurer;
  measurement::HeadCalibration calibration;
  measurement::HeadSpec spec;
  LocalizerOptions options;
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
}

Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;
const LocalizerOptions& Localizer::options() const { return impl_->options; }
const measurement::HeadCalibration& Localizer::calibration() const { return impl_->calibration; }

LocalizationSummary Localizer::Localize(const Pose3& world_T_robot_guess) {
  return Localize(world_T_robot_guess,
                  DiagonalCovariance(impl_->options.guess_sigma_translation_m,
                                     impl_->options.guess_sigma_rotation_rad));
}

LocalizationSummary Localizer::Localize(const Pose3& guess, const Mat6& guess_covariance) {
  const Impl& s = *impl_;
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
  std::vector<size_t> kept_report;  // index into out.junctions
  std::set<int> tried;
  int attempted = 0;
  bool solved = false;
  PoseSolution solution;

  auto solve = [&]() {
    for (;;) {
      solution = SolvePose(kept, s.calibration, estimate, o.use_prior ? &prior : nullptr, o.solver);
      ++out.solves;
      out.solver_iterations += solution.iterations;
      if (solution.status == SolveStatus::kNoSolution) return;
      // Data snooping: the worst normalised residual beyond the gate goes, then re-solve.
      int worst = -1;
      double worst_d2 = 0.0;
      for (size_t i = 0; i < kept.size(); ++i) {
        Eigen::Matrix<double, Eigen::Dynamic, 6> H;
        const Eigen::VectorXd r =
            WhitenedResidual(kept[i], s.calibration, solution.world_T_robot, &H);
        const double d2 = Mahalanobis2(r, H, solution.covariance, -1.0);
        out.junctions[kept_report[i]].mahalanobis2 = d2;
        const double gate = ChiSquareQuantile(o.gate_probability, kept[i].dimension());
        if (d2 > gate && d2 > worst_d2) {
          worst = static_cast<int>(i);
          worst_d2 = d2;
        }
      }
      if (worst < 0 || kept.size() <= 2) break;
      JunctionReport& rep = out.junctions[kept_report[worst]];
      rep.status = "outlier";
      rep.message = "normalised residual beyond the gate after solving";
      log.Debug("junction " + std::to_string(rep.junction_id) + " rejected after solving (d2 " +
                std::to_string(worst_d2) + ")");
      kept.erase(kept.begin() + worst);
      kept_report.erase(kept_report.begin() + worst);
    }
    estimate = solution.world_T_robot;
    P = solution.covariance;
    solved = true;
  };

  while (attempted < o.max_junctions) {
    const int want = std::min(solved ? o.batch : o.initial_batch, o.max_junctions - attempted);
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
    const std::vector<int> order =
        OrderVisits(candidates, SelectDOptimal(candidates, info, want),
                    s.measurer->CurrentEncoders(), s.spec);
    for (int idx : order) {
      const Candidate& c = candidates[idx];
      tried.insert(c.junction_id);
      ++attempted;
      const auto t0 = Clock::now();
      const JunctionMeasurement m =
          s.measurer->Measure(c.junction_id, c.p_in_world, estimate * s.calibration.robot_T_head);
      measuring += Clock::now() - t0;
      JunctionReport rep;
      rep.junction_id = c.junction_id;
      rep.head_time_s = m.head_time_s;
      rep.distance_m = c.distance_m;
      rep.message = m.message;
      out.head_time_s += m.head_time_s;
      if (o.progress) o.progress(static_cast<size_t>(attempted), o.max_junctions, "localize");
      if (m.status != MeasureStatus::kOk) {
        rep.status = MeasureStatusName(m.status);
        out.junctions.push_back(rep);
        continue;
      }
      const PoseMeasurement pm = m.kind == PoseMeasurement::Kind::kBearing
                                     ? PoseMeasurement::Bearing(c.p_in_world, m.bearing)
                                     : PoseMeasurement::Point(c.p_in_world, m.point);
      Eigen::Matrix<double, Eigen::Dynamic, 6> H;
      const Eigen::VectorXd r = WhitenedResidual(pm, s.calibration, estimate, &H);
      if (!AllFinite(r)) {
        rep.status = "invalid";
        rep.message = "measurement covariance not positive definite";
        out.junctions.push_back(rep);
        continue;
      }
      rep.mahalanobis2 = Mahalanobis2(r, H, P, +1.0);
      if (rep.mahalanobis2 > ChiSquareQuantile(o.gate_probability, pm.dimension())) {
        rep.status = "outlier";
        rep.message = "innovation beyond the gate";
        out.junctions.push_back(rep);
        continue;
      }
      rep.status = "used";
      out.junctions.push_back(rep);
      kept.push_back(pm);
      kept_report.push_back(out.junctions.size() - 1);
    }
    if (kept.size() >= 2) solve();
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
  const int measured =
      static_cast<int>(out.junctions_used.size() + out.junctions_rejected.size());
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
  double chi2 = solution.chi2;
  int dof = 0;
  for (const PoseMeasurement& m : kept) dof += m.dimension();
  if (o.use_prior) {
    const Vec6 d = TangentBetween(guess, estimate);
    chi2 += d.dot(prior_information * d);
  } else {
    dof -= 6;
  }
  out.chi2 = chi2;
  out.dof = dof;
  const double fraction_rejected =
      measured > 0 ? static_cast<double>(out.junctions_rejected.size()) / measured : 0.0;
  if (fraction_rejected > o.max_outlier_fraction) {
    out.status = LocalizationStatus::kRejected;
    reason << out.junctions_rejected.size() << " of " << measured
           << " measured junctions are outliers";
  } else if (dof >= 1 && chi2 > ChiSquareQuantile(o.consistency_probability, dof)) {
    out.status = LocalizationStatus::kRejected;
    reason.precision(4);
    reason << "inconsistent fix: chi2 " << chi2 << " > " << ChiSquareQuantile(o.consistency_probability, dof)
           << " (" << dof << " dof)";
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
