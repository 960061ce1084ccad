#include "verge/measurement/calibration.hpp"

#include <fstream>
#include <limits>
#include <memory>

#include "measurement/verging_fakes.hpp"
#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/mount_calibration.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/renderer.hpp"

namespace verge::measurement {
using namespace verge::simulation;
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

// The synthetic crosses, refused as a camera would miss them when one is less than an arm's
// length (30 px) from the image border.
class InViewCrosses : public CrossDetector {
 public:
  InViewCrosses(SyntheticCrossDetector inner, const CameraIntrinsics& camera)
      : inner_(std::move(inner)), width_(camera.width), height_(camera.height) {}
  bool Detect(const StereoFrame& frame, Side side, std::array<Vec2, 3>* pixels,
              std::string* reason) override {
    if (!inner_.Detect(frame, side, pixels, reason)) return false;
    for (const Vec2& p : *pixels) {
      if (p.x() < 30 || p.x() > width_ - 30 || p.y() < 30 || p.y() > height_ - 30) {
        *reason = "a cross out of view";
        return false;
      }
    }
    return true;
  }

 private:
  SyntheticCrossDetector inner_;
  double width_, height_;
};

// The plate put well off the middle (12 cm to the side at 0.72 m): at the start pose an outer
// cross is out of both cameras' view. Without the vergence search the calibration stops
// there, naming the camera; with it each camera turns towards the plate and the zeros come
// out within the same few counts as from a plate in front.
TEST(ThreeCrosses, APlateOffTheMiddleIsFoundByTurningTheCameras) {
  const std::uint64_t seed = verge::test::TestSeed(8);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const HeadCalibration truth = TrueHead(0.8, -0.3);
  const Vec3 plate(0.72, 0.12, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m);
  HeadCalibration nominal;
  nominal.geometry.camera_forward_m = 0.02;
  for (int steps : {0, VergenceCalibrationOptions{}.plate_search_steps}) {
    SCOPED_TRACE("plate_search_steps " + std::to_string(steps));
    FakeHead head(truth, DeriveSeed(seed, 1));
    InViewCrosses det(CrossesDetector(head, plate, 0.2, 0.05, DeriveSeed(seed, 2)), truth.left);
    VergenceCalibrationOptions o;
    o.plate_search_steps = steps;
    const HeadCalibrationSummary s = CalibrateHead(head, det, nominal, o);
    if (steps == 0) {
      EXPECT_FALSE(s.ok);
      EXPECT_THAT(s.BriefReport(), ::testing::HasSubstr("a cross out of view"));
      continue;
    }
    ASSERT_TRUE(s.ok) << s.BriefReport();
    const double res = HeadSpec::EuroHead().resolution_rad[kVergeLeft];
    EXPECT_NEAR(s.calibrated.geometry.joint_zero[kVergeLeft], EffectiveZero(truth, Side::kLeft),
                3 * res)
        << s.BriefReport();
    EXPECT_NEAR(s.calibrated.geometry.joint_zero[kVergeRight], EffectiveZero(truth, Side::kRight),
                3 * res)
        << s.BriefReport();
    EXPECT_NEAR(s.vergence.distance_left_m, s.vergence.distance_right_m, 1e-3);
  }
}

TEST(VergenceCalibrationOptions, SearchOptionsAreValidated) {
  VergenceCalibrationOptions o;
  o.plate_search_step_rad = 0.0;
  EXPECT_THROW(o.Validate(), Error);
  o = VergenceCalibrationOptions{};
  o.plate_search_steps = 21;
  EXPECT_THROW(o.Validate(), Error);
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

// A head whose cameras sit about a millimetre off their vergence axes, pitched and rolled
// by fractions of a degree: what section II.B does not model (the scene file's figures).
HeadCalibration MountedHead() {
  HeadCalibration c = TrueHead(0.6, -0.7);
  c.geometry.left_mount_ypr.tail<2>() = Vec2(DegToRad(-0.4), DegToRad(0.8));
  c.geometry.right_mount_ypr.tail<2>() = Vec2(DegToRad(0.5), DegToRad(-0.6));
  c.geometry.left_mount_offset_m = Vec3(0.001, -0.0005, 0.0008);
  c.geometry.right_mount_offset_m = Vec3(-0.0008, 0.0006, -0.0005);
  return c;
}

// The 9 x 6 board of the rig, `distance` ahead at the cameras' height, turned a little.
PlanarTarget BoardInHead(const HeadCalibration& truth, double distance, double turn = 1.0) {
  PlanarTarget board;
  Mat3 facing;
  facing.col(0) = -Vec3::UnitY();
  facing.col(1) = -Vec3::UnitZ();
  facing.col(2) = Vec3::UnitX();
  const Mat3 R = facing * RotationFromRpy(DegToRad(8 * turn), DegToRad(-12 * turn), DegToRad(3));
  const Vec3 centre(0.5 * (board.cols - 1) * board.square_m,
                    0.5 * (board.rows - 1) * board.square_m, 0);
  board.world_T_target = Pose3::Identity();
  board.world_T_target.linear() = R;
  board.world_T_target.translation() =
      Vec3(distance, 0.02 * turn, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m) -
      R * centre;
  return board;
}

// Projects *board (which the placement callback moves) through the fake's truth.
SyntheticBoardDetector BoardDetectorFor(const FakeHead& head,
                                        std::shared_ptr<const PlanarTarget*> board, double sigma_px,
                                        std::uint64_t seed) {
  return SyntheticBoardDetector(
      [&head, board](Side s) -> std::optional<std::vector<Vec2>> {
        std::vector<Vec2> px;
        for (const Vec3& p : (*board)->FeaturePoints()) {
          const auto q = head.TruePixel((*board)->world_T_target * p, s);
          if (!q || !head.truth().left.InImage(*q, 8)) return std::nullopt;
          px.push_back(*q);
        }
        return px;
      },
      sigma_px, seed);
}

// Section II.B (hard stops, three crosses) on `head` with `nominal`, then the mount step with
// the board at 0.7 and 1.6 m.
struct TwoStep {
  HeadCalibrationSummary ii_b;
  MountCalibrationSummary mounts;
};
TwoStep CalibrateBoth(FakeHead& head, std::uint64_t seed, HeadCalibration nominal = {}) {
  const HeadCalibration& truth = head.truth();
  const Vec3 plate(0.72, 0.04, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m);
  SyntheticCrossDetector crosses = CrossesDetector(head, plate, 0.2, 0.05, DeriveSeed(seed, 2));
  nominal.geometry.camera_forward_m = truth.geometry.camera_forward_m;
  TwoStep out;
  out.ii_b = CalibrateHead(head, crosses, nominal, VergenceCalibrationOptions{});
  if (!out.ii_b.ok) return out;
  MountCalibrationOptions o;
  const PlanarTarget boards[2] = {BoardInHead(truth, o.board_distances_guess_m[0], 1.0),
                                  BoardInHead(truth, o.board_distances_guess_m[1], -1.0)};
  auto current = std::make_shared<const PlanarTarget*>(&boards[0]);
  SyntheticBoardDetector det = BoardDetectorFor(head, current, 0.05, DeriveSeed(seed, 3));
  o.board_points = boards[0].FeaturePoints();
  o.seed = DeriveSeed(seed, 4);
  out.mounts = CalibrateCameraMounts(head, det, out.ii_b.calibrated, o, [&](int k) {
    *current = &boards[k];
    return true;
  });
  return out;
}

// The truth written as the mount step writes its answer: mount yaw folded into the
// vergence zero, the offset turned with it.
HeadGeometry TruthWithYawInZeros(HeadGeometry g) {
  for (Side s : {Side::kLeft, Side::kRight}) {
    Vec3& ypr = s == Side::kLeft ? g.left_mount_ypr : g.right_mount_ypr;
    Vec3& off = s == Side::kLeft ? g.left_mount_offset_m : g.right_mount_offset_m;
    g.joint_zero[s == Side::kLeft ? kVergeLeft : kVergeRight] +=
        s == Side::kLeft ? ypr.x() : -ypr.x();
    off = Eigen::AngleAxisd(-ypr.x(), Vec3::UnitZ()) * off;
    ypr.x() = 0;
  }
  return g;
}

// A point 1 to 3.5 m from the cameras, within +-25 deg of azimuth and +-15 deg of
// elevation, and the depth limit of docs/method.md (1 sigma) at its range.
Vec3 PointAhead(Rng& rng, double* limit) {
  const double range = Uniform(rng, 1.0, 3.5);
  const double az = DegToRad(Uniform(rng, -25, 25)), el = DegToRad(Uniform(rng, -15, 15));
  *limit = DepthSigmaLimit(range, 0.18, HeadSpec::EuroHead().resolution_rad[2], 0.1, 800.0);
  return Vec3(0, 0, 0.14) +
         range * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

TEST(MountCalibration, RecoversZerosPitchRollAndOffsetsWithinTheirSigmas) {
  const std::uint64_t seed = verge::test::TestSeed(21);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  FakeHead head(MountedHead(), DeriveSeed(seed, 1));
  const TwoStep cal = CalibrateBoth(head, seed);
  ASSERT_TRUE(cal.ii_b.ok) << cal.ii_b.BriefReport();
  ASSERT_TRUE(cal.mounts.ok) << cal.mounts.BriefReport();
  const HeadGeometry want = TruthWithYawInZeros(head.truth().geometry);
  const HeadGeometry& got = cal.mounts.calibrated.geometry;
  const HeadGeometry& ii_b = cal.ii_b.calibrated.geometry;
  EXPECT_GE(cal.mounts.views, 12);
  for (Side s : {Side::kLeft, Side::kRight}) {
    SCOPED_TRACE(s == Side::kLeft ? "left" : "right");
    const bool left = s == Side::kLeft;
    const CameraMountEstimate& e = left ? cal.mounts.left : cal.mounts.right;
    const int j = left ? kVergeLeft : kVergeRight;
    // 4 sigma: a false alarm once in ~16000 per quantity.
    EXPECT_NEAR(got.joint_zero[j], want.joint_zero[j], 4 * e.sigma_zero_rad)
        << cal.mounts.BriefReport();
    // Section II.B alone is tens of counts off.
    EXPECT_GT(std::abs(ii_b.joint_zero[j] - want.joint_zero[j]),
              10 * std::abs(got.joint_zero[j] - want.joint_zero[j]));
    const Vec3& ypr = left ? got.left_mount_ypr : got.right_mount_ypr;
    const Vec3& ypr_true = left ? want.left_mount_ypr : want.right_mount_ypr;
    EXPECT_NEAR(ypr.y(), ypr_true.y(), 4 * e.sigma_pitch_rad);
    EXPECT_NEAR(ypr.z(), ypr_true.z(), 4 * e.sigma_roll_rad);
    const Vec3& off = left ? got.left_mount_offset_m : got.right_mount_offset_m;
    const Vec3& off_true = left ? want.left_mount_offset_m : want.right_mount_offset_m;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(off[i], off_true[i], 4 * e.sigma_offset_m[i]) << "offset " << i;
    }
    // 0.05 px corners: the fit's RMS is that noise (plus the encoder quantisation).
    EXPECT_LT(e.rms_px, 0.1);
  }
  EXPECT_NEAR(cal.mounts.corner_sigma_px, 0.05, 0.02);
  // The sum of the zeros sets the verged range, the difference turns points about the
  // head like a pan zero error: both within one encoder count (0.5 mm at 1 m). A zero
  // trades with the principal point (a turn), and only the x^2 term of the turn tells them
  // apart, which the tangential distortion p2 mimics; the fit estimates p1, p2 with a prior
  // of a checkerboard calibration's accuracy, so ~0.7 count is what the data hold (without
  // p1, p2 the sigmas were 3x smaller, but a camera calibration's p1, p2 error then biased
  // the zeros by 5-10 sigma).
  const double res = HeadSpec::EuroHead().resolution_rad[kVergeLeft];
  EXPECT_LT(cal.mounts.sigma_zero_sum_rad, 1.0 * res) << cal.mounts.BriefReport();
  EXPECT_LT(cal.mounts.sigma_zero_difference_rad, 1.0 * res) << cal.mounts.BriefReport();
  const double sum_err = (got.joint_zero[kVergeLeft] + got.joint_zero[kVergeRight]) -
                         (want.joint_zero[kVergeLeft] + want.joint_zero[kVergeRight]);
  EXPECT_LT(std::abs(sum_err), 4 * cal.mounts.sigma_zero_sum_rad);
}

TEST(MountCalibration, AfterItVergingIsWithinTheAccuracyLimit) {
  // Verging on 24 points at 1 to 3.5 m: the error over the physical depth limit of
  // docs/method.md, RMS over the points. The requirement is 1.5; with 24 points the RMS of an
  // estimator AT the limit stays under 1.4 with 3-sigma confidence. Section II.B alone is
  // biased by the centre offsets (~0.5 deg of zero per mm).
  const std::uint64_t seed = verge::test::TestSeed(23);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  FakeHead head(MountedHead(), DeriveSeed(seed, 1));
  const TwoStep cal = CalibrateBoth(head, seed);
  ASSERT_TRUE(cal.mounts.ok) << cal.ii_b.BriefReport() << "; " << cal.mounts.BriefReport();
  Rng rng(DeriveSeed(seed, 5));
  double ss[2] = {0, 0};
  int used[2] = {0, 0};
  const int n = 24;
  for (int i = 0; i < n; ++i) {
    double limit = 0;
    const Vec3 p_true = PointAhead(rng, &limit);
    for (int m = 0; m < 2; ++m) {
      const HeadCalibration& belief = m == 0 ? cal.ii_b.calibrated : cal.mounts.calibrated;
      SyntheticDetector det = PointDetector(head, p_true, 0.1, DeriveSeed(seed, 100 + i));
      // Section II.B does not model the mount pitch: the two cameras' rows disagree by
      // ~0.9 deg, which the loop's stereo gate would (rightly) call STEREO_MISMATCH; the
      // comparison is about the range, so the gate is off for it.
      VergeOptions vo;
      if (m == 0) vo.max_consistency_chi2 = std::numeric_limits<double>::infinity();
      const VergeSummary s = Verge(head, det, belief, p_true, vo);
      if (m == 0 && !s.usable()) continue;  // the unmodelled pitch can stall the 3-DOF loop
      ASSERT_EQ(s.status, VergeStatus::kConverged)
          << s.BriefReport() << " at " << p_true.transpose() << "; " << cal.mounts.BriefReport();
      ss[m] += std::pow((s.p_in_head - p_true).norm() / limit, 2);
      ++used[m];
    }
  }
  ASSERT_GE(used[0], n / 2);
  const double ratio_ii_b = std::sqrt(ss[0] / used[0]), ratio_mounts = std::sqrt(ss[1] / used[1]);
  EXPECT_LT(ratio_mounts, 1.5) << "section II.B alone: " << ratio_ii_b << "; "
                               << cal.mounts.BriefReport();
  EXPECT_GT(ratio_ii_b, 2.0 * ratio_mounts);
}

TEST(MountCalibration, ABoardOutOfViewIsAStatusNotAnError) {
  FakeHead head(MountedHead(), 3);
  PlanarTarget board = BoardInHead(head.truth(), 0.7);
  board.world_T_target.translation().y() += 2.0;  // far to the left of both cameras
  SyntheticBoardDetector det =
      BoardDetectorFor(head, std::make_shared<const PlanarTarget*>(&board), 0.05, 4);
  MountCalibrationOptions o;
  o.board_points = board.FeaturePoints();
  o.board_distances_guess_m = {0.7};
  const MountCalibrationSummary s = CalibrateCameraMounts(head, det, head.truth(), o);
  EXPECT_FALSE(s.ok);
  EXPECT_THAT(s.message, ::testing::HasSubstr("board placement 1 of 1"));
  EXPECT_THAT(s.message, ::testing::HasSubstr("not seen by both cameras"));
  EXPECT_THAT(s.message, ::testing::HasSubstr("board not wholly in view"));
  // An aborted placement is a status too; two placements need the callback.
  o.board_distances_guess_m = {0.7, 1.6};
  const MountCalibrationSummary aborted =
      CalibrateCameraMounts(head, det, head.truth(), o, [](int) { return false; });
  EXPECT_THAT(aborted.message, ::testing::HasSubstr("aborted"));
  EXPECT_THAT([&] { CalibrateCameraMounts(head, det, head.truth(), o); },
              ::testing::ThrowsMessage<verge::Error>(::testing::HasSubstr("place_board")));
  o.board_points.resize(3);
  EXPECT_THAT([&] { CalibrateCameraMounts(head, det, head.truth(), o); },
              ::testing::ThrowsMessage<verge::Error>(::testing::HasSubstr("board_points")));
}

TEST(MountCalibration, APrincipalPointErrorIsAbsorbedAsATurnNotAnOffset) {
  // Believed principal points 1 px off (left -1, right +1: both cameras seem turned
  // outwards, the range-setting mode). The verging loop centres targets on the believed
  // point, so the mounts must take the error as a turn (0.07 deg); at one board distance a
  // lateral offset of ~1 mm looks the same, at two it does not. Verging from 1 to 3.5 m
  // then stays within the limit.
  const std::uint64_t seed = verge::test::TestSeed(25);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  FakeHead head(MountedHead(), DeriveSeed(seed, 1));
  HeadCalibration nominal;
  nominal.left.cx -= 1.0;
  nominal.right.cx += 1.0;
  const TwoStep cal = CalibrateBoth(head, seed, nominal);
  ASSERT_TRUE(cal.mounts.ok) << cal.ii_b.BriefReport() << "; " << cal.mounts.BriefReport();
  Rng rng(DeriveSeed(seed, 5));
  double ss = 0;
  const int n = 24;
  for (int i = 0; i < n; ++i) {
    double limit = 0;
    const Vec3 p_true = PointAhead(rng, &limit);
    SyntheticDetector det = PointDetector(head, p_true, 0.1, DeriveSeed(seed, 100 + i));
    const VergeSummary s = Verge(head, det, cal.mounts.calibrated, p_true, VergeOptions{});
    ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
    ss += std::pow((s.p_in_head - p_true).norm() / limit, 2);
  }
  EXPECT_LT(std::sqrt(ss / n), 1.5) << cal.mounts.BriefReport();
}

TEST(HeadCalibrationFile, RoundTripsTheMountsAndNamesTheFieldOfAnError) {
  const std::string dir = verge::test::MakeTempDir("head_file");
  HeadCalibration c = MountedHead();
  c.robot_T_head = PoseFromXyzRpy(Vec3(0.1, 0, 0.6), Vec3(0, 0, 0.2));
  c.vergence_zero_sigma_rad = Eigen::Vector2d(1.2e-4, 0.9e-4);
  WriteCameraYaml(dir + "/left.yaml", c.left);
  WriteCameraYaml(dir + "/right.yaml", c.right);
  WriteHeadCalibration(dir + "/head.json", c, "left.yaml", "right.yaml");
  const HeadCalibration r = ReadHeadCalibration(dir + "/head.json");
  EXPECT_THAT(r.geometry.joint_zero, verge::test::IsNearVector(c.geometry.joint_zero, 1e-12));
  EXPECT_THAT(r.geometry.left_mount_ypr,
              verge::test::IsNearVector(c.geometry.left_mount_ypr, 1e-12));
  EXPECT_THAT(r.geometry.right_mount_offset_m,
              verge::test::IsNearVector(c.geometry.right_mount_offset_m, 1e-15));
  EXPECT_THAT(r.geometry.left_mount_offset_m,
              verge::test::IsNearVector(c.geometry.left_mount_offset_m, 1e-15));
  EXPECT_THAT(r.vergence_zero_sigma_rad,
              verge::test::IsNearVector(c.vergence_zero_sigma_rad, 1e-15));
  EXPECT_THAT(r.robot_T_head,
              verge::test::IsNearPose(c.robot_T_head, std::make_pair(1e-12, 1e-12)));
  // An offset of a metre is a unit mistake: the error names the file and the field.
  {
    std::ofstream(dir + "/bad.json")
        << R"({"format": "verge-head-calibration", "version": 1, "baseline_m": 0.18,
              "tilt_axis_height_m": 0.1, "camera_forward_m": 0, "camera_up_m": 0.04,
              "joint_zero_deg": [0, 0, 0, 0], "left_mount_offset_m": [1.0, 0, 0],
              "left_camera": "left.yaml", "right_camera": "right.yaml"})";
  }
  EXPECT_THAT([&] { ReadHeadCalibration(dir + "/bad.json"); },
              ::testing::ThrowsMessage<verge::Error>(::testing::AllOf(
                  ::testing::HasSubstr("bad.json"), ::testing::HasSubstr("left_mount_offset_m"))));
}

