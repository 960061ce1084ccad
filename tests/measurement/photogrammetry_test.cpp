#include "verge/measurement/photogrammetry.hpp"

#include "support/test_support.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/head_driver.hpp"

namespace verge::measurement {
namespace {

// Pixels of p_in_head in both cameras of geometry g at true angles q.
std::pair<Vec2, Vec2> Project(const HeadGeometry& g, const CameraIntrinsics& cl,
                              const CameraIntrinsics& cr, const JointVector& q, const Vec3& p) {
  const HeadKinematics k(g);
  return {*cl.Project(k.HeadTCamera(q, Side::kLeft).inverse() * p),
          *cr.Project(k.HeadTCamera(q, Side::kRight).inverse() * p)};
}

TEST(ParallelStereoPoint, ExactForParallelIdealCameras) {
  const HeadGeometry g;
  const CameraIntrinsics cam;
  const HeadKinematics k(g);
  const JointVector q(0.1, -0.05, 0, 0);  // pan and tilt, cameras parallel
  for (const Vec3& p : {Vec3(1.0, 0.1, 0.2), Vec3(3.0, -0.4, -0.3), Vec3(4.0, 0.3, 0.5)}) {
    const auto [pl, pr] = Project(g, cam, cam, q, p);
    const PointObservation o =
        ParallelStereoPoint(pl, pr, cam, cam, g.baseline_m, k.HeadTCamera(q, Side::kLeft), 0.1);
    EXPECT_THAT(o.p_in_head, verge::test::IsNearVector(p, 1e-9));
    // Depth sigma of formula (1): Z^2 / (f b) * sqrt(2) * sigma_px.
    const double z = (k.HeadTCamera(q, Side::kLeft).inverse() * p).z();
    const double expected = z * z / (800.0 * g.baseline_m) * std::sqrt(2.0) * 0.1;
    const Vec3 axis = k.HeadTCamera(q, Side::kLeft).linear().col(2);
    EXPECT_NEAR(std::sqrt(axis.dot(o.covariance * axis)), expected, 0.1 * expected);
  }
}

TEST(ParallelStereoPoint, BiasedByMisalignmentAsThePaperSays) {
  // A left camera yawed by psi shifts its image by f*psi: the disparity changes by
  // f*psi and the depth by about Z^2 / b * psi (section I, Fig. 1; Fig. 8).
  HeadGeometry truth;
  const CameraIntrinsics cam;
  const HeadGeometry believed;
  const JointVector q = JointVector::Zero();
  const Vec3 p(2.0, 0.0, 0.14);
  for (double yaw_deg : {-0.3, 0.3, 1.0}) {
    truth.left_mount_ypr.x() = DegToRad(yaw_deg);
    const auto [pl, pr] = Project(truth, cam, cam, q, p);
    const PointObservation o =
        ParallelStereoPoint(pl, pr, cam, cam, believed.baseline_m,
                            HeadKinematics(believed).HeadTCamera(q, Side::kLeft), 0.1);
    const double z = 2.0;
    const double d_disparity = std::tan(DegToRad(yaw_deg));  // normalised units
    const double z_biased = believed.baseline_m / (believed.baseline_m / z + d_disparity);
    EXPECT_NEAR(o.p_in_head.x(), z_biased, 0.01 * std::abs(z_biased - z)) << yaw_deg;
    EXPECT_GT(std::abs(o.p_in_head.x() - z), 0.03) << yaw_deg;  // > 3 cm for >= 0.3 deg
  }
}

// Synthetic checkerboard views: board 6 x 9 inner corners of 4 cm at 0.5..0.9 m.
std::vector<Vec3> Board() {
  std::vector<Vec3> b;
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 9; ++c) b.emplace_back(c * 0.04, r * 0.04, 0);
  }
  return b;
}

