// The survey's pooling of the fixes' part offsets: the exact linear-Gaussian answer, the
// flag's false-alarm rate and power, the parts looked for and never found, bad options.
#include "verge/localization/survey.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/statistics.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {
namespace {

ModelTolerance Tolerance() {
  ModelTolerance t;
  t.part_shift_sigma_m = 0.003;
  t.part_rotation_sigma_rad = DegToRad(0.2);
  return t;
}

Vec6 Sigma(const ModelTolerance& t) {
  Vec6 s;
  s << Vec3::Constant(t.part_shift_sigma_m), Vec3::Constant(t.part_rotation_sigma_rad);
  return s;
}

// What a fix reports of a part when its measurements alone say offset ~ N(data, C): the
// posterior under the prior N(0, diag(prior_sigma^2)).
PartReport Report(int part, const Vec6& data, const Mat6& C, const Vec6& prior_sigma) {
  const Mat6 info = Mat6(prior_sigma.cwiseAbs2().cwiseInverse().asDiagonal()) + C.inverse();
  PartReport r;
  r.part = part;
  r.junctions = 2;
  r.prior_sigma = prior_sigma;
  r.covariance = info.inverse();
  const Vec6 x = r.covariance * C.inverse() * data;
  r.shift_m = x.head<3>();
  r.rotation_rad = x.tail<3>();
  return r;
}

LocalizationSummary Fix(std::vector<PartReport> parts) {
  LocalizationSummary s;
  s.status = LocalizationStatus::kOk;
  s.parts = std::move(parts);
  return s;
}

// A data covariance of full rank: 1 mm, 0.05 deg, with some correlation.
Mat6 DataCovariance(double scale) {
  Vec6 sd;
  sd << Vec3::Constant(0.001), Vec3::Constant(DegToRad(0.05));
  Mat6 corr = Mat6::Identity();
  corr(0, 4) = corr(4, 0) = 0.3;
  corr(1, 2) = corr(2, 1) = -0.2;
  return scale * sd.asDiagonal() * corr * sd.asDiagonal();
}

TEST(Survey, PoolsTwoFixesAsOneJointMeasurement) {
  const ModelTolerance t = Tolerance();
  const Vec6 s = Sigma(t);
  Vec6 d1, d2;
  d1 << 0.002, -0.001, 0.0005, 0.001, 0.0, -0.002;
  d2 << 0.003, 0.0, 0.001, 0.0, 0.001, -0.001;
  const Mat6 C1 = DataCovariance(1.0), C2 = DataCovariance(2.5);
  SurveyOptions o;
  o.tolerance = t;
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{});
  const SurveySummary survey =
      PoolSurvey({Fix({Report(4, d1, C1, s)}), Fix({Report(4, d2, C2, s)})}, map, o);
  ASSERT_EQ(survey.fixes, 2);
  ASSERT_EQ(survey.parts.size(), 1u);
  const SurveyPart& p = survey.parts[0];
  EXPECT_EQ(p.part, 4);
  EXPECT_EQ(p.fixes, 2);
  EXPECT_EQ(p.junctions, 4);
  // The data of both fixes as one: C = (C1^-1 + C2^-1)^-1, d = C (C1^-1 d1 + C2^-1 d2).
  const Mat6 C = (C1.inverse() + C2.inverse()).inverse();
  const Vec6 d = C * (C1.inverse() * d1 + C2.inverse() * d2);
  const Mat6 Q = s.cwiseAbs2().asDiagonal();
  const double chi2 = d.dot((Q + C).ldlt().solve(d));
  EXPECT_NEAR(p.chi2, chi2, 1e-6 * chi2);
  EXPECT_EQ(p.dof, 6);
  EXPECT_EQ(p.flagged, chi2 > ChiSquareQuantile(o.flag_probability, 6));
  const Mat6 P = (Q.inverse() + C.inverse()).inverse();
  const Vec6 x = P * C.inverse() * d;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(p.shift_m[i], x[i], 1e-9);
    EXPECT_NEAR(p.rotation_rad[i], x[3 + i], 1e-9);
  }
  EXPECT_LT((p.covariance - P).norm(), 1e-9 * P.norm());
}

// A fix that displaced the part (wide shift prior) contributes the same data: the pooled
// test does not depend on the prior each fix used.
TEST(Survey, TheFixesPriorsDoNotChangeThePooledEvidence) {
  const ModelTolerance t = Tolerance();
  const Vec6 s = Sigma(t);
  Vec6 wide = s;
  wide.head<3>() *= ModelTolerance::kDisplacedShiftScale;
  Vec6 d;
  d << 0.02, 0.0, -0.001, 0.0, 0.0, 0.001;
  const Mat6 C = DataCovariance(1.0);
  SurveyOptions o;
  o.tolerance = t;
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{});
  PartReport displaced = Report(2, d, C, wide);
  displaced.displaced = true;
  const SurveySummary a = PoolSurvey({Fix({Report(2, d, C, s)})}, map, o);
  const SurveySummary b = PoolSurvey({Fix({displaced})}, map, o);
  ASSERT_EQ(a.parts.size(), 1u);
  ASSERT_EQ(b.parts.size(), 1u);
  EXPECT_NEAR(a.parts[0].chi2, b.parts[0].chi2, 1e-6 * a.parts[0].chi2);
  EXPECT_TRUE(a.parts[0].flagged);
  EXPECT_EQ(b.parts[0].displaced_fixes, 1);
  // Flagged: reported under the wide prior, so a 2 cm shift is not shrunk to the tolerance.
  EXPECT_NEAR(b.parts[0].shift_m.x(), 0.02, 0.002);
  EXPECT_NEAR(a.parts[0].shift_m.x(), b.parts[0].shift_m.x(), 1e-9);
}

