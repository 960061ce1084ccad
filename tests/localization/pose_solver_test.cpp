// The pose solver: exact recovery without noise, Jacobians against finite differences,
// honest covariance (NEES over Monte Carlo), rank deficiency reported, not crashed on.
#include "verge/localization/pose_solver.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "support/test_support.hpp"
#include "synthetic_room.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/localization/selection.hpp"
#include "verge/simulation/geometric_measurer.hpp"

namespace verge::localization {
using namespace verge::simulation;
namespace {

using test::MakeRoom;
using test::NominalHead;
using test::RobotPose;

// Measures the `count` most informative junctions from the true pose with the geometric
// measurer (noise exactly as its covariance claims).
// `head`: the calibration the software believes; `true_head`, if given, the head as it is.
std::vector<PoseMeasurement> Measure(const Pose3& truth, int count, std::uint64_t seed,
                                     const std::string& method = "verging",
                                     const measurement::HeadCalibration* head = nullptr,
                                     const measurement::HeadCalibration* true_head = nullptr) {
  auto map = MakeRoom();
  const auto cal = head ? *head : NominalHead();
  const auto spec = measurement::HeadSpec::EuroHead();
  GeometricMeasurerOptions mo;
  mo.seed = seed;
  mo.method = ParseMethod(method);
  GeometricMeasurer measurer(map, true_head ? *true_head : cal, cal, spec, mo);
  measurer.SetRobotPose(truth);
  const auto cands = PredictCandidates(*map, cal, spec, truth, SelectionOptions{});
  std::vector<PoseMeasurement> out;
  for (int i : SelectDOptimal(cands, Mat6::Zero(), count)) {
    const auto m =
        measurer.Measure(cands[i].junction_id, cands[i].p_in_world, truth * cal.robot_T_head, 0.0);
    if (m.status == MeasureStatus::kOk)
      out.push_back(PoseMeasurement::Bearing(cands[i].p_in_world, m.bearing));
  }
  return out;
}

TEST(PoseSolver, JacobianMatchesFiniteDifferences) {
  const Pose3 truth = RobotPose(0.2, -0.3, 30.0);
  auto ms = Measure(truth, 4, 7);
  ASSERT_GE(ms.size(), 3u);
  // A point observation too (a photogrammetry-style 3D measurement).
  measurement::PointObservation po;
  po.p_in_head = Vec3(1.0, 0.2, 0.1);
  po.covariance = Vec3(1e-4, 2e-5, 3e-5).asDiagonal();
  ms.push_back(PoseMeasurement::Point(Vec3(1.5, 0.1, 0.9), po));
  const auto cal = NominalHead();
  const Pose3 at =
      PoseFromTangent(truth, (Vec6() << 0.01, -0.02, 0.03, 0.01, 0.02, -0.01).finished());
  for (const auto& m : ms) {
    Eigen::Matrix<double, Eigen::Dynamic, 6> J;
    WhitenedResidual(m, cal, at, &J);
    const double h = 1e-7;
    for (int k = 0; k < 6; ++k) {
      Vec6 d = Vec6::Zero();
      d[k] = h;
      const Eigen::VectorXd fd = (WhitenedResidual(m, cal, PoseFromTangent(at, d)) -
                                  WhitenedResidual(m, cal, PoseFromTangent(at, -d))) /
                                 (2 * h);
      // Relative to the column's size: central differences are good to ~1e-6 here.
      EXPECT_LT((fd - J.col(k)).norm(), 1e-5 * std::max(1.0, fd.norm()))
          << "measurement kind " << static_cast<int>(m.kind) << " column " << k;
    }
  }
}

TEST(PoseSolver, RecoversTruePoseExactlyWithoutNoise) {
  const Pose3 truth = RobotPose(-0.3, 0.4, -20.0);
  auto ms = Measure(truth, 8, 3);
  ASSERT_GE(ms.size(), 6u);
  const auto cal = NominalHead();
  // Replace the measured coordinates by the exact predictions at the truth.
  for (auto& m : ms) {
    const measurement::HeadKinematics kin(cal.geometry);
    const Vec3 p = (truth * cal.robot_T_head).inverse() * m.p_in_world;
    m.bearing.xn = kin.Residual(kin.TrueFromEncoder(m.bearing.encoders), p);
  }
  const Pose3 start =
      PoseFromTangent(truth, (Vec6() << 0.2, -0.2, 0.1, 0.1, -0.1, 0.15).finished());
  const PoseSolution s = SolvePose(ms, cal, start, nullptr, PoseSolverOptions{});
  ASSERT_EQ(s.status, SolveStatus::kOk) << s.message;
  // Noise-free data: only the solver's tolerance remains (micrometres).
  EXPECT_THAT(s.world_T_robot, verge::test::IsNearPose(truth, std::make_pair(1e-6, 1e-7)));
  EXPECT_LT(s.chi2, 1e-6);
}

// The Monte Carlo trials' draws: a robot pose inside the synthetic room, and the solver's
// start a few centimetres and degrees from the truth.
Pose3 RandomRobotPose(Rng& rng) {
  return RobotPose(Uniform(rng, -0.6, 0.6), Uniform(rng, -0.8, 0.8), Uniform(rng, -180.0, 180.0));
}
Pose3 MonteCarloStart(const Pose3& truth) {
  return PoseFromTangent(truth, (Vec6() << 0.05, 0.05, -0.05, 0.02, -0.02, 0.03).finished());
}

// NEES: with noise drawn exactly from the model the covariance claims, e^T P^-1 e is
// chi-square with 6 dof per trial, so the mean over N trials lies within the two-sided
// 95 % bounds chi2(0.025, 6N)/N .. chi2(0.975, 6N)/N (fails 5 % of seeds by design; the
// default seed is fixed). No robust loss: the test is about the Gaussian covariance.
void CheckNees(const std::string& method, std::uint64_t seed) {
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const int trials = 150;
  Rng rng(seed);
  PoseSolverOptions options;
  options.loss = RobustLoss::kNone;
  double nees_sum = 0.0;
  int n = 0;
  for (int t = 0; t < trials; ++t) {
    const Pose3 truth = RandomRobotPose(rng);
    const auto ms = Measure(truth, 10, DeriveSeed(seed, t), method);
    if (ms.size() < 6) continue;
    const Pose3 start = MonteCarloStart(truth);
    const PoseSolution s = SolvePose(ms, NominalHead(), start, nullptr, options);
    ASSERT_EQ(s.status, SolveStatus::kOk) << s.message;
    const Vec6 e = TangentBetween(truth, s.world_T_robot);
    nees_sum += e.dot(s.covariance.ldlt().solve(e));
    ++n;
  }
  ASSERT_GE(n, trials * 9 / 10);
  const double mean = nees_sum / n;
  EXPECT_GT(mean, ChiSquareQuantile(0.025, 6 * n) / n);
  EXPECT_LT(mean, ChiSquareQuantile(0.975, 6 * n) / n);
  ::testing::Test::RecordProperty("mean_nees_" + method, std::to_string(mean));
}

TEST(PoseSolver, NeesOfVergingFixesIsConsistent) {
  CheckNees("verging", verge::test::TestSeed(11));
}
TEST(PoseSolver, NeesOfPhotogrammetryFixesIsConsistent) {
  CheckNees("photogrammetry", verge::test::TestSeed(12));
}

// Photogrammetry shots at one vergence setting share the vergence joints' error (their true
// angles inside the count do not change between shots). Injected as one offset per fix:
// grouped (BearingObservation::vergence_group) the solver estimates it and the NEES is
// consistent; treated as independent noise the fix is overconfident.
double MeanNeesWithSharedVergenceError(bool grouped, std::uint64_t seed, int* fixes) {
  const int trials = 150;
  const double sigma = 4e-4;  // rad (0.023 deg) per vergence joint, common to the fix
  Rng rng(seed);
  PoseSolverOptions options;
  options.loss = RobustLoss::kNone;
  double nees_sum = 0.0;
  int n = 0;
  for (int t = 0; t < trials; ++t) {
    const Pose3 truth = RandomRobotPose(rng);
    auto ms = Measure(truth, 10, DeriveSeed(seed, t), "photogrammetry");
    if (ms.size() < 6) continue;
    const Eigen::Vector2d dv(sigma * StandardNormal(rng), sigma * StandardNormal(rng));
    for (PoseMeasurement& m : ms) {
      m.bearing.encoders[measurement::kVergeLeft] -= dv[0];
      m.bearing.encoders[measurement::kVergeRight] -= dv[1];
      m.bearing.vergence_group = grouped ? 0 : -1;
      m.bearing.vergence_group_sigma_rad = Eigen::Vector2d::Constant(sigma);
    }
    const Pose3 start = MonteCarloStart(truth);
    const PoseSolution s = SolvePose(ms, NominalHead(), start, nullptr, options);
    EXPECT_EQ(s.status, SolveStatus::kOk) << s.message;
    if (s.status != SolveStatus::kOk) continue;
    const Vec6 e = TangentBetween(truth, s.world_T_robot);
    nees_sum += e.dot(s.covariance.ldlt().solve(e));
    ++n;
  }
  *fixes = n;
  return n > 0 ? nees_sum / n : 0.0;
}

TEST(PoseSolver, SharedVergenceOffsetKeepsPhotogrammetryNeesConsistent) {
  const std::uint64_t seed = verge::test::TestSeed(13);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  int n = 0;
  const double grouped = MeanNeesWithSharedVergenceError(true, seed, &n);
  ASSERT_GE(n, 135);
  EXPECT_GT(grouped, ChiSquareQuantile(0.025, 6 * n) / n);
  EXPECT_LT(grouped, ChiSquareQuantile(0.975, 6 * n) / n);
  // The same data with the error taken for independent noise: overconfident (this is
  // what the photogrammetry bench showed before the groups: mean NEES 10.45).
  const double independent = MeanNeesWithSharedVergenceError(false, seed, &n);
  EXPECT_GT(independent, ChiSquareQuantile(0.975, 6 * n) / n) << "grouped " << grouped;
  ::testing::Test::RecordProperty("mean_nees_grouped", std::to_string(grouped));
  ::testing::Test::RecordProperty("mean_nees_independent", std::to_string(independent));
}

// A calibration that is not the truth: every trial's head differs from the believed one by
// an error drawn from the calibration's error covariance (zeros, mounts, intrinsics, with
// a correlation, of the size the mount calibration leaves, scaled up so that it dominates).
// Carried as the solver's shared nuisance, the NEES is consistent; without the covariance
// (the calibration taken as exact) the fix is overconfident.
double MeanNeesWithCalibrationError(const std::string& method, bool carried, std::uint64_t seed,
                                    int* fixes) {
  const int trials = 120;
  const int n = measurement::kCalibrationErrorSize;
  Eigen::VectorXd sigma(measurement::kCalibrationErrorPerCamera);
  //       zero  pitch roll  offset x,y,z       cx   cy   focal k1    k2    p1    p2
  sigma << 4e-4, 5e-4, 5e-4, 3e-4, 3e-4, 3e-4, 0.5, 0.5, 1e-3, 2e-3, 2e-3, 2e-4, 2e-4;
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(n, n);
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < measurement::kCalibrationErrorPerCamera; ++i)
      L(c * measurement::kCalibrationErrorPerCamera + i,
        c * measurement::kCalibrationErrorPerCamera + i) = sigma[i];
  const int right_zero = measurement::kCalibrationErrorPerCamera;
  L(right_zero, 0) = 0.8 * sigma[0];  // the two zeros correlated (a common board error)
  L(right_zero, right_zero) = 0.6 * sigma[0];
  measurement::HeadCalibration believed = NominalHead();
  believed.error_covariance = L * L.transpose();
  measurement::HeadCalibration exact = believed;
  exact.error_covariance.resize(0, 0);
  Rng rng(seed);
  PoseSolverOptions options;
  options.loss = RobustLoss::kNone;
  double nees_sum = 0.0;
  int k = 0;
  for (int t = 0; t < trials; ++t) {
    const Pose3 truth = RandomRobotPose(rng);
    Eigen::VectorXd z(n);
    for (int i = 0; i < n; ++i) z[i] = StandardNormal(rng);
    const measurement::HeadCalibration true_head =
        measurement::PerturbedCalibration(believed, L * z);
    const auto ms = Measure(truth, 12, DeriveSeed(seed, t), method, &believed, &true_head);
    if (ms.size() < 8) continue;
    const Pose3 start = MonteCarloStart(truth);
    const PoseSolution s = SolvePose(ms, carried ? believed : exact, start, nullptr, options);
    EXPECT_EQ(s.status, SolveStatus::kOk) << s.message;
    if (s.status != SolveStatus::kOk) continue;
    const Vec6 e = TangentBetween(truth, s.world_T_robot);
    nees_sum += e.dot(s.covariance.ldlt().solve(e));
    ++k;
  }
  *fixes = k;
  return k > 0 ? nees_sum / k : 0.0;
}

void CheckCalibrationErrorIsCarried(const std::string& method, std::uint64_t seed) {
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  int n = 0;
  const double carried = MeanNeesWithCalibrationError(method, true, seed, &n);
  ASSERT_GE(n, 100);
  EXPECT_GT(carried, ChiSquareQuantile(0.025, 6 * n) / n);
  EXPECT_LT(carried, ChiSquareQuantile(0.975, 6 * n) / n);
  const double exact = MeanNeesWithCalibrationError(method, false, seed, &n);
  EXPECT_GT(exact, ChiSquareQuantile(0.975, 6 * n) / n) << "carried " << carried;
  ::testing::Test::RecordProperty("mean_nees_carried_" + method, std::to_string(carried));
  ::testing::Test::RecordProperty("mean_nees_exact_" + method, std::to_string(exact));
}

TEST(PoseSolver, CalibrationErrorCarriedAsANuisanceKeepsVergingNeesConsistent) {
  CheckCalibrationErrorIsCarried("verging", verge::test::TestSeed(14));
}
TEST(PoseSolver, CalibrationErrorCarriedAsANuisanceKeepsPhotogrammetryNeesConsistent) {
  CheckCalibrationErrorIsCarried("photogrammetry", verge::test::TestSeed(16));
}

// The solver's linearised calibration sensitivity matches the residual of a truly
// perturbed calibration (central differences at half a sigma are exact to second order).
// The structure as built: the synthetic room's six walls are its parts, each shifted and
// turned about its centre by Gaussian amounts (3 mm, 0.2 deg per axis), the junctions
// measured where they really are. With the model-error term (one offset per wall,
// estimated and marginalised) the NEES is consistent; with the CAD taken as exact the
// fix is overconfident. Returns the mean NEES over the fixes made (*fixes).
double MeanNeesWithPartDeviations(bool carried, std::uint64_t seed, int* fixes) {
  const int trials = 120;
  ModelTolerance tolerance;
  tolerance.part_shift_sigma_m = 0.003;
  tolerance.part_rotation_sigma_rad = DegToRad(0.2);
  // The CAD room with each junction's wall (the wall's centre as the part's centroid).
  std::vector<MapJunction> cad = MakeRoom()->junctions();
  const Vec3 lo(-1.5, -2.0, 0.0), hi(1.5, 2.0, 2.5);
  std::vector<Vec3> centre(6);
  for (int part = 0; part < 6; ++part) {
    centre[part] = 0.5 * (lo + hi);
    centre[part][part / 2] = part % 2 == 0 ? lo[part / 2] : hi[part / 2];
  }
  for (MapJunction& j : cad) {
    for (int part = 0; part < 6; ++part) {
      const double wall = part % 2 == 0 ? lo[part / 2] : hi[part / 2];
      if (std::abs(j.p_in_world[part / 2] - wall) < 1e-9) {
        j.parts = {part};
        j.part_centroids = {centre[part]};
      }
    }
    EXPECT_EQ(j.parts.size(), 1u);
  }
  const auto cad_map = std::make_shared<FreeSpaceJunctionMap>(cad);
  const auto cal = NominalHead();
  const auto spec = measurement::HeadSpec::EuroHead();
  Rng rng(seed);
  PoseSolverOptions options;
  options.loss = RobustLoss::kNone;
  double nees_sum = 0.0;
  int k = 0;
  for (int t = 0; t < trials; ++t) {
    const Pose3 truth = RandomRobotPose(rng);
    std::vector<Vec3> shift(6), rotation(6);
    for (int part = 0; part < 6; ++part)
      for (int i = 0; i < 3; ++i) {
        shift[part][i] = tolerance.part_shift_sigma_m * StandardNormal(rng);
        rotation[part][i] = tolerance.part_rotation_sigma_rad * StandardNormal(rng);
      }
    std::vector<MapJunction> built = cad;
    for (MapJunction& j : built) {
      const int part = j.parts[0];
      j.p_in_world =
          centre[part] + ExpSO3(rotation[part]) * (j.p_in_world - centre[part]) + shift[part];
    }
    GeometricMeasurerOptions mo;
    mo.seed = DeriveSeed(seed, t);
    GeometricMeasurer measurer(std::make_shared<FreeSpaceJunctionMap>(built), cal, cal, spec, mo);
    measurer.SetRobotPose(truth);
    const auto cands = PredictCandidates(*cad_map, cal, spec, truth, SelectionOptions{});
    std::vector<PoseMeasurement> ms;
    for (int i : SelectDOptimal(cands, Mat6::Zero(), 12)) {
      const auto m = measurer.Measure(cands[i].junction_id, cands[i].p_in_world,
                                      truth * cal.robot_T_head, 0.0);
      if (m.status != MeasureStatus::kOk || m.bearing.junction_id != cands[i].junction_id) continue;
      PoseMeasurement pm = PoseMeasurement::Bearing(cands[i].p_in_world, m.bearing);
      if (carried)
        pm.model_error = ModelErrorTerms(*cad_map->Find(cands[i].junction_id), tolerance);
      ms.push_back(pm);
    }
    if (ms.size() < 8) continue;
    const PoseSolution s = SolvePose(ms, cal, MonteCarloStart(truth), nullptr, options);
    EXPECT_EQ(s.status, SolveStatus::kOk) << s.message;
    if (s.status != SolveStatus::kOk) continue;
    if (carried) {
      // A posterior per wall measured, none looser than its prior.
      EXPECT_GE(s.part_offsets.size(), 1u);
      for (const PoseSolution::PartOffset& po : s.part_offsets)
        EXPECT_LE(po.covariance.trace(), 6.0 + 1e-9);
    }
    const Vec6 e = TangentBetween(truth, s.world_T_robot);
    nees_sum += e.dot(s.covariance.ldlt().solve(e));
    ++k;
  }
  *fixes = k;
  return k > 0 ? nees_sum / k : 0.0;
}

TEST(PoseSolver, PartDeviationsCarriedAsNuisancesKeepTheNeesConsistent) {
  const std::uint64_t seed = verge::test::TestSeed(16);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  int n = 0;
  const double carried = MeanNeesWithPartDeviations(true, seed, &n);
  ASSERT_GE(n, 100);
  EXPECT_GT(carried, ChiSquareQuantile(0.025, 6 * n) / n);
  EXPECT_LT(carried, ChiSquareQuantile(0.975, 6 * n) / n);
  const double exact = MeanNeesWithPartDeviations(false, seed, &n);
  EXPECT_GT(exact, ChiSquareQuantile(0.975, 6 * n) / n) << "carried " << carried;
  ::testing::Test::RecordProperty("mean_nees_carried", std::to_string(carried));
  ::testing::Test::RecordProperty("mean_nees_exact", std::to_string(exact));
}

// The model-error sensitivity is the residual's derivative along d_p_d_u: moving the CAD
// position by d_p_d_u * u changes the whitened residual by B u (to first order).
TEST(PoseSolver, ModelErrorSensitivityMatchesAMovedJunction) {
  const Pose3 truth = RobotPose(0.2, -0.3, 40.0);
  const auto ms = Measure(truth, 3, 5);
  ASSERT_FALSE(ms.empty());
  MapJunction j;
  j.p_in_world = ms[0].p_in_world;
  j.parts = {4};
  j.part_centroids = {ms[0].p_in_world + Vec3(0.5, -0.3, 0.2)};
  ModelTolerance tolerance;
  tolerance.part_shift_sigma_m = 0.003;
  tolerance.part_rotation_sigma_rad = DegToRad(0.2);
  PoseMeasurement m = ms[0];
  m.model_error = ModelErrorTerms(j, tolerance);
  ASSERT_EQ(m.model_error.size(), 1u);
  const Eigen::MatrixXd B = ModelErrorSensitivity(m, NominalHead(), truth);
  ASSERT_EQ(B.cols(), 6);
  const Eigen::VectorXd r0 = WhitenedResidual(m, NominalHead(), truth);
  for (int i = 0; i < 6; ++i) {
    const double h = 0.1;
    PoseMeasurement moved = m;
    moved.p_in_world += h * m.model_error[0].d_p_d_u.col(i);
    const Eigen::VectorXd dr = (WhitenedResidual(moved, NominalHead(), truth) - r0) / h;
    EXPECT_LT((dr - B.col(i)).norm(), 1e-3 * (1.0 + B.col(i).norm())) << "column " << i;
  }
}

TEST(PoseSolver, CalibrationSensitivityMatchesAPerturbedCalibration) {
  const Pose3 truth = RobotPose(0.2, -0.3, 30.0);
  measurement::HeadCalibration believed = NominalHead();
  believed.left.distortion = {-0.1, 0.05, 0, 0, 0};
  const int n = measurement::kCalibrationErrorSize;
  believed.error_covariance = Eigen::MatrixXd::Identity(n, n) * 1e-8;
  believed.error_covariance(6, 6) = believed.error_covariance(7, 7) = 0.25;  // left cx, cy: px
  const auto ms = Measure(truth, 4, 9, "photogrammetry", &believed);
  ASSERT_GE(ms.size(), 3u);
  for (const PoseMeasurement& m : ms) {
    const Eigen::MatrixXd A = CalibrationSensitivity(m, believed, truth);
    ASSERT_EQ(A.rows(), 4);
    ASSERT_EQ(A.cols(), n);  // full rank: every direction kept
    // Move the left principal point by 0.2 px: the residual of the moved calibration (the
    // same pixels read through it) against the linear prediction.
    Eigen::VectorXd delta = Eigen::VectorXd::Zero(n);
    delta[6] = 0.2;
    measurement::HeadCalibration moved = measurement::PerturbedCalibration(believed, delta);
    PoseMeasurement mm = m;
    const Vec2 pixel = believed.left.PixelFromNormalized(m.bearing.xn.head<2>());
    mm.bearing.xn.head<2>() = moved.left.NormalizedFromPixel(pixel);
    const Eigen::VectorXd r0 = WhitenedResidual(m, believed, truth);
    const Eigen::VectorXd r1 = WhitenedResidual(mm, moved, truth);
    // delta = S z with S the eigen-factor of the covariance (the solver's), so z = S^-1 delta.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(believed.error_covariance);
    const Eigen::MatrixXd S = eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().asDiagonal();
    const Eigen::VectorXd zz = S.colPivHouseholderQr().solve(delta);
    const Eigen::VectorXd predicted = r0 + A * zz;
    EXPECT_LT((predicted - r1).norm(), 1e-3 * std::max(1.0, (r1 - r0).norm()))
        << "r1 - r0 " << (r1 - r0).transpose() << " A z " << (A * zz).transpose();
    EXPECT_GT((r1 - r0).norm(), 0.1);  // the move matters (0.2 px against 0.3 px noise)
  }
}

TEST(PoseSolver, OneJunctionIsRankDeficientNotACrash) {
  const Pose3 truth = RobotPose(0.0, 0.0, 0.0);
  auto ms = Measure(truth, 1, 5);
  ASSERT_EQ(ms.size(), 1u);
  const PoseSolution s = SolvePose(ms, NominalHead(), truth, nullptr, PoseSolverOptions{});
  EXPECT_EQ(s.status, SolveStatus::kDegraded) << s.message;
  EXPECT_FALSE(s.covariance_full_rank);
  EXPECT_LE(s.information_rank, 4);  // four numbers cannot fix six
  EXPECT_TRUE(AllFinite(s.covariance));
}

// Points on one line fix everything but the rotation about that line: DEGRADED, rank 5,
// kUnobservableVariance along the direction the points cannot see, and on the rest the
// pseudo-inverse of the information (nothing inflated there).
TEST(PoseSolver, CollinearJunctionsLeaveOnlyTheRotationAboutTheirLineUnknown) {
  const Pose3 truth = RobotPose(0.1, -0.2, 15.0);
  const auto cal = NominalHead();
  const Vec3 p0(1.5, 0.3, 0.8);
  const Vec3 u = Vec3(1.0, 2.0, 0.5).normalized();
  std::vector<PoseMeasurement> ms;
  for (double s : {-0.6, -0.2, 0.3, 0.9}) {
    measurement::PointObservation po;
    const Vec3 p_in_world = p0 + s * u;
    po.p_in_head = cal.robot_T_head.inverse() * (truth.inverse() * p_in_world);
    po.covariance = Vec3(1e-6, 2e-6, 4e-6).asDiagonal();
    ms.push_back(PoseMeasurement::Point(p_in_world, po));
  }
  const PoseSolution s = SolvePose(ms, cal, truth, nullptr, PoseSolverOptions{});
  ASSERT_EQ(s.status, SolveStatus::kDegraded) << s.message;
  EXPECT_FALSE(s.covariance_full_rank);
  EXPECT_EQ(s.information_rank, 5);
  ASSERT_TRUE(AllFinite(s.covariance));
  // The unknown direction: the rotation about the line. The tangent (dt, dtheta) maps
  // p_in_robot = R^T (p - t) to R^T Exp(-dtheta) (p - t - dt); that is first-order
  // unchanged on the line for dtheta = u, dt = (p0 - t) x u.
  const Vec3 t = s.world_T_robot.translation();
  Vec6 n;
  n << (p0 - t).cross(u), u;
  n.normalize();
  EXPECT_NEAR(n.dot(s.covariance * n), kUnobservableVariance, 1e-6 * kUnobservableVariance);
  // Elsewhere: the pseudo-inverse of J^T J at the solution (the information the
  // measurements give). Tolerance: the analytic n and the solver's null vector agree to
  // ~1e-8, which leaks kUnobservableVariance * 1e-16 ~ 1e-10 onto this projection (1e-5 of
  // it; a second inflated direction or a missing pseudo-inverse would be off by 100%).
  Mat6 information = Mat6::Zero();
  for (const auto& m : ms) {
    Eigen::Matrix<double, Eigen::Dynamic, 6> J;
    WhitenedResidual(m, cal, s.world_T_robot, &J);
    information += J.transpose() * J;
  }
  const Mat6 observable = Mat6::Identity() - n * n.transpose();
  const Mat6 on_observable = observable * s.covariance * observable;
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(information);
  Mat6 pinv = Mat6::Zero();
  for (int i = 1; i < 6; ++i)  // eigenvalue 0 (the null direction) first
    pinv +=
        eig.eigenvectors().col(i) * eig.eigenvectors().col(i).transpose() / eig.eigenvalues()[i];
  EXPECT_LT((on_observable - pinv).norm(), 1e-4 * pinv.norm())
      << "covariance on the observable subspace\n"
      << on_observable << "\npseudo-inverse\n"
      << pinv;
  // Finite and small there: a few mm and mrad from 1-2 mm points half a metre apart.
  EXPECT_LT(std::sqrt(Eigen::SelfAdjointEigenSolver<Mat6>(on_observable).eigenvalues().maxCoeff()),
            0.05);
  // The points do not see a move along n (to first order: a 1e-4 step moves a whitened
  // residual by ~1e-5, against ~0.1 along an observable direction).
  const Pose3 moved = PoseFromTangent(s.world_T_robot, 1e-4 * n);
  for (const auto& m : ms)
    EXPECT_LT((WhitenedResidual(m, cal, moved) - WhitenedResidual(m, cal, s.world_T_robot)).norm(),
              1e-3);
}

TEST(PoseSolver, EmptyProblemIsNoSolution) {
  const PoseSolution s =
      SolvePose({}, NominalHead(), Pose3::Identity(), nullptr, PoseSolverOptions{});
  EXPECT_EQ(s.status, SolveStatus::kNoSolution);
}

TEST(PoseSolver, PriorAloneReturnsThePrior) {
  PosePrior prior;
  prior.world_T_robot = RobotPose(0.1, 0.2, 10);
  prior.covariance = Mat6::Identity() * 1e-4;
  const PoseSolution s =
      SolvePose({}, NominalHead(), Pose3::Identity(), &prior, PoseSolverOptions{});
  ASSERT_NE(s.status, SolveStatus::kNoSolution) << s.message;
  EXPECT_THAT(s.world_T_robot,
              verge::test::IsNearPose(prior.world_T_robot, std::make_pair(1e-8, 1e-8)));
  EXPECT_NEAR(s.covariance(0, 0), 1e-4, 1e-8);
}

TEST(PoseSolver, InvalidCovarianceIsSkipped) {
  const Pose3 truth = RobotPose(0.0, 0.0, 45.0);
  auto ms = Measure(truth, 8, 9);
  ASSERT_GE(ms.size(), 6u);
  ms[0].bearing.covariance = -Eigen::Matrix4d::Identity();
  const PoseSolution s = SolvePose(ms, NominalHead(), truth, nullptr, PoseSolverOptions{});
  EXPECT_NE(s.status, SolveStatus::kNoSolution);
  EXPECT_NE(s.message.find("skipped"), std::string::npos) << s.message;
}

TEST(PoseSolver, OptionsValidate) {
  PoseSolverOptions o;
  o.loss_scale = -1;
  EXPECT_THROW(o.Validate(), verge::Error);
  EXPECT_THROW(ParseRobustLoss("tukey"), verge::Error);
  EXPECT_EQ(ParseRobustLoss("cauchy"), RobustLoss::kCauchy);
}

TEST(PoseSolver, CovarianceXyzRpyMatchesTangentForSmallAnglesAtIdentity) {
  Mat6 c = Mat6::Identity() * 1e-6;
  c(3, 4) = c(4, 3) = 2e-7;
  const Mat6 r = CovarianceXyzRpy(Pose3::Identity(), c);
  // At identity rpy and the world rotation vector agree to first order.
  EXPECT_LT((r - c).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace verge::localization
