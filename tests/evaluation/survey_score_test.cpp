// The survey's score against a simulated world: which parts count as displaced, within
// tolerance or missing.
#include "verge/evaluation/survey_score.hpp"

#include <gtest/gtest.h>

#include "verge/common/units.hpp"

namespace verge::evaluation {
namespace {

using localization::Method;

localization::ModelTolerance Tolerance() {
  localization::ModelTolerance t;
  t.part_shift_sigma_m = 0.001;
  t.part_rotation_sigma_rad = DegToRad(0.05);
  return t;
}

simulation::PartDeviation Deviation(int part, const Vec3& shift, bool missing = false) {
  simulation::PartDeviation d;
  d.part = part;
  d.shift_m = shift;
  d.missing = missing;
  return d;
}

localization::SurveyPart Part(int part, const Vec3& shift, bool flagged, bool unseen = false) {
  localization::SurveyPart p;
  p.part = part;
  p.shift_m = shift;
  p.flagged = flagged;
  p.unseen = unseen;
  p.fixes = unseen ? 0 : 1;
  return p;
}

TEST(SurveyScore, CountsDetectionsFalseAlarmsAndMissingParts) {
  // Parts 0-1 within tolerance (one flagged), 2 shifted 8 mm (flagged), 3 shifted 6 mm (not
  // flagged), 4 at 4 mm (neither: 16 squared sigmas, beyond the chi2_6 0.95 quantile 12.6,
  // and under the 5 mm of a displaced part), 5 missing and unseen, 6 missing and not
  // reported.
  const std::vector<simulation::PartDeviation> truth = {
      Deviation(0, Vec3(0.0005, 0, 0)), Deviation(1, Vec3(0, -0.001, 0)),
      Deviation(2, Vec3(0.008, 0, 0)),  Deviation(3, Vec3(0, 0, 0.006)),
      Deviation(4, Vec3(0, 0.004, 0)),  Deviation(5, Vec3::Zero(), true),
      Deviation(6, Vec3::Zero(), true)};
  localization::SurveySummary survey;
  survey.parts = {Part(0, Vec3(0.001, 0, 0), false), Part(1, Vec3(0, -0.003, 0), true),
                  Part(2, Vec3(0.007, 0, 0), true),  Part(3, Vec3(0, 0, 0.002), false),
                  Part(4, Vec3(0, 0.004, 0), true),  Part(5, Vec3::Zero(), false, true)};
  const std::vector<SurveyRecord> records =
      SurveyRecords(3, Method::kVerging, survey, truth, Tolerance());
  ASSERT_EQ(records.size(), 7u);
  EXPECT_TRUE(records.back().truth_missing);
  EXPECT_FALSE(records.back().unseen);
  EXPECT_NEAR(records[2].shift_error_m, 0.001, 1e-12);
  EXPECT_NEAR(records[4].truth_tolerance_d2, 16.0, 1e-9);
  const SurveyScore s = ScoreSurvey(records, Method::kVerging, 0.005);
  EXPECT_EQ(s.measured, 5);
  EXPECT_EQ(s.displaced, 2);  // parts 2 and 3
  EXPECT_EQ(s.detected, 1);
  EXPECT_EQ(s.within, 2);  // parts 0 and 1; part 4 (16 > 12.6) is neither
  EXPECT_EQ(s.false_alarms, 1);
  EXPECT_EQ(s.missing, 2);
  EXPECT_EQ(s.missing_unseen, 1);
  EXPECT_DOUBLE_EQ(s.detection_rate(), 0.5);
  EXPECT_DOUBLE_EQ(s.false_alarm_rate(), 0.5);
  // Another method's records do not count.
  EXPECT_EQ(ScoreSurvey(records, Method::kPhotogrammetry, 0.005).measured, 0);
}

}  // namespace
}  // namespace verge::evaluation
