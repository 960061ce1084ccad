// End-to-end on rendered images: the bundled mockup scene, the simulated Euro-Head, the
// paper's verging loop with the CAD junction tracker, and the Localizer.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/coarse.hpp"
#include "verge/localization/head_measurers.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/localization/selection.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/simulation/scene.hpp"
#include "verge/simulation/simulated_head.hpp"

namespace verge {
namespace {

using localization::LocalizationStatus;

struct Rig {
  simulation::Scene scene;
  std::shared_ptr<const cad::Model> model;
  std::shared_ptr<localization::ModelJunctionMap> map;
  std::unique_ptr<simulation::SimulatedHead> head;
};

// The bundled scene `name` (datasets/<name>/scene.json) at its own robot pose.
Rig MakeRig(const std::string& name = "mockup") {
  Rig rig;
  rig.scene = simulation::LoadScene(test::DatasetPath(name + "/scene.json"));
  cad::ImportOptions import;
  import.unit = rig.scene.unit;
  rig.model = std::make_shared<const cad::Model>(cad::Model::Load(rig.scene.model_path, import));
  rig.map = std::make_shared<localization::ModelJunctionMap>(rig.model);
  rig.head = std::make_unique<simulation::SimulatedHead>(rig.model, rig.scene);
  rig.head->SetRobotPose(rig.scene.world_T_robot);
  return rig;
}

// The head's true pose in the world, and the candidates the CAD predicts from the truth.
Pose3 TrueWorldTHead(const Rig& rig) {
  return rig.scene.world_T_robot * rig.scene.truth.robot_T_head;
}
std::vector<localization::Candidate> TrueCandidates(const Rig& rig) {
  return localization::PredictCandidates(*rig.map, rig.scene.truth, rig.scene.spec,
                                         rig.scene.world_T_robot, {}, {});
}

// The whole chain on rendered images (CAD prediction, SUSAN, Hough, tracker, loop, solver)
// at the scene's true pose.
TEST(VergingLocalization, RecoversThePoseFromRenderedImages) {
  Rig rig = MakeRig();
  // The software knows the head as a section II.B calibration leaves it (the truth), and
  // starts from a guess 6 cm and 1.5 deg off, with an uncertainty to match (the bundled
  // walk's 7 cm / 2 deg): the fine stage alone (the coarse stage, which a 0.3 m / 10 deg
  // covariance would start, is ConvergesFromAPoorGuessOnRenderedImages below).
  auto measurer =
      std::make_shared<localization::VergingMeasurer>(rig.model, *rig.head, rig.scene.truth);
  localization::LocalizerOptions options;
  localization::Localizer localizer(rig.map, measurer, rig.scene.truth, rig.scene.spec, options);
  const Pose3 truth = rig.scene.world_T_robot;
  const Pose3 guess = PoseFromXyzRpy({0.05, -0.04, 0.01}, {0, 0, DegToRad(1.5)}) * truth;
  const localization::LocalizationSummary s =
      localizer.Localize(guess, localization::DiagonalCovariance(0.07, DegToRad(2.0)));
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  RecordProperty("translation_error_mm", std::to_string(e.translation_m * 1e3));
  RecordProperty("rotation_error_deg", std::to_string(RadToDeg(e.rotation_rad)));
  std::printf("%s\nerror %.2f mm, %.4f deg\n", s.BriefReport().c_str(), e.translation_m * 1e3,
              RadToDeg(e.rotation_rad));
  for (const auto& r : s.junctions) {
    std::printf("  junction %d: %s d2=%.1f dist=%.2f %s\n", r.junction_id, r.StatusName().c_str(),
                r.mahalanobis2, r.distance_m, r.message.c_str());
  }
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  // docs/method.md: ~1.5-14 mm depth sigma per junction at 1-3 m, under 0.5 mm lateral; a dozen
  // junctions on different walls give a few mm. 1 cm and 0.2 deg leave room for the
  // tracker's sub-pixel bias on rendered images.
  EXPECT_LT(e.translation_m, 0.010);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.2);
  EXPECT_GE(static_cast<int>(s.junctions_used.size()), options.min_junctions);
  // The covariance is honest: the error within its 99.9 % ellipsoid (6 dof: 22.46).
  const Vec6 e6 = localization::TangentBetween(truth, s.world_T_robot);
  EXPECT_LT(e6.dot(s.covariance.ldlt().solve(e6)), 22.46);
}

// A poor guess on rendered images: stop 0 of the bundled walk from 0.30 m and 10 deg off,
// with a 0.3 m / 10 deg uncertainty to match (walk_poor_guess.json): the
// predicted pixels are ~100 px off, beyond every search window, so only the coarse stage
// (docs/localization.md) can find the pose. Same tolerances as the test above.
TEST(VergingLocalization, ConvergesFromAPoorGuessOnRenderedImages) {
  Rig rig = MakeRig();
  const localization::Sequence walk =
      localization::LoadSequence(test::DatasetPath("mockup/walk_poor_guess.json"));
  ASSERT_FALSE(walk.stops.empty());
  const Pose3 truth = walk.stops.front().world_T_robot;
  rig.head->SetRobotPose(truth);
  const Pose3 guess = localization::PoseFromTangent(truth, walk.initial_guess_error);
  ASSERT_GT(PoseDifference(guess, truth).translation_m, 0.29);
  Mat6 guess_covariance = Mat6::Zero();
  guess_covariance.diagonal() << Vec3::Constant(std::pow(walk.initial_sigma_translation_m, 2)),
      Vec3::Constant(std::pow(walk.initial_sigma_rotation_rad, 2));
  auto measurer =
      std::make_shared<localization::VergingMeasurer>(rig.model, *rig.head, rig.scene.truth);
  localization::Localizer localizer(rig.map, measurer, rig.scene.truth, rig.scene.spec, {});
  const localization::LocalizationSummary s = localizer.Localize(guess, guess_covariance);
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  std::printf("%s\nerror %.2f mm, %.4f deg\n", s.BriefReport().c_str(), e.translation_m * 1e3,
              RadToDeg(e.rotation_rad));
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  EXPECT_LT(e.translation_m, 0.010);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.2);
  const Vec6 e6 = localization::TangentBetween(truth, s.world_T_robot);
  EXPECT_LT(e6.dot(s.covariance.ldlt().solve(e6)), 22.46);
}

