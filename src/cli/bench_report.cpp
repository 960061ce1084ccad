// The summary table of `verge bench` (evaluation/walk_bench.hpp).
#include <sstream>

#include "bench_report.hpp"
#include "cli_util.hpp"
#include "verge/common/units.hpp"

namespace verge::cli::bench {

using evaluation::BenchOptions;
using evaluation::BenchResult;
using evaluation::FalseAcceptsBeyondChance;
using evaluation::MahalanobisTail;
using evaluation::MethodSummary;

int WalkExitCode(const BenchResult& r) {
  for (const MethodSummary& s : r.summaries)
    if (FalseAcceptsBeyondChance(s, r.options.false_accept_probability)) return kFalseAcceptExit;
  return 0;
}

std::string SummaryTable(const BenchResult& r) {
  std::ostringstream os;
  const BenchOptions& o = r.options;
  os << Format("verge bench: %d trials x %zu methods, engine %s, seed %llu, %d threads, %.1f s\n",
               o.trials, o.methods.size(), o.engine.c_str(),
               static_cast<unsigned long long>(o.seed), r.threads_used, r.wall_time_s);
  os << Format("%-15s %6s %6s %9s %9s %9s %9s %9s %9s %9s %9s %9s %9s %7s %6s %8s %8s %8s %6s\n",
               "method", "fixes", "OK%", "t_p50mm", "t_p95mm", "t_maxmm", "r_p50deg", "r_p95deg",
               "r_maxdeg", "ATEmm", "RPEt_mm", "RPEr_deg", "sigma_mm", "NEES", "in95%", "head_s",
               "bound_s", "cpu_s", "FALSE");
  for (const MethodSummary& s : r.summaries) {
    os << Format(
        "%-15s %6d %6.1f %9.2f %9.2f %9.2f %9.4f %9.4f %9.4f %9.2f %9.2f %9.4f %9.2f "
        "%7.2f %6.1f %8.2f %8.2f %8.3f %6d\n",
        localization::MethodName(s.method), s.fixes, 100 * s.success_rate,
        1e3 * s.translation_p50_m, 1e3 * s.translation_p95_m, 1e3 * s.translation_max_m,
        s.rotation_p50_deg, s.rotation_p95_deg, s.rotation_max_deg, 1e3 * s.ate_m,
        1e3 * s.rpe_translation_m, s.rpe_rotation_deg, 1e3 * s.sigma_translation_mean_m,
        s.nees_mean, 100 * s.nees_in_bound_fraction, s.head_time_mean_s, s.motion_bound_mean_s,
        s.compute_time_mean_s, s.false_accepts);
  }
  os << "statuses:";
  for (const MethodSummary& s : r.summaries) {
    os << Format("  %s OK %d / DEGRADED %d / LOST %d / REJECTED %d",
                 localization::MethodName(s.method), s.ok, s.degraded, s.lost, s.rejected);
    if (s.calibration_failed > 0) os << Format(" / CALIBRATION_FAILED %d", s.calibration_failed);
    os << ";";
  }
  os << "\nNEES: mean over OK fixes (6 for an honest covariance); 95 % band of the mean:";
  for (const MethodSummary& s : r.summaries)
    os << Format(" %s [%.2f, %.2f]", localization::MethodName(s.method), s.nees_mean_lo,
                 s.nees_mean_hi);
  os << "\n";
  // The as-built survey against the trials' worlds (evaluation/survey_score.hpp).
  for (const evaluation::SurveyScore& v : r.survey_scores) {
    os << Format(
        "survey %s: parts shifted >= %.3g mm flagged %d/%d (%.1f %%); within tolerance flagged "
        "%d/%d (%.1f %%); missing unseen %d/%d; shift error RMS %.2f mm over %d part surveys\n",
        localization::MethodName(v.method), 1e3 * o.survey_displaced_m, v.detected, v.displaced,
        100 * v.detection_rate(), v.false_alarms, v.within, 100 * v.false_alarm_rate(),
        v.missing_unseen, v.missing, 1e3 * v.shift_error_rms_m, v.measured);
  }
  int total_false = 0;
  for (const MethodSummary& s : r.summaries) total_false += s.false_accepts;
  if (total_false > 0) {
    os << "!!! FALSE ACCEPTS: " << total_false
       << " fixes were OK with an error beyond the gates (NEES > chi2_6("
       << o.false_accept_probability << ") or > " << 1e3 * o.gate_translation_m << " mm / "
       << RadToDecimalDeg(o.gate_rotation_rad) << " deg):";
    for (const MethodSummary& s : r.summaries)
      os << Format(" %s %d (Mahalanobis %d, absolute %d)", localization::MethodName(s.method),
                   s.false_accepts, s.false_accepts_mahalanobis, s.false_accepts_gate);
    os << " !!!\n";
    // An honest covariance puts 1 - p of the OK fixes beyond the Mahalanobis gate.
    for (const MethodSummary& s : r.summaries) {
      if (s.false_accepts == 0) continue;
      os << Format("    %s: %.2f expected by chance over %d OK fixes, P(>= %d) = %.3g: %s\n",
                   localization::MethodName(s.method), (1.0 - o.false_accept_probability) * s.ok,
                   s.ok, s.false_accepts_mahalanobis,
                   MahalanobisTail(s.false_accepts_mahalanobis, s.ok, o.false_accept_probability),
                   FalseAcceptsBeyondChance(s, o.false_accept_probability)
                       ? "BEYOND CHANCE (exit 3)"
                       : "within chance");
    }
  } else {
    os << "false accepts: 0 (no OK fix beyond chi2_6(" << o.false_accept_probability << ") nor "
       << 1e3 * o.gate_translation_m << " mm / " << RadToDecimalDeg(o.gate_rotation_rad)
       << " deg)\n";
  }
  return os.str();
}

}  // namespace verge::cli::bench
