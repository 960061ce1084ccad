// The as-built survey scored against the simulated truth (`verge bench` with an as-built
// world and a model tolerance): each trial's walk is pooled into a survey
// (localization/survey.hpp) and every part it measured or found unseen, and every part the
// world is missing, becomes a record beside its true deviation.
//
// A part counts as displaced when its true shift is at least the score's threshold
// (5 mm by default) or it is missing; as within tolerance when its true deviation is a
// typical draw of the tolerance: the 6-vector (shift / sigma_t, rotation / sigma_r) has a
// squared norm within the chi2_6 0.95 quantile. Detection: displaced parts flagged (or, if
// missing, unseen); false alarm: parts within tolerance flagged. Parts in between are
// neither.
#pragma once

#include <string>
#include <vector>

#include "verge/common/json.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/localization/survey.hpp"
#include "verge/simulation/as_built.hpp"

namespace verge::evaluation {

struct SurveyRecord {
  int trial = 0;
  localization::Method method = localization::Method::kVerging;
  int part = -1;
  bool measured = false;  // the survey estimated its offset
  bool unseen = false;    // the survey found it unseen
  bool flagged = false;
  double shift_m = 0.0;        // estimated shift magnitude (measured parts)
  double shift_error_m = 0.0;  // |estimated - true shift| (measured parts)
  double truth_shift_m = 0.0;  // true shift magnitude
  // Squared norm of the true (shift, rotation) in tolerance sigmas.
  double truth_tolerance_d2 = 0.0;
  bool truth_missing = false;
};

// The records of one trial's survey. `truth`: one deviation per CAD part
// (simulation::AsBuiltWorld::deviations).
std::vector<SurveyRecord> SurveyRecords(int trial, localization::Method method,
                                        const localization::SurveySummary& survey,
                                        const std::vector<simulation::PartDeviation>& truth,
                                        const localization::ModelTolerance& tolerance);

struct SurveyScore {
  localization::Method method = localization::Method::kVerging;
  int measured = 0;  // part surveys (a part in a trial) with an estimated offset
  int displaced = 0, detected = 0;
  int within = 0, false_alarms = 0;
  int missing = 0, missing_unseen = 0;
  double shift_error_rms_m = 0.0;  // over the measured parts
  double detection_rate() const { return displaced > 0 ? double(detected) / displaced : 0.0; }
  double false_alarm_rate() const { return within > 0 ? double(false_alarms) / within : 0.0; }
};

// Scores `method`'s records (definitions above) with the displaced threshold in metres.
SurveyScore ScoreSurvey(const std::vector<SurveyRecord>& records, localization::Method method,
                        double displaced_threshold_m);

Json SurveyScoreJson(const SurveyScore& s);
// survey.csv of `verge bench`: one line a record.
void WriteSurveyCsv(const std::string& path, const std::vector<SurveyRecord>& records);

}  // namespace verge::evaluation
