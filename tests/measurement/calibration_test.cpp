#include "verge/measurement/calibration.hpp"

#include "measurement/verging_fakes.hpp"
#include "support/test_support.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::measurement {
namespace {

using test::CrossesDetector;
using test::FakeHead;
using test::PointDetector;

HeadCalibration TrueHead(double left_yaw_deg, double right_yaw_deg) {
  HeadCalibration c;
  c.geometry.camera_forward_m = 0.02;
  c.geometry.joint_zero =
      JointVector(DegToRad(1.3), DegToRad(-0.9), DegToRad(0.6), DegToRad(-0.45));
  c.geometry.left_mount_ypr.x() = DegToRad(left_yaw_deg);
  c.geometry.right_mount_ypr.x() = DegToRad(right_yaw_deg);
  return c;
}

TEST(DistanceToCentralCross, ExactForAnObliquePlate) {
  // Plate 1.1 m away, turned 25 deg about the vertical, crosses 0.2 m apart.
  const Vec3 centre(0.05, 0.0, 1.1);
  const Vec3 along = Vec3(std::cos(DegToRad(25)), 0, std::sin(DegToRad(25)));
  std::array<Vec3, 3> rays;
  for (int k = 0; k < 3; ++k) rays[k] = (centre + (k - 1) * 0.2 * along).normalized();
  const auto d = DistanceToCentralCross(rays, 0.2);
  ASSERT_TRUE(d.has_value());
  EXPECT_NEAR(*d, centre.norm(), 1e-12);
}

TEST(HardStops, RecoverPanAndTiltZerosWithinAResolution) {
  const HeadCalibration truth = TrueHead(0, 0);
  FakeHead head(truth, 3);
  const HardStopSummary s = CalibratePanTiltZeros(head);
  ASSERT_TRUE(s.ok) << s.message;
  // Each stop reading is rounded to a count: the midpoint is within one count.
  const JointVector res = HeadSpec::EuroHead().resolution_rad;
  EXPECT_NEAR(s.joint_zero[kPan], truth.geometry.joint_zero[kPan], res[kPan]);
  EXPECT_NEAR(s.joint_zero[kTilt], truth.geometry.joint_zero[kTilt], res[kTilt]);
  EXPECT_NEAR(head.ReadEncoders()[kPan], s.joint_zero[kPan], res[kPan]);
}

// The effective vergence zero of a camera with mount yaw: the encoder reading at which its
// optical axis is parallel to the head's forward direction.
double EffectiveZero(const HeadCalibration& truth, Side side) {
  return side == Side::kLeft
             ? truth.geometry.joint_zero[kVergeLeft] + truth.geometry.left_mount_ypr.x()
             : truth.geometry.joint_zero[kVergeRight] - truth.geometry.right_mount_ypr.x();
}

TEST(ThreeCrosses, RecoverVergenceZerosWithinAFewResolutions) {
  const std::uint64_t seed = verge::test::TestSeed(7);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  for (double yaw : {-1.5, 0.0, 0.8}) {
    const HeadCalibration truth = TrueHead(yaw, -0.3);
    FakeHead head(truth, DeriveSeed(seed, 1));
    // The plate "roughly in front": 0.7 m ahead, 4 cm to the side, at the cameras' height.
    const Vec3 plate(0.72, 0.04, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m);
    SyntheticCrossDetector det = CrossesDetector(head, plate, 0.2, 0.05, DeriveSeed(seed, 2));
    HeadCalibration nominal;
    nominal.geometry.camera_forward_m = 0.02;
    const HeadCalibrationSummary s =
        CalibrateHead(head, det, nominal, VergenceCalibrationOptions{});
    ASSERT_TRUE(s.ok) << s.BriefReport();
    // Cross centres to 0.05 px give each distance to ~0.1 mm; the triangle turns the
    // remaining distance mismatch into angle through 1/b: 3 vergence counts (0.09 deg).
    const double res = HeadSpec::EuroHead().resolution_rad[kVergeLeft];
    EXPECT_NEAR(s.calibrated.geometry.joint_zero[kVergeLeft], EffectiveZero(truth, Side::kLeft),
                3 * res)
        << "yaw " << yaw << ": " << s.BriefReport();
    EXPECT_NEAR(s.calibrated.geometry.joint_zero[kVergeRight], EffectiveZero(truth, Side::kRight),
                3 * res)
        << "yaw " << yaw;
    EXPECT_NEAR(s.vergence.distance_left_m, s.vergence.distance_right_m, 1e-3);
  }
}

TEST(ThreeCrosses, AfterCalibrationTheYawNoLongerBiasesVerging) {
  // 1.2 deg of left-camera yaw: verging with the nominal belief is biased by ~Z^2/b * yaw
  // (0.47 m at 2 m); after the head calibration it is within a few limit sigmas.
  const std::uint64_t seed = verge::test::TestSeed(9);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const HeadCalibration truth = TrueHead(1.2, 0.0);
  FakeHead head(truth, DeriveSeed(seed, 1));
  const Vec3 plate(0.7, 0.0, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m);
  SyntheticCrossDetector crosses = CrossesDetector(head, plate, 0.2, 0.05, DeriveSeed(seed, 2));
  HeadCalibration nominal;
  nominal.geometry.camera_forward_m = 0.02;
  const HeadCalibrationSummary cal =
      CalibrateHead(head, crosses, nominal, VergenceCalibrationOptions{});
  ASSERT_TRUE(cal.ok) << cal.BriefReport();
  const Vec3 p_true(2.0, -0.2, 0.3);
  const double limit =
      DepthSigmaLimit(2.0, 0.18, HeadSpec::EuroHead().resolution_rad[2], 0.1, 800.0);
  HeadCalibration stale = nominal;  // pan/tilt zeros known, vergence zeros not
  stale.geometry.joint_zero = cal.hard_stops.joint_zero;
  for (bool calibrated : {false, true}) {
    SyntheticDetector det = PointDetector(head, p_true, 0.1, DeriveSeed(seed, 3));
    const VergeSummary s =
        Verge(head, det, calibrated ? cal.calibrated : stale, p_true, VergeOptions{});
    ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
    const double err = (s.p_in_head - p_true).norm();
    if (calibrated) {
      // Calibration error of ~3 counts plus the loop's noise: 5 limit sigmas.
      EXPECT_LT(err, 5 * limit) << s.BriefReport();
    } else {
      EXPECT_GT(err, 30 * limit) << s.BriefReport();
    }
  }
}

}  // namespace
}  // namespace verge::measurement
