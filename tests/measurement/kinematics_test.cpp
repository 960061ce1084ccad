#include "verge/measurement/kinematics.hpp"

#include "support/test_support.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"

namespace verge::measurement {
namespace {

HeadGeometry Misaligned() {
  HeadGeometry g;
  g.camera_forward_m = 0.03;
  g.left_mount_ypr = Vec3(DegToRad(0.8), DegToRad(-0.5), DegToRad(1.2));
  g.right_mount_ypr = Vec3(DegToRad(-1.1), DegToRad(0.4), DegToRad(-0.7));
  g.left_mount_offset_m = Vec3(0.002, -0.001, 0.0015);
  return g;
}

TEST(Kinematics, ParallelAxesLookForwardAtZero) {
  const HeadKinematics k{HeadGeometry{}};
  const Pose3 l = k.HeadTCamera(JointVector::Zero(), Side::kLeft);
  const Pose3 r = k.HeadTCamera(JointVector::Zero(), Side::kRight);
  EXPECT_THAT(Vec3(l.linear().col(2)), test::IsNearVector(Vec3::UnitX(), 1e-15));
  EXPECT_THAT(Vec3(l.linear().col(0)), test::IsNearVector(Vec3(-Vec3::UnitY()), 1e-15));
  EXPECT_NEAR(l.translation().y() - r.translation().y(), 0.18, 1e-15);
  EXPECT_FALSE(k.Fixate(JointVector::Zero()).valid);  // parallel axes never meet
}

TEST(Kinematics, MountYprRoundTripsThroughTheRotation) {
  // Mount angles of a few degrees (the mechanical tolerance) and one of 40 deg: the
  // decomposition must return the same three angles to rounding.
  for (const Vec3& ypr :
       std::vector<Vec3>{Vec3(DegToRad(0.8), DegToRad(-0.5), DegToRad(1.2)),
                         Vec3(DegToRad(-3), DegToRad(2.5), DegToRad(-4)),
                         Vec3(DegToRad(40), DegToRad(-20), DegToRad(10)), Vec3(Vec3::Zero())}) {
    EXPECT_THAT(MountYprFromRotation(MountRotation<double>(ypr)), test::IsNearVector(ypr, 1e-12));
  }
}

TEST(Kinematics, SymmetricVergenceMeetsOnTheMidline) {
  const HeadGeometry g;
  const HeadKinematics k{g};
  const double range = 2.0;
  const double v = std::atan2(0.5 * g.baseline_m, range);
  const FixationPoint f = k.Fixate(JointVector(0, 0, v, v));
  ASSERT_TRUE(f.valid);
  EXPECT_THAT(f.p_in_head,
              test::IsNearVector(Vec3(range, 0, g.tilt_axis_height_m + g.camera_up_m), 1e-12));
  EXPECT_NEAR(f.miss_distance_m, 0.0, 1e-12);
}

TEST(Kinematics, FixateJacobianMatchesFiniteDifferences) {
  const HeadKinematics k{Misaligned()};
  const JointVector q(0.2, -0.15, 0.05, 0.07);
  const FixationPoint f = k.Fixate(q);
  ASSERT_TRUE(f.valid);
  const double h = 1e-7;
  for (int j = 0; j < 4; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    const Vec3 fd = (k.Fixate(qp).p_in_head - k.Fixate(qm).p_in_head) / (2 * h);
    // Central differences on a ~2 m lever: truncation ~1e-6 relative.
    EXPECT_THAT(Vec3(f.jacobian.col(j)), test::IsNearVector(fd, 1e-5 * (1 + fd.norm())))
        << "joint " << j;
  }
}

TEST(Kinematics, ResidualJacobiansMatchFiniteDifferences) {
  const HeadKinematics k{Misaligned()};
  const JointVector q(-0.3, 0.2, 0.04, 0.06);
  const Vec3 p(1.5, -0.4, -0.3);
  Eigen::Matrix4d Jq;
  Eigen::Matrix<double, 4, 3> Jp;
  k.Residual(q, p, &Jq, &Jp);
  const double h = 1e-7;
  for (int j = 0; j < 4; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    const Vec4 fd = (k.Residual(qp, p) - k.Residual(qm, p)) / (2 * h);
    EXPECT_THAT(Vec4(Jq.col(j)), test::IsNearVector(fd, 1e-6));
  }
  for (int j = 0; j < 3; ++j) {
    Vec3 pp = p, pm = p;
    pp[j] += h;
    pm[j] -= h;
    const Vec4 fd = (k.Residual(q, pp) - k.Residual(q, pm)) / (2 * h);
    EXPECT_THAT(Vec4(Jp.col(j)), test::IsNearVector(fd, 1e-6));
  }
}

// Points spread over the head's field of regard, 0.7 to 4 m away.
std::vector<Vec3> SamplePoints(std::uint64_t seed, int n) {
  Rng rng(seed);
  std::vector<Vec3> points;
  for (int i = 0; i < n; ++i) {
    const double range = Uniform(rng, 0.7, 4.0);
    const double az = Uniform(rng, -0.7, 0.7), el = Uniform(rng, -0.8, 0.6);
    points.push_back(range *
                     Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)));
  }
  return points;
}

