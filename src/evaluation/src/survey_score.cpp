#include "verge/evaluation/survey_score.hpp"

#include <cmath>
#include <fstream>

#include "verge/common/error.hpp"
#include "verge/common/statistics.hpp"

namespace verge::evaluation {

std::vector<SurveyRecord> SurveyRecords(int trial, localization::Method method,
                                        const localization::SurveySummary& survey,
                                        const std::vector<simulation::PartDeviation>& truth,
                                        const localization::ModelTolerance& tolerance) {
  const auto d2_of = [&](const simulation::PartDeviation& d) {
    double d2 = 0.0;
    if (tolerance.part_shift_sigma_m > 0)
      d2 += (d.shift_m / tolerance.part_shift_sigma_m).squaredNorm();
    if (tolerance.part_rotation_sigma_rad > 0)
      d2 += (d.rotation_rad / tolerance.part_rotation_sigma_rad).squaredNorm();
    return d2;
  };
  const auto truth_of = [&](int part) -> const simulation::PartDeviation* {
    for (const simulation::PartDeviation& d : truth)
      if (d.part == part) return &d;
    return nullptr;
  };
  std::vector<SurveyRecord> out;
  std::vector<bool> listed(truth.size(), false);
  for (const localization::SurveyPart& p : survey.parts) {
    SurveyRecord r;
    r.trial = trial;
    r.method = method;
    r.part = p.part;
    r.measured = !p.unseen;
    r.unseen = p.unseen;
    r.flagged = p.flagged;
    r.shift_m = p.shift_m.norm();
    if (const simulation::PartDeviation* d = truth_of(p.part)) {
      r.truth_shift_m = d->shift_m.norm();
      r.truth_tolerance_d2 = d2_of(*d);
      r.truth_missing = d->missing;
      if (r.measured) r.shift_error_m = (p.shift_m - d->shift_m).norm();
      listed[static_cast<size_t>(d - truth.data())] = true;
    }
    out.push_back(r);
  }
  // The missing parts the survey did not report: missed detections.
  for (size_t i = 0; i < truth.size(); ++i) {
    if (listed[i] || !truth[i].missing) continue;
    SurveyRecord r;
    r.trial = trial;
    r.method = method;
    r.part = truth[i].part;
    r.truth_missing = true;
    r.truth_shift_m = truth[i].shift_m.norm();
    r.truth_tolerance_d2 = d2_of(truth[i]);
    out.push_back(r);
  }
  return out;
}

SurveyScore ScoreSurvey(const std::vector<SurveyRecord>& records, localization::Method method,
                        double displaced_threshold_m) {
  SurveyScore s;
  s.method = method;
  const double within_d2 = ChiSquareQuantile(0.95, 6);
  double sum2 = 0.0;
  for (const SurveyRecord& r : records) {
    if (r.method != method) continue;
    if (r.truth_missing) {
      ++s.missing;
      s.missing_unseen += r.unseen ? 1 : 0;
      continue;
    }
    if (!r.measured) continue;
    ++s.measured;
    sum2 += r.shift_error_m * r.shift_error_m;
    if (r.truth_shift_m >= displaced_threshold_m) {
      ++s.displaced;
      s.detected += r.flagged ? 1 : 0;
    } else if (r.truth_tolerance_d2 <= within_d2) {
      ++s.within;
      s.false_alarms += r.flagged ? 1 : 0;
    }
  }
  if (s.measured > 0) s.shift_error_rms_m = std::sqrt(sum2 / s.measured);
  return s;
}

Json SurveyScoreJson(const SurveyScore& s) {
  return {{"method", localization::MethodName(s.method)},
          {"measured", s.measured},
          {"displaced", s.displaced},
          {"detected", s.detected},
          {"detection_rate", s.detection_rate()},
          {"within_tolerance", s.within},
          {"false_alarms", s.false_alarms},
          {"false_alarm_rate", s.false_alarm_rate()},
          {"missing", s.missing},
          {"missing_unseen", s.missing_unseen},
          {"shift_error_rms_mm", s.shift_error_rms_m * 1e3}};
}

void WriteSurveyCsv(const std::string& path, const std::vector<SurveyRecord>& records) {
  std::ofstream f(path);
  VERGE_THROW_IF(!f, "cannot write " << path);
  f << "trial,method,part,measured,unseen,flagged,shift_mm,shift_error_mm,truth_shift_mm,"
       "truth_tolerance_d2,truth_missing\n";
  for (const SurveyRecord& r : records) {
    f << r.trial << "," << localization::MethodName(r.method) << "," << r.part << ","
      << (r.measured ? 1 : 0) << "," << (r.unseen ? 1 : 0) << "," << (r.flagged ? 1 : 0) << ","
      << r.shift_m * 1e3 << "," << r.shift_error_m * 1e3 << "," << r.truth_shift_m * 1e3 << ","
      << r.truth_tolerance_d2 << "," << (r.truth_missing ? 1 : 0) << "\n";
  }
  VERGE_THROW_IF(!f, "error writing " << path);
}

}  // namespace verge::evaluation
