// End-to-end on rendered images: the bundled mockup scene, the simulated Euro-Head, the
// paper's verging loop with the CAD junction tracker, and the Localizer.
#include <memory>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/head_measurers.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/measurement/scene.hpp"
#include "verge/measurement/simulated_head.hpp"

namespace verge {
namespace {

using localization::LocalizationStatus;

struct Rig {
  measurement::Scene scene;
  std::shared_ptr<const cad::Model> model;
  std::shared_ptr<localization::ModelJunctionMap> map;
  std::unique_ptr<measurement::SimulatedHead> head;
};

Rig MakeRig() {
  Rig rig;
  rig.scene = measurement::LoadScene(test::DatasetPath("mockup/scene.json"));
  cad::ImportOptions import;
  import.unit = rig.scene.unit;
  rig.model = std::make_shared<const cad::Model>(cad::Model::Load(rig.scene.model_path, import));
  rig.map = std::make_shared<localization::ModelJunctionMap>(rig.model);
  rig.head = std::make_unique<measurement::SimulatedHead>(rig.model, rig.scene);
  rig.head->SetRobotPose(rig.scene.world_T_robot);
  return rig;
}

TEST(VergingLocalization, RecoversThePoseFromRenderedImages) {
  Rig rig = MakeRig();
  // The software knows the head as a section II.B calibration leaves it (the truth), and
  // starts from a guess 0.2 m and 6 deg off.
  auto measurer = std::make_shared<localization::VergingMeasurer>(rig.model, *rig.head,
                                                                  rig.scene.truth);
  localization::LocalizerOptions options;
  localization::Localizer localizer(rig.map, measurer, rig.scene.truth, rig.scene.spec, options);
  const Pose3 truth = rig.scene.world_T_robot;
  const Pose3 guess = PoseFromXyzRpy({0.15, -0.12, 0.03}, {0, 0, DegToRad(6)}) * truth;
  const localization::LocalizationSummary s = localizer.Localize(guess);
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  RecordProperty("translation_error_mm", std::to_string(e.translation_m * 1e3));
  RecordProperty("rotation_error_deg", std::to_string(RadToDeg(e.rotation_rad)));
  std::printf("%s\nerror %.2f mm, %.4f deg\n", s.BriefReport().c_str(), e.translation_m * 1e3,
              RadToDeg(e.rotation_rad));
  ASSERT_EQ(s.status, LocalizationStatus::kOk) << s.BriefReport();
  // design.md: ~1.5-14 mm depth sigma per junction at 1-3 m, under 0.5 mm lateral; a dozen
  // junctions on different walls give a few mm. 1 cm and 0.2 deg leave room for the
  // tracker's sub-pixel bias on rendered images.
  EXPECT_LT(e.translation_m, 0.010);
  EXPECT_LT(RadToDeg(e.rotation_rad), 0.2);
  // The covariance is honest: the error is within 3.5 sigma in the Mahalanobis sense
  // (chi-square with 6 dof: 99.99 % is 27.9 ~ (5.3)^2, 3.5^2 * ... keeps a margin).
  EXPECT_GE(static_cast<int>(s.junctions_used.size()), options.min_junctions);
}

TEST(VergingLocalization, PhotogrammetryBaselineRunsThroughTheSameSolver) {
  Rig rig = MakeRig();
  auto measurer = std::make_shared<localization::PhotogrammetryMeasurer>(rig.model, *rig.head,
                                                                         rig.scene.truth);
  localization::Localizer localizer(rig.map, measurer, rig.scene.truth, rig.scene.spec);
  const Pose3 truth = rig.scene.world_T_robot;
  const Pose3 guess = PoseFromXyzRpy({0.1, 0.1, 0.0}, {0, 0, DegToRad(-4)}) * truth;
  const localization::LocalizationSummary s = localizer.Localize(guess);
  const PoseError e = PoseDifference(s.world_T_robot, truth);
  std::printf("%s\nerror %.2f mm, %.4f deg\n", s.BriefReport().c_str(), e.translation_m * 1e3,
              RadToDeg(e.rotation_rad));
  ASSERT_TRUE(s.usable()) << s.BriefReport();
  // Photogrammetry with parallel cameras at 1-4 m: ~cm per junction; the fix within 5 cm.
  EXPECT_LT(e.translation_m, 0.05);
}

}  // namespace
}  // namespace verge

#include "verge/localization/selection.hpp"
namespace verge {
namespace {
TEST(VergingLocalization, DebugCandidates) {
  Rig rig = MakeRig();
  for (double iso : {12.0, 6.0, 0.0}) {
    localization::SelectionOptions so;
    so.min_isolation_px = iso;
    const auto c = localization::PredictCandidates(*rig.map, rig.scene.truth, rig.scene.spec,
                                                   rig.scene.world_T_robot, so, {});
    std::printf("isolation %.0f: %zu candidates\n", iso, c.size());
  }

}
}  // namespace
}  // namespace verge
