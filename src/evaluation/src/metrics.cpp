#include "verge/evaluation/metrics.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/pose_solver.hpp"

namespace verge::evaluation {

namespace {
constexpr std::pair<FixStatus, const char*> kFixStatusNames[] = {
    {FixStatus::kOk, "OK"},
    {FixStatus::kDegraded, "DEGRADED"},
    {FixStatus::kLost, "LOST"},
    {FixStatus::kRejected, "REJECTED"},
    {FixStatus::kCalibrationFailed, "CALIBRATION_FAILED"}};
}  // namespace

const char* FixStatusName(FixStatus status) {
  for (const auto& [s, name] : kFixStatusNames)
    if (s == status) return name;
  return "UNKNOWN";
}

FixStatus ParseFixStatus(const std::string& name) {
  std::string known;
  for (const auto& [s, n] : kFixStatusNames) {
    if (name == n) return s;
    known += (known.empty() ? "" : ", ") + std::string(n);
  }
  throw Error("unknown fix status '" + name + "' (" + known + ")");
}

using localization::ChiSquareQuantile;
using localization::PoseFromTangent;
using localization::TangentBetween;

double TrialConditions::max_misalignment_deg() const {
  return std::max(left_ypr_deg.cwiseAbs().maxCoeff(), right_ypr_deg.cwiseAbs().maxCoeff());
}

// ---------------------------------------------------------------------------------------
// Statistics.

double Percentile(std::vector<double> values, double p) {
  VERGE_THROW_IF(!(p >= 0 && p <= 100), "Percentile: p must be in [0, 100], got " << p);
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = p / 100.0 * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  const double f = pos - static_cast<double>(lo);
  return values[lo] + f * (values[hi] - values[lo]);
}

double MahalanobisTail(int beyond, int ok, double false_accept_probability) {
  if (beyond <= 0) return 1.0;
  if (beyond > ok) return 0.0;
  const double q = 1.0 - false_accept_probability;
  if (q <= 0.0) return 0.0;
  if (q >= 1.0) return 1.0;
  // 1 - sum_{k < beyond} C(ok, k) q^k (1 - q)^(ok - k), each term in log space.
  double below = 0.0;
  for (int k = 0; k < beyond; ++k) {
    below += std::exp(std::lgamma(ok + 1.0) - std::lgamma(k + 1.0) - std::lgamma(ok - k + 1.0) +
                      k * std::log(q) + (ok - k) * std::log1p(-q));
  }
  return std::max(0.0, 1.0 - below);
}

bool FalseAcceptsBeyondChance(const MethodSummary& s, double false_accept_probability,
                              double alpha) {
  return s.false_accepts_gate > 0 ||
         MahalanobisTail(s.false_accepts_mahalanobis, s.ok, false_accept_probability) < alpha;
}

double Nees(const Vec6& e, const Mat6& P) {
  const Eigen::LDLT<Mat6> ldlt(0.5 * (P + P.transpose()));
  if (ldlt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return e.dot(ldlt.solve(e));
}

double AbsoluteTrajectoryError(const std::vector<const FixRecord*>& walk) {
  double sum = 0;
  int n = 0;
  for (const FixRecord* f : walk) {
    if (!f->ok()) continue;
    sum += f->translation_error_m * f->translation_error_m;
    ++n;
  }
  return n ? std::sqrt(sum / n) : 0.0;
}

RelativeError RelativePoseError(const std::vector<const FixRecord*>& walk) {
  RelativeError out;
  double st = 0, sr = 0;
  for (size_t i = 1; i < walk.size(); ++i) {
    const FixRecord& a = *walk[i - 1];
    const FixRecord& b = *walk[i];
    if (!a.ok() || !b.ok() || b.stop != a.stop + 1) continue;
    const Pose3 rel_true = a.truth.inverse() * b.truth;
    const Pose3 rel_est = a.estimate.inverse() * b.estimate;
    const Pose3 d = rel_true.inverse() * rel_est;
    st += d.translation().squaredNorm();
    const double r = RadToDeg(RotationAngleBetween(Mat3::Identity(), d.linear()));
    sr += r * r;
    ++out.pairs;
  }
  if (out.pairs) {
    out.translation_m = std::sqrt(st / out.pairs);
    out.rotation_deg = std::sqrt(sr / out.pairs);
  }
  return out;
}

void ScoreFix(const FalseAcceptRule& rule, FixRecord* f) {
  const PoseError pe = PoseDifference(f->estimate, f->truth);
  f->translation_error_m = pe.translation_m;
  f->rotation_error_deg = RadToDeg(pe.rotation_rad);
  f->error_tangent = TangentBetween(f->estimate, f->truth);
  f->sigma_translation_m = std::sqrt(std::max(0.0, f->covariance.topLeftCorner<3, 3>().trace()));
  f->sigma_rotation_deg =
      RadToDeg(std::sqrt(std::max(0.0, f->covariance.bottomRightCorner<3, 3>().trace())));
  f->nees = Nees(f->error_tangent, f->covariance);
  const double gate = ChiSquareQuantile(rule.probability, 6);
  f->false_accept_mahalanobis = f->ok() && !(f->nees <= gate);
  f->false_accept_gate = f->ok() && (f->translation_error_m > rule.gate_translation_m ||
                                     pe.rotation_rad > rule.gate_rotation_rad);
}

std::vector<MethodSummary> Summarize(const std::vector<FixRecord>& fixes,
                                     const std::vector<localization::Method>& methods) {
  std::vector<MethodSummary> out;
  for (const localization::Method method : methods) {
    MethodSummary s;
    s.method = method;
    std::vector<double> te, re, nees;
    double head = 0, motion_bound = 0, compute = 0, sigma = 0, used = 0;
    // Walks: fixes of one trial in stop order (the input is ordered by trial, stop).
    std::vector<std::vector<const FixRecord*>> walks;
    int last_trial = -1;
    for (const FixRecord& f : fixes) {
      if (f.method != method) continue;
      ++s.fixes;
      switch (f.status) {
        case FixStatus::kOk:
          ++s.ok;
          break;
        case FixStatus::kDegraded:
          ++s.degraded;
          break;
        case FixStatus::kLost:
          ++s.lost;
          break;
        case FixStatus::kRejected:
          ++s.rejected;
          break;
        case FixStatus::kCalibrationFailed:
          ++s.calibration_failed;
          break;
      }
      head += f.head_time_s;
      motion_bound += f.motion_bound_s;
      compute += f.compute_time_s;
      used += f.junctions_used;
      if (f.false_accept()) ++s.false_accepts;
      if (f.false_accept_mahalanobis) ++s.false_accepts_mahalanobis;
      if (f.false_accept_gate) ++s.false_accepts_gate;
      if (f.trial != last_trial) walks.emplace_back(), last_trial = f.trial;
      walks.back().push_back(&f);
      if (!f.ok()) continue;
      te.push_back(f.translation_error_m);
      re.push_back(f.rotation_error_deg);
      nees.push_back(f.nees);
      sigma += f.sigma_translation_m;
    }
    if (s.fixes) {
      s.success_rate = static_cast<double>(s.ok) / s.fixes;
      s.usable_rate = static_cast<double>(s.ok + s.degraded) / s.fixes;
      s.head_time_mean_s = head / s.fixes;
      s.motion_bound_mean_s = motion_bound / s.fixes;
      s.compute_time_mean_s = compute / s.fixes;
      s.junctions_used_mean = used / s.fixes;
    }
    if (!te.empty()) {
      s.translation_p50_m = Percentile(te, 50);
      s.translation_p95_m = Percentile(te, 95);
      s.translation_max_m = *std::max_element(te.begin(), te.end());
      s.rotation_p50_deg = Percentile(re, 50);
      s.rotation_p95_deg = Percentile(re, 95);
      s.rotation_max_deg = *std::max_element(re.begin(), re.end());
      s.sigma_translation_mean_m = sigma / te.size();
      double sum_t = 0, sum_r = 0;
      for (size_t i = 0; i < te.size(); ++i) sum_t += te[i] * te[i], sum_r += re[i] * re[i];
      s.ate_m = std::sqrt(sum_t / te.size());
      s.ate_rotation_deg = std::sqrt(sum_r / re.size());
      double n_sum = 0;
      int inside = 0;
      const double bound = ChiSquareQuantile(0.95, 6);
      for (double v : nees) {
        n_sum += v;
        inside += v <= bound;
      }
      const int n = static_cast<int>(nees.size());
      s.nees_mean = n_sum / n;
      s.nees_in_bound_fraction = static_cast<double>(inside) / n;
      s.nees_mean_lo = ChiSquareQuantile(0.025, 6 * n) / n;
      s.nees_mean_hi = ChiSquareQuantile(0.975, 6 * n) / n;
    }
    double st = 0, sr = 0;
    for (const auto& w : walks) {
      const RelativeError r = RelativePoseError(w);
      st += r.translation_m * r.translation_m * r.pairs;
      sr += r.rotation_deg * r.rotation_deg * r.pairs;
      s.rpe_pairs += r.pairs;
    }
    if (s.rpe_pairs) {
      s.rpe_translation_m = std::sqrt(st / s.rpe_pairs);
      s.rpe_rotation_deg = std::sqrt(sr / s.rpe_pairs);
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace verge::evaluation