// Parts drawn from the tolerance are flagged at 1 - flag_probability; parts shifted by
// 5 sigma of the tolerance along one axis, seen at 1 mm, nearly always.
TEST(Survey, FlagsAtItsFalseAlarmRateAndFindsLargeShifts) {
  const ModelTolerance t = Tolerance();
  const Vec6 s = Sigma(t);
  const std::uint64_t seed = test::TestSeed(5);
  SCOPED_TRACE(test::SeedTrace(seed));
  Rng rng(seed);
  const Mat6 C = DataCovariance(1.0);
  const Eigen::LLT<Mat6> C_llt(C);
  SurveyOptions o;
  o.tolerance = t;
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{});
  const int n = 2000;
  int within_flagged = 0, shifted_flagged = 0;
  for (int k = 0; k < n; ++k) {
    Vec6 truth, noise;
    for (int i = 0; i < 6; ++i) truth[i] = s[i] * StandardNormal(rng);
    for (int i = 0; i < 6; ++i) noise[i] = StandardNormal(rng);
    const Vec6 d = truth + C_llt.matrixL() * noise;
    within_flagged += PoolSurvey({Fix({Report(1, d, C, s)})}, map, o).parts[0].flagged ? 1 : 0;
    Vec6 shifted = truth;
    shifted[1] += 5.0 * s[1];
    const Vec6 ds = shifted + C_llt.matrixL() * noise;
    shifted_flagged += PoolSurvey({Fix({Report(1, ds, C, s)})}, map, o).parts[0].flagged ? 1 : 0;
  }
  // Binomial(2000, 0.01): mean 20, sd 4.4; the band is 3.5 sd either side.
  EXPECT_GE(within_flagged, 5);
  EXPECT_LE(within_flagged, 36);
  // chi2_6 of a 5-sigma shift (plus the drawn offset and noise) against its 0.99 quantile,
  // 16.8: the mean is about 6 + 25 / 1.1.
  EXPECT_GE(shifted_flagged, n * 8 / 10);
}

TEST(Survey, APartLookedForAndNeverMeasuredIsUnseen) {
  SurveyOptions o;
  o.tolerance = Tolerance();
  MapJunction j;
  j.id = 9;
  j.parts = {3};
  j.part_centroids = {Vec3::Zero()};
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{j});
  LocalizationSummary fix = Fix({});
  JunctionReport miss;
  miss.junction_id = 9;
  miss.outcome = JunctionOutcome::kMeasured;
  miss.measure_status = MeasureStatus::kNotFound;
  fix.junctions = {miss, miss};
  EXPECT_TRUE(PoolSurvey({fix}, map, o).parts.empty());  // two visits: not yet
  fix.junctions.push_back(miss);
  const SurveySummary survey = PoolSurvey({fix}, map, o);
  ASSERT_EQ(survey.parts.size(), 1u);
  EXPECT_EQ(survey.parts[0].part, 3);
  EXPECT_TRUE(survey.parts[0].unseen);
  EXPECT_EQ(survey.parts[0].not_found, 3);
  EXPECT_EQ(survey.unseen(), 1);
  // A LOST fix says nothing of the structure.
  fix.status = LocalizationStatus::kLost;
  EXPECT_TRUE(PoolSurvey({fix}, map, o).parts.empty());
}

// A tolerance of shifts alone: the rotations stay at the design and the test counts the
// three shift directions.
TEST(Survey, ATolerancedShiftAloneIsSurveyedOnItsThreeAxes) {
  ModelTolerance t = Tolerance();
  t.part_rotation_sigma_rad = 0.0;
  Vec6 s = Sigma(t);
  Vec6 d;
  d << 0.02, 0.0, 0.0, 0.0, 0.0, 0.0;
  // What a fix reports: the shift block as Report gives it, the rotation held at zero.
  Vec6 s_full = Sigma(Tolerance());
  PartReport r = Report(6, d, DataCovariance(1.0), s_full);
  r.prior_sigma = s;
  r.rotation_rad.setZero();
  r.covariance.bottomRows<3>().setZero();
  r.covariance.rightCols<3>().setZero();
  SurveyOptions o;
  o.tolerance = t;
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{});
  const SurveySummary survey = PoolSurvey({Fix({r})}, map, o);
  ASSERT_EQ(survey.parts.size(), 1u);
  EXPECT_EQ(survey.parts[0].dof, 3);
  EXPECT_TRUE(survey.parts[0].flagged);
  EXPECT_EQ(survey.parts[0].rotation_rad, Vec3::Zero());
  EXPECT_NEAR(survey.parts[0].shift_m.x(), 0.02, 0.003);
}

TEST(Survey, RefusesAnExactModel) {
  const FreeSpaceJunctionMap map(std::vector<MapJunction>{});
  SurveyOptions o;
  EXPECT_THAT([&] { PoolSurvey({}, map, o); },
              testing::ThrowsMessage<Error>(testing::HasSubstr("needs a model tolerance")));
  o.tolerance = Tolerance();
  o.flag_probability = 1.0;
  EXPECT_THAT([&] { PoolSurvey({}, map, o); },
              testing::ThrowsMessage<Error>(testing::HasSubstr("flag_probability")));
}

}  // namespace
}  // namespace verge::localization