TEST(Kinematics, InverseRoundTripsWithYawMisalignmentAndOffsets) {
  // Yaw about the vergence axis and optical-centre offsets keep the axes coplanar-capable:
  // K(K^-1(p)) = p exactly.
  HeadGeometry g;
  g.camera_forward_m = 0.03;
  g.left_mount_ypr = Vec3(DegToRad(1.5), 0, 0);
  g.right_mount_ypr = Vec3(DegToRad(-0.9), 0, 0);
  g.left_mount_offset_m = Vec3(0.002, -0.001, 0.0);
  const HeadKinematics k{g};
  const std::uint64_t seed = test::TestSeed(11);
  SCOPED_TRACE(test::SeedTrace(seed));
  for (const Vec3& p : SamplePoints(seed, 100)) {
    const auto q = k.InverseFixate(p);
    ASSERT_TRUE(q.has_value()) << p.transpose();
    EXPECT_LT(k.Residual(*q, p).norm(), 1e-10);
    const FixationPoint f = k.Fixate(*q);
    ASSERT_TRUE(f.valid);
    EXPECT_LT((f.p_in_head - p).norm(), 1e-7);
  }
}

TEST(Kinematics, InverseIsLeastSquaresWithPitchAndRollMisalignment) {
  // Pitch and roll misalignments make the axes skew: no q zeroes all four residuals.
  // The inverse must then be a least-squares optimum (gradient zero in the directions the
  // joints can move the image), with only the pitch difference left over.
  const HeadKinematics k{Misaligned()};
  const std::uint64_t seed = test::TestSeed(12);
  SCOPED_TRACE(test::SeedTrace(seed));
  for (const Vec3& p : SamplePoints(seed, 100)) {
    const auto q = k.InverseFixate(p);
    ASSERT_TRUE(q.has_value()) << p.transpose();
    Eigen::Matrix4d J;
    const Vec4 r = k.Residual(*q, p, &J, nullptr);
    const Vec4 step = PseudoInverse(J) * r;
    EXPECT_LT(step.norm(), 1e-9);
    // 0.9 deg of pitch difference ~ 0.0157 normalised units split over both cameras.
    EXPECT_LT(r.norm(), 0.02);
  }
}

TEST(Kinematics, InverseRefusesPointsBehindOrTooClose) {
  const HeadKinematics k{HeadGeometry{}};
  EXPECT_FALSE(k.InverseFixate(Vec3(0.1, 0, 0.1)).has_value());
  EXPECT_FALSE(k.InverseFixate(Vec3(0, 0, 2)).has_value());
}

TEST(Kinematics, EncoderZeroOffsets) {
  HeadGeometry g;
  g.joint_zero = JointVector(0.01, -0.02, 0.003, 0.004);
  const HeadKinematics k{g};
  const JointVector q(0.1, 0.2, 0.3, 0.4);
  EXPECT_THAT(k.TrueFromEncoder(k.EncoderFromTrue(q)), test::IsNearVector(q, 1e-15));
}

}  // namespace
}  // namespace verge::measurement

namespace verge::measurement {
namespace {
TEST(Kinematics, InverseIsExactForAlignedCameras) {
  HeadGeometry g;
  g.camera_forward_m = 0.03;
  const HeadKinematics k{g};
  const Vec3 p(2.5, -0.7, 0.4);
  const auto q = k.InverseFixate(p);
  ASSERT_TRUE(q);
  EXPECT_LT(k.Residual(*q, p).norm(), 1e-12);
  EXPECT_LT((k.Fixate(*q).p_in_head - p).norm(), 1e-9);
}
}  // namespace
}  // namespace verge::measurement
