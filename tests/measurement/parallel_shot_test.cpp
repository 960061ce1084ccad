// The photogrammetry stereo shot: aimed with the believed kinematics, vergence as given,
// the junction detected in both images; it stops at the first failure.
#include "verge/measurement/parallel_shot.hpp"

#include <gtest/gtest.h>

#include "measurement/verging_fakes.hpp"
#include "verge/common/units.hpp"

namespace verge::measurement {
namespace {

HeadCalibration Truth() {
  HeadCalibration c;
  c.geometry.camera_forward_m = 0.02;
  c.geometry.joint_zero = JointVector(DegToRad(0.8), DegToRad(-0.4), DegToRad(0.3), DegToRad(-0.2));
  return c;
}

// A detector that finds nothing and counts its calls.
class NothingDetector : public JunctionDetector {
 public:
  int calls = 0;
  PixelDetection Detect(const StereoFrame&, Side, const Vec2&, const JointVector&) override {
    ++calls;
    PixelDetection d;
    d.reason = "nothing here";
    return d;
  }
};

TEST(ShootParallelStereo, AimsPanAndTiltAtThePointWithTheVergenceAsGiven) {
  const HeadCalibration truth = Truth();
  test::FakeHead head(truth, 11);
  const Vec3 p_in_head(2.0, 0.3, 0.7);
  SyntheticDetector detector = test::PointDetector(head, p_in_head, 0.1, 12);
  const Vec2 parallel(truth.geometry.joint_zero[kVergeLeft],
                      truth.geometry.joint_zero[kVergeRight]);
  const ParallelShot shot = ShootParallelStereo(head, detector, truth, p_in_head, parallel);
  ASSERT_TRUE(shot.ok()) << static_cast<int>(shot.status);
  const HeadKinematics k(truth.geometry);
  const JointVector aimed = k.EncoderFromTrue(*k.InverseFixate(p_in_head));
  const JointVector& res = head.spec().resolution_rad;
  // The reading lies within half a count of the commanded count (1e-12: rounding).
  for (int j : {kPan, kTilt})
    EXPECT_LE(std::abs(shot.encoders[j] - aimed[j]), 0.5 * res[j] + 1e-12) << "joint " << j;
  EXPECT_LE(std::abs(shot.encoders[kVergeLeft] - parallel[0]), 0.5 * res[kVergeLeft] + 1e-12);
  EXPECT_LE(std::abs(shot.encoders[kVergeRight] - parallel[1]), 0.5 * res[kVergeRight] + 1e-12);
  // The pixels are the detector's (the truth's projection plus 0.1 px noise: 5 sigma).
  const JointVector q = k.TrueFromEncoder(shot.encoders);
  const Vec2 pl = *truth.left.Project(k.HeadTCamera(q, Side::kLeft).inverse() * p_in_head);
  const Vec2 pr = *truth.right.Project(k.HeadTCamera(q, Side::kRight).inverse() * p_in_head);
  EXPECT_LT((shot.pixel_left - pl).norm(), 0.5);
  EXPECT_LT((shot.pixel_right - pr).norm(), 0.5);
  EXPECT_GT(shot.sigma_px_left, 0.0);
  EXPECT_GT(shot.sigma_px_right, 0.0);
}

TEST(ShootParallelStereo, StopsAtTheFirstFailedDetection) {
  const HeadCalibration truth = Truth();
  test::FakeHead head(truth, 13);
  NothingDetector detector;
  const ParallelShot shot = ShootParallelStereo(
      head, detector, truth, Vec3(2.0, 0.0, 0.5),
      Vec2(truth.geometry.joint_zero[kVergeLeft], truth.geometry.joint_zero[kVergeRight]));
  EXPECT_EQ(shot.status, ParallelShotStatus::kNotFound);
  EXPECT_EQ(shot.failed_side, Side::kLeft);
  EXPECT_EQ(shot.reason, "nothing here");
  EXPECT_EQ(detector.calls, 1);
}

TEST(ShootParallelStereo, AFailedMoveMakesNoDetector) {
  const HeadCalibration truth = Truth();
  test::FakeHead head(truth, 17);
  int made = 0;
  NothingDetector detector;
  const ParallelShot shot = ShootParallelStereo(
      head,
      [&]() -> JunctionDetector& {
        ++made;
        return detector;
      },
      truth, Vec3(2.0, 0.0, 0.5), Vec2(3.0, -3.0));  // vergence beyond the joint limits
  EXPECT_EQ(shot.status, ParallelShotStatus::kMoveFailed);
  EXPECT_EQ(shot.head_status, HeadStatus::kJointLimit);
  EXPECT_EQ(made, 0);
}

}  // namespace
}  // namespace verge::measurement