// A calibration's error covariance (the mount step's) survives the head file, and a
// malformed one is refused naming the file and the field.
TEST(HeadCalibrationFile, RoundTripsTheErrorCovarianceAndRefusesAnAsymmetricOne) {
  const std::string dir = verge::test::MakeTempDir("head_file_cov");
  HeadCalibration c = MountedHead();
  const int n = kCalibrationErrorSize;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k <= i; ++k) A(i, k) = 1e-4 * (1.0 + 0.1 * i) / (1.0 + i - k);
  c.error_covariance = A * A.transpose();
  ASSERT_EQ(CheckErrorCovariance(c.error_covariance), "");
  WriteCameraYaml(dir + "/left.yaml", c.left);
  WriteCameraYaml(dir + "/right.yaml", c.right);
  WriteHeadCalibration(dir + "/head.json", c, "left.yaml", "right.yaml");
  const HeadCalibration r = ReadHeadCalibration(dir + "/head.json");
  ASSERT_EQ(r.error_covariance.rows(), n);
  // JSON keeps doubles to the last bit (17 significant digits).
  EXPECT_EQ((r.error_covariance - c.error_covariance).cwiseAbs().maxCoeff(), 0.0);

  // Break the symmetry of one entry by 1 %: the reader names the file and the field.
  std::ifstream in(dir + "/head.json");
  Json j = Json::parse(in);
  j["error_covariance"]["rows"][3][5] = 1.01 * j["error_covariance"]["rows"][3][5].get<double>();
  std::ofstream(dir + "/asymmetric.json") << j.dump();
  EXPECT_THAT([&] { ReadHeadCalibration(dir + "/asymmetric.json"); },
              ::testing::ThrowsMessage<verge::Error>(::testing::AllOf(
                  ::testing::HasSubstr("asymmetric.json"), ::testing::HasSubstr("rows"),
                  ::testing::HasSubstr("not symmetric"))));
  // A parameter list of another layout is refused too.
  j = Json::parse(std::ifstream(dir + "/head.json"));
  j["error_covariance"]["parameters"][0] = "left.yaw_rad";
  std::ofstream(dir + "/renamed.json") << j.dump();
  EXPECT_THAT([&] { ReadHeadCalibration(dir + "/renamed.json"); },
              ::testing::ThrowsMessage<verge::Error>(::testing::AllOf(
                  ::testing::HasSubstr("renamed.json"), ::testing::HasSubstr("parameters"),
                  ::testing::HasSubstr("left.vergence_zero_rad"))));
}