// The baseline through the same detector and solver.
TEST(VergingLocalization, PhotogrammetryBaselineRunsThroughTheSameSolver) {
  Rig rig = MakeRig();
  // Wired by the one-call factory a navigation stack uses (head_measurers.hpp).
  const std::unique_ptr<localization::Localizer> made = localization::MakeLocalizer(
      rig.model, *rig.head, rig.scene.truth, {}, localization::Method::kPhotogrammetry);
  localization::Localizer& localizer = *made;
  const Pose3 truth = rig.scene.world_T_robot;
  const Pose3 guess = PoseFromXyzRpy({0.04, 0.04, 0.0}, {0, 0, DegToRad(-1.5)}) * truth;
  const localization::LocalizationSummary s =
      localizer.Localize(guess, localization::DiagonalCovariance(0.07, DegToRad(2.0)));
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  std::printf("%s\nerror %.2f mm, %.4f deg\n", s.BriefReport().c_str(), e.translation_m * 1e3,
              RadToDeg(e.rotation_rad));
  ASSERT_TRUE(s.usable()) << s.BriefReport();
  // The covariance is honest: the error within its 99.9 % ellipsoid (6 dof: 22.46).
  const Vec6 e6 = localization::TangentBetween(truth, s.world_T_robot);
  EXPECT_LT(e6.dot(s.covariance.ldlt().solve(e6)), 22.46);
  // With the true calibration photogrammetry is sub-millimetre per fix: its largest error in
  // 160 synthetic fixes of the bundled walk is 1.3 mm, its rotation p95 0.017 deg
  // (docs/benchmarks.md); 2 mm and 0.05 deg hold that with room for rendered images.
  EXPECT_LT(e.translation_m, 0.002);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.05);
}

}  // namespace
}  // namespace verge