TEST(CalibrateStereo, IntrinsicsAndTriangulationAreAccurate) {
  const std::uint64_t seed = verge::test::TestSeed(3);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  CameraIntrinsics left, right;
  left.fx = 812, left.fy = 809, left.cx = 323, left.cy = 236;
  left.distortion = {-0.12, 0.06, 0, 0, 0};
  right.fx = 790, right.fy = 792, right.cx = 316, right.cy = 242;
  right.distortion = {-0.08, 0.02, 0, 0, 0};
  // The rig: right camera 0.18 m to the right, yawed 0.7 deg (a misalignment).
  Pose3 right_T_left = Pose3::Identity();
  right_T_left.linear() = RotationFromRpy(0.002, DegToRad(0.7), 0.001);
  right_T_left.translation() = right_T_left.linear() * Vec3(-0.18, 0, 0);
  Rng rng(seed);
  const std::vector<Vec3> board = Board();
  std::vector<std::vector<Vec2>> lv, rv;
  for (int v = 0; v < 14; ++v) {
    const Pose3 left_T_board = PoseFromXyzRpy(
        Vec3(Uniform(rng, -0.25, 0.05), Uniform(rng, -0.15, 0.0), Uniform(rng, 0.55, 0.9)),
        Vec3(Uniform(rng, -0.5, 0.5), Uniform(rng, -0.5, 0.5), Uniform(rng, -0.2, 0.2)));
    std::vector<Vec2> l, r;
    for (const Vec3& b : board) {
      const Vec3 pl = left_T_board * b, pr = right_T_left * pl;
      l.push_back(*left.Project(pl) + 0.05 * Vec2(StandardNormal(rng), StandardNormal(rng)));
      r.push_back(*right.Project(pr) + 0.05 * Vec2(StandardNormal(rng), StandardNormal(rng)));
    }
    lv.push_back(l);
    rv.push_back(r);
  }
  const CameraCalibrationResult cl = CalibrateCamera(lv, board, 640, 480);
  const CameraCalibrationResult cr = CalibrateCamera(rv, board, 640, 480);
  ASSERT_TRUE(cl.ok && cr.ok) << cl.message << cr.message;
  // 0.05 px noise over 14 x 54 corners: the focal length to a fraction of a per cent.
  EXPECT_NEAR(cl.intrinsics.fx, left.fx, 0.005 * left.fx);
  EXPECT_NEAR(cr.intrinsics.fy, right.fy, 0.005 * right.fy);
  EXPECT_NEAR(cl.intrinsics.cx, left.cx, 2.0);
  EXPECT_LT(cl.rms_px, 0.1);
  const StereoCalibrationResult st = CalibrateStereo(lv, rv, board, cl.intrinsics, cr.intrinsics);
  ASSERT_TRUE(st.ok) << st.message;
  EXPECT_NEAR((st.right_T_left.translation() - right_T_left.translation()).norm(), 0, 2e-3);
  // Triangulate points at 1..4 m (left camera frame = head frame here).
  for (double z : {1.0, 2.0, 4.0}) {
    const Vec3 p(0.1, -0.05, z);
    const Vec2 pl = *left.Project(p), pr = *right.Project(right_T_left * p);
    const PointObservation o = TriangulateStereoPoint(pl, pr, st, Pose3::Identity(), 0.1);
    // Calibration error (~0.02 % in the baseline, ~0.002 deg in the rotation) dominates:
    // within 0.3 % of the range (12 mm at 4 m, against 0.3 m for formula (1) here).
    EXPECT_LT((o.p_in_head - p).norm(), 0.003 * z) << "z " << z;
    const PointObservation f =
        ParallelStereoPoint(pl, pr, cl.intrinsics, cr.intrinsics, 0.18, Pose3::Identity(), 0.1);
    EXPECT_GT((f.p_in_head - p).norm(), 5 * (o.p_in_head - p).norm()) << "z " << z;
  }
}

TEST(PhotogrammetryBearing, CarriesTheCalibratedBearings) {
  HeadCalibration c;
  const HeadKinematics k(c.geometry);
  const JointVector enc(0.1, 0.0, 0, 0);
  const Vec3 p(2.0, 0.3, 0.1);
  const auto [pl, pr] = Project(c.geometry, c.left, c.right, enc, p);
  const BearingObservation b =
      PhotogrammetryBearing(c, enc, HeadSpec::EuroHead().resolution_rad, pl, pr, 0.1);
  EXPECT_THAT(b.xn, verge::test::IsNearVector(k.Residual(enc, p), 1e-12));
  EXPECT_GT(b.covariance(0, 0), std::pow(0.1 / 800, 2));
}

}  // namespace
}  // namespace verge::measurement