// PerturbedCalibration moves exactly the parameters its layout names.
TEST(HeadCalibrationFile, PerturbedCalibrationFollowsTheErrorLayout) {
  const HeadCalibration c = MountedHead();
  Eigen::VectorXd d = Eigen::VectorXd::Zero(kCalibrationErrorSize);
  d[0] = 1e-3;   // left zero
  d[15] = 2e-3;  // right roll
  d[19] = 0.5;   // right cx
  d[21] = 0.01;  // right focal scale
  d[9] = -0.02;  // left k1
  d[25] = 1e-4;  // right p2
  const HeadCalibration p = PerturbedCalibration(c, d);
  EXPECT_DOUBLE_EQ(p.geometry.joint_zero[kVergeLeft], c.geometry.joint_zero[kVergeLeft] + 1e-3);
  EXPECT_DOUBLE_EQ(p.geometry.right_mount_ypr.z(), c.geometry.right_mount_ypr.z() + 2e-3);
  EXPECT_DOUBLE_EQ(p.right.cx, c.right.cx + 0.5);
  EXPECT_DOUBLE_EQ(p.right.fx, c.right.fx * 1.01);
  EXPECT_DOUBLE_EQ(p.left.distortion[0], c.left.distortion[0] - 0.02);
  EXPECT_DOUBLE_EQ(p.right.distortion[3], c.right.distortion[3] + 1e-4);
  EXPECT_DOUBLE_EQ(p.left.cx, c.left.cx);
  EXPECT_EQ(CalibrationErrorNames()[15], "right.mount_roll_rad");
  EXPECT_EQ(CalibrationErrorNames()[25], "right.p2");
  EXPECT_THROW(PerturbedCalibration(c, Eigen::VectorXd::Zero(3)), verge::Error);
}

}  // namespace
}  // namespace verge::measurement