namespace verge {
namespace {

// The measurers drive the simulated head through HeadDriver on rendered images of both
// bundled scenes: every attempt ends in a status (never an exception), and every junction the
// loop reports CONVERGED agrees with the CAD model at the true pose within its own point
// covariance (3 dof, 99.9 %: 16.27). The measured point is K(q) refined by the last
// detection's residual: with the cameras' mount pitch the optical axes are skew by ~0.9 deg,
// which the symmetric loop cannot null, and the raw K(q) is centimetres off.
class RenderedFixations : public ::testing::TestWithParam<const char*> {};

TEST_P(RenderedFixations, EveryConvergedFixationIsWithinItsCovariance) {
  Rig rig = MakeRig(GetParam());
  localization::VergingMeasurer measurer(rig.model, *rig.head, rig.scene.truth);
  const Pose3 world_T_head = rig.scene.world_T_robot * rig.scene.truth.robot_T_head;
  int converged = 0, tried = 0;
  localization::SelectionOptions so;
  so.min_isolation_px = 12.0;  // visible neighbours only (selection.cpp)
  const auto candidates = localization::PredictCandidates(*rig.map, rig.scene.truth, rig.scene.spec,
                                                          rig.scene.world_T_robot, so, {});
  for (const auto& c : candidates) {
    const cad::Junction& j = rig.model->junctions()[c.junction_id];
    const Vec3 p_in_head = world_T_head.inverse() * j.position;
    if (++tried > 12) break;
    const auto m = measurer.Measure(j.id, j.position, world_T_head);
    if (m.status != localization::MeasureStatus::kOk) continue;
    ++converged;
    const Vec3 err = m.point.p_in_head - p_in_head;
    const double d2 = err.dot(m.point.covariance.ldlt().solve(err));
    std::printf("junction %d at %.2f m: %.2f mm off, sigma %.2f mm, d2 %.2f\n", j.id,
                p_in_head.norm(), err.norm() * 1e3, std::sqrt(m.point.covariance.trace()) * 1e3,
                d2);
    EXPECT_LT(d2, 16.27) << "junction " << j.id << ": " << m.message;
  }
  std::printf("%d of %d junctions converged\n", converged, tried);
  // Fewer than 4 of the 12 tried would starve the localiser, which needs min_junctions.
  EXPECT_GE(converged, 4);
}

INSTANTIATE_TEST_SUITE_P(Bundled, RenderedFixations, ::testing::Values("mockup", "tank"));

// Look (JunctionMeasurer::Look) on rendered images: after one Measure, the junctions the view
// holds are found in its last frame at no head time, and those seen there are the ones a
// visit finds. Without a kept frame a look grabs one.
class HeadMeasurerLook : public ::testing::TestWithParam<const char*> {};

TEST_P(HeadMeasurerLook, TheLastFrameShowsWhatAVisitWouldFind) {
  Rig rig = MakeRig(GetParam());
  localization::VergingMeasurer measurer(rig.model, *rig.head, rig.scene.truth);
  const Pose3 world_T_head = TrueWorldTHead(rig);
  const auto candidates = TrueCandidates(rig);
  ASSERT_GT(candidates.size(), 10u);
  // A look before any Measure has no frame: it grabs one (one frame of head time) if the
  // junction is in view; here the head still points where it started.
  int first = -1;
  for (size_t i = 0; i < candidates.size() && first < 0; ++i) {
    const double t0 = rig.head->HeadTime();
    const localization::JunctionLook look =
        measurer.Look(candidates[i].junction_id, candidates[i].p_in_world, world_T_head, 24.0);
    if (look.status == localization::LookStatus::kOutOfView) {
      EXPECT_EQ(rig.head->HeadTime(), t0);
      continue;
    }
    EXPECT_NEAR(look.head_time_s, rig.scene.spec.frame_time_s, 1e-9);
    EXPECT_NEAR(rig.head->HeadTime() - t0, look.head_time_s, 1e-12);
    first = static_cast<int>(i);
  }
  EXPECT_GE(first, 0) << "the starting view holds no candidate";
  // Verge on candidates until one converges with three or more others in its view (its
  // last frame); looks cost no head time and never move the head.
  size_t measured = 0;
  std::vector<size_t> seen, not_seen;
  for (; measured < candidates.size(); ++measured) {
    const auto& c = candidates[measured];
    if (measurer.Measure(c.junction_id, c.p_in_world, world_T_head).status !=
        localization::MeasureStatus::kOk)
      continue;
    const double t0 = rig.head->HeadTime();
    seen.clear();
    not_seen.clear();
    for (size_t i = 0; i < candidates.size(); ++i) {
      if (i == measured) continue;
      const localization::JunctionLook look =
          measurer.Look(candidates[i].junction_id, candidates[i].p_in_world, world_T_head, 24.0);
      EXPECT_EQ(look.head_time_s, 0.0);
      if (look.status == localization::LookStatus::kSeen) seen.push_back(i);
      if (look.status == localization::LookStatus::kNotSeen) {
        not_seen.push_back(i);
        EXPECT_NE(look.message.find("camera"), std::string::npos) << look.message;
      }
    }
    EXPECT_EQ(rig.head->HeadTime(), t0) << "a look moved the head or grabbed a frame";
    if (seen.size() + not_seen.size() >= 3) break;
  }
  ASSERT_LT(measured, candidates.size()) << "no view held three candidates";
  std::printf("from junction %d: %zu seen, %zu not seen of %zu candidates\n",
              candidates[measured].junction_id, seen.size(), not_seen.size(), candidates.size());

  // The look tells the visit's outcome: what was seen is found, what was not is missed (the
  // tracker on the same images, at the centre). Measured: 8 of 8 (mockup) and 3 of 3 (tank)
  // agree; at least 3 in 4 must, the tracker at the periphery of a view sees the junction
  // at another incidence and through another part of the lens than at the centre.
  int agree = 0;
  for (const auto* list : {&seen, &not_seen})
    for (size_t i : *list) {
      const auto& c = candidates[i];
      const bool found = measurer.Measure(c.junction_id, c.p_in_world, world_T_head).status ==
                         localization::MeasureStatus::kOk;
      agree += found == (list == &seen) ? 1 : 0;
    }
  const int looked = static_cast<int>(seen.size() + not_seen.size());
  std::printf("the visits agreed with %d of %d looks\n", agree, looked);
  EXPECT_GE(4 * agree, 3 * looked);
}

INSTANTIATE_TEST_SUITE_P(Bundled, HeadMeasurerLook, ::testing::Values("mockup", "tank"));

// The lines a verging fixation reports (JunctionMeasurement::lines) on rendered images, at
// the true pose: each camera plane holds one of the CAD junction's branches, within the
// coarse stage's line test (CoarseOptions::check_lines, 3 sigma of the Hough angle and the
// coarse rotation error), so that the test keeps the right junctions of rendered scans.
class RenderedLines : public ::testing::TestWithParam<const char*> {};

TEST_P(RenderedLines, EveryLineOfAFixationLiesAlongABranchOfItsJunction) {
  Rig rig = MakeRig(GetParam());
  localization::VergingMeasurer measurer(rig.model, *rig.head, rig.scene.truth);
  const Pose3 world_T_head = TrueWorldTHead(rig);
  const auto candidates = TrueCandidates(rig);
  const localization::CoarseOptions coarse;
  int fixations = 0, lines = 0, agree = 0;
  for (size_t i = 0; i < candidates.size() && fixations < 6; ++i) {
    const auto& c = candidates[i];
    const localization::JunctionMeasurement m =
        measurer.Measure(c.junction_id, c.p_in_world, world_T_head);
    if (m.status != localization::MeasureStatus::kOk) continue;
    ++fixations;
    const localization::MapJunction* j = rig.map->Find(c.junction_id);
    ASSERT_NE(j, nullptr);
    const double tol = coarse.line_sigmas * std::hypot(m.line_sigma_rad, coarse.sigma_rotation_rad);
    for (const localization::MeasuredLine& line : m.lines) {
      ++lines;
      double best = 1.0;
      for (const Vec3& b : j->branch_directions) {
        const Vec3 d = world_T_head.linear().transpose() * b;
        best = std::min(best, std::max(std::abs(line.normal_in_head[0].dot(d)),
                                       std::abs(line.normal_in_head[1].dot(d))));
      }
      std::printf(
          "junction %d: line off its nearest branch's planes by %.4f rad (tolerance %.4f)\n",
          c.junction_id, std::asin(best), tol);
      agree += std::asin(best) <= tol ? 1 : 0;
    }
  }
  ASSERT_GE(fixations, 4);
  EXPECT_GE(lines, 2 * fixations);
  EXPECT_EQ(agree, lines);
}

INSTANTIATE_TEST_SUITE_P(Bundled, RenderedLines, ::testing::Values("mockup", "tank"));

TEST(MakeLocalizer, RefusesAnUnknownMethodAndANullModel) {
  Rig rig = MakeRig();
  try {
    // A method is a localization::Method; its name is parsed where it is read.
    localization::MakeLocalizer(rig.model, *rig.head, rig.scene.truth, {},
                                localization::ParseMethod("triangulation"));
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("triangulation"), std::string::npos) << e.what();
  }
  EXPECT_THROW(localization::MakeLocalizer(nullptr, *rig.head, rig.scene.truth), Error);
}

}  // namespace
}  // namespace verge
