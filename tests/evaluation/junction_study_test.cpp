// The single-junction study (evaluation/junction_study.hpp) on small settings: the section
// IV table's verging column is filled (the verging loop's stereo gate accepts the fixations
// of a head calibrated with the mount step) and its numbers are plausible; the sweep preset
// verges at the physical limit and its recalibration absorbs an extra camera yaw that a
// stale calibration does not.
#include "verge/evaluation/junction_study.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <string>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/evaluation/metrics.hpp"

namespace verge::evaluation {
namespace {

PaperOptions SmallPaper() {
  PaperOptions o;
  o.scene_path = test::DatasetPath("mockup/scene.json");
  o.seed = test::TestSeed(1);
  o.threads = 2;
  o.misalignments_rad = {DegToRad(0.0)};
  o.junctions_per_bin = 2;
  o.table_repeats = 1;
  return o;
}

TEST(JunctionStudy, SectionIvTableHasAVergingColumn) {
  const PaperOptions o = SmallPaper();
  SCOPED_TRACE(test::SeedTrace(o.seed));
  const PaperResult r = RunPaper(o);
  ASSERT_EQ(r.bins.size(), 3u);
  int verging = 0, verging_ok = 0;
  for (const PaperMeasurement& m : r.measurements) {
    if (m.experiment != StudyExperiment::kTable || m.method != JunctionMethod::kVerging) continue;
    ++verging;
    verging_ok += m.ok();
    SCOPED_TRACE("junction " + std::to_string(m.junction_id) + ": " + JunctionStatusName(m.status));
    // Never refused by the stereo gate: the calibration carries the mount step.
    EXPECT_NE(m.status, JunctionStatus::kStereoMismatch);
  }
  ASSERT_GT(verging, 0);
  EXPECT_GE(verging_ok, verging - 1) << "nearly every fixation converges";
  int bins_filled = 0;
  for (const PaperBin& b : r.bins) {
    int n = 0;
    const double v = MeanErrorPercent(r, StudyExperiment::kTable, JunctionMethod::kVerging, -1,
                                      b.lo_m, b.hi_m, &n);
    SCOPED_TRACE(b.label);
    if (n == 0) continue;
    ++bins_filled;
    ASSERT_TRUE(std::isfinite(v));
    // Plausible: above zero, below the paper's ~5-10 % (the simulated head meets the
    // limit of a few tenths of a percent to a few percent).
    EXPECT_GT(v, 0.0);
    EXPECT_LT(v, 5.0);
    // Within a few times the 1-sigma depth limit (a mean |error| of a 3-D point).
    EXPECT_LT(v, 10.0 * LimitPercent(r, 0.5 * (b.lo_m + b.hi_m)));
  }
  EXPECT_GE(bins_filled, 2);
  // Fig. 8 at zero misalignment: the verging column is filled too.
  int n8 = 0;
  const double v8 = MeanErrorPercent(r, StudyExperiment::kFig8, JunctionMethod::kVerging, 0,
                                     r.bins.front().lo_m, r.bins.back().hi_m, &n8);
  EXPECT_GT(n8, 0);
  EXPECT_LT(v8, 5.0);
}

// A setting whose calibration fails is not measured on a fallback head: with the plate out
// of view every measurement of every method says CALIBRATION_FAILED, none is OK.
TEST(JunctionStudy, AFailedCalibrationIsNotMeasured) {
  PaperOptions o = SmallPaper();
  o.rig.plate_offset_m = 1.5;
  SCOPED_TRACE(test::SeedTrace(o.seed));
  const PaperResult r = RunPaper(o);
  ASSERT_FALSE(r.measurements.empty());
  for (const PaperMeasurement& m : r.measurements) {
    EXPECT_EQ(m.status, JunctionStatus::kCalibrationFailed)
        << JunctionMethodName(m.method) << " junction " << m.junction_id;
    EXPECT_STREQ(JunctionStatusName(m.status), FixStatusName(FixStatus::kCalibrationFailed));
    EXPECT_FALSE(m.ok());
  }
}

// The sweep preset (`verge measure`) at 1, 2 and 3 m, two junctions each, and one extra
// left-camera yaw of 1 deg at 2 m.
TEST(JunctionStudy, SweepVergesAtTheLimitAndRecalibrationAbsorbsTheYaw) {
  SweepOptions o;
  o.scene_path = test::DatasetPath("mockup/scene.json");
  o.seed = test::TestSeed(1);
  o.distances_m = {1.0, 2.0, 3.0};
  o.misalignments_rad = {DegToRad(1.0)};
  o.trials = 2;
  SCOPED_TRACE(test::SeedTrace(o.seed));
  const SweepResult r = RunSweep(o);
  int verging = 0, verging_ok = 0;
  double sum_sq = 0.0;
  std::map<JunctionMethod, double> mis_range_error, mis_limit;
  for (const JunctionMeasurement& m : r.measurements) {
    EXPECT_EQ(m.observer, simulation::Observer::kSynthetic);
    if (m.experiment == StudyExperiment::kMisalignment) {
      if (!m.ok()) continue;
      mis_range_error[m.method] += std::abs(m.range_error_m);
      mis_limit[m.method] += m.limit_m;
      continue;
    }
    EXPECT_NE(m.method, JunctionMethod::kVergingStale)
        << "the distance sweep has no stale calibration";
    if (m.method != JunctionMethod::kVerging) continue;
    ++verging;
    verging_ok += m.ok();
    SCOPED_TRACE("junction " + std::to_string(m.junction_id) + ": " + JunctionStatusName(m.status));
    EXPECT_NEAR(m.distance_m, m.nominal_distance_m, 0.1 * m.nominal_distance_m);
    if (m.ok()) sum_sq += std::pow(m.range_error_m / m.limit_m, 2);
  }
  ASSERT_GE(verging, 5) << "placements at 1-3 m exist";
  EXPECT_GE(verging_ok, verging - 1) << "nearly every fixation converges";
  // At the limit: were the range errors unit normals in limit units, the RMS of 6 of them
  // would stay below 1.94 with probability 0.999 (chi-square, 6 dof); the tolerance is 2.
  EXPECT_LT(std::sqrt(sum_sq / std::max(1, verging_ok)), 2.0);
  // 1 deg of extra yaw biases the range by ~Z^2/b * psi (~390 mm at 2 m): a stale
  // calibration carries it (more than 20 limits), the recalibrated head does not (within
  // 3 limits).
  const JunctionMethod stale = JunctionMethod::kVergingStale, fresh = JunctionMethod::kVerging;
  ASSERT_GT(mis_limit[stale], 0.0);
  ASSERT_GT(mis_limit[fresh], 0.0);
  EXPECT_GT(mis_range_error[stale] / mis_limit[stale], 20.0);
  EXPECT_LT(mis_range_error[fresh] / mis_limit[fresh], 3.0);
}

// The statuses the CSV and the reports print: distinct names, the loop's own spelling for
// the loop's statuses (VergeStatusName), OK only for a converged loop.
TEST(JunctionStudy, StatusNamesAreDistinctAndFollowTheLoop) {
  std::set<std::string> names;
  for (int s = 0; s <= static_cast<int>(JunctionStatus::kCalibrationFailed); ++s)
    names.insert(JunctionStatusName(static_cast<JunctionStatus>(s)));
  EXPECT_EQ(names.size(), static_cast<size_t>(JunctionStatus::kCalibrationFailed) + 1);
  EXPECT_EQ(names.count("unknown"), 0u);
  using measurement::VergeStatus;
  EXPECT_EQ(JunctionStatusFromVerge(VergeStatus::kConverged), JunctionStatus::kOk);
  for (VergeStatus v :
       {VergeStatus::kNotConverged, VergeStatus::kJunctionNotFound, VergeStatus::kJointLimit,
        VergeStatus::kHeadFault, VergeStatus::kNoFixation, VergeStatus::kStereoMismatch}) {
    EXPECT_STREQ(JunctionStatusName(JunctionStatusFromVerge(v)), measurement::VergeStatusName(v));
  }
  EXPECT_STREQ(StudyExperimentName(StudyExperiment::kMisalignment), "misalignment");
}

TEST(JunctionStudy, BadOptionsAreNamed) {
  PaperOptions o = SmallPaper();
  o.junctions_per_bin = 0;
  EXPECT_THROW(o.Validate(), Error);
  o = SmallPaper();
  o.head_calibration = "nominal";
  try {
    o.Validate();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nominal"), std::string::npos) << e.what();
  }
  SweepOptions s;
  s.distances_m = {0.3};
  try {
    s.Validate();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--distances"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace verge::evaluation
