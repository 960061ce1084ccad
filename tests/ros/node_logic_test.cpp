// verge::ros_core without ROS: the odometry increments, the map->odom correction of REP-105
// and the node's requests on the geometric simulation of the mockup. The covariance layouts
// are tested with tangent.hpp (tests/common/geometry_test.cpp).
#include "verge/ros/node_logic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/navigation.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/simulation/geometric_measurer.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::ros {
namespace {

constexpr double kDeg = M_PI / 180.0;

Pose3 Pose(double x, double y, double z, double r_deg, double p_deg, double y_deg) {
  return PoseFromXyzRpy(Vec3(x, y, z), Vec3(r_deg, p_deg, y_deg) * kDeg);
}

TEST(OdometryIncrement, CovarianceGrowsWithTheDistanceWalked) {
  OdometryIncrementNoise n;
  const Mat6 still = OdometryIncrementCovariance(Pose3::Identity(), n);
  const Mat6 walked = OdometryIncrementCovariance(Pose(0.3, 0.4, 0, 0, 0, 20), n);
  EXPECT_NEAR(std::sqrt(walked(0, 0)), n.translation_sigma_per_m * 0.5, 1e-12);
  EXPECT_NEAR(std::sqrt(walked(5, 5)), n.yaw_sigma_rad_per_m * 0.5, 1e-12);
  EXPECT_NEAR(std::sqrt(still(0, 0)), n.min_sigma_translation_m, 1e-15);
  EXPECT_NEAR(std::sqrt(still(3, 3)), n.tilt_sigma_rad, 1e-15);
}

// The node's requests on the geometric simulation of the bundled mockup: fixations drawn
// from the noise model (no images), odometry in an odom frame far from the map frame.
class NodeLogicOnTheMockup : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = simulation::LoadScene(test::DatasetPath("mockup/scene.json"));
    cad::ImportOptions import;
    import.unit = scene_.unit;
    model_ = std::make_shared<const cad::Model>(cad::Model::Load(scene_.model_path, import));
    auto map = std::make_shared<const localization::ModelJunctionMap>(model_);
    simulation::GeometricMeasurerOptions mo;
    mo.centring_sigma_px = scene_.centring_noise_px;
    mo.seed = 11;
    measurer_ = std::make_shared<simulation::GeometricMeasurer>(map, scene_.truth, scene_.truth,
                                                                scene_.spec, mo);
    localization::LocalizerOptions lo;
    lo.selection.centring_sigma_px = scene_.centring_noise_px;
    localizer_ =
        std::make_unique<localization::Localizer>(map, measurer_, scene_.truth, scene_.spec, lo);
    logic_ = std::make_unique<NodeLogic>(localizer_.get());
  }
  simulation::Scene scene_;
  std::shared_ptr<const cad::Model> model_;
  std::shared_ptr<simulation::GeometricMeasurer> measurer_;
  std::unique_ptr<localization::Localizer> localizer_;
  std::unique_ptr<NodeLogic> logic_;
};

TEST_F(NodeLogicOnTheMockup, RequestsWithoutOdometryOrEstimateAreLostWithAReason) {
  FixOutput fix = logic_->LocalizeNow(1.0);
  EXPECT_EQ(fix.status.status, "LOST");
  EXPECT_FALSE(fix.status.usable);
  EXPECT_NE(fix.status.reason.find("odometry"), std::string::npos);
  const Json j = ParseJson(fix.status_json, "status");
  EXPECT_EQ(j.at("status"), "LOST");
  EXPECT_EQ(j.at("reason"), fix.status.reason);
  logic_->OnOdometry(1.0, Pose3::Identity());
  fix = logic_->LocalizeNow(1.1);
  EXPECT_NE(fix.status.reason.find("initialpose"), std::string::npos);
  fix = logic_->LocalizeNow(5.0);  // the odometry is 4 s old
  EXPECT_NE(fix.status.reason.find("stale"), std::string::npos);
  Pose3 unused;
  EXPECT_FALSE(logic_->map_T_odom(&unused));
}

TEST_F(NodeLogicOnTheMockup, TrackedFixesGiveMapToOdomAtNonIdentityPoses) {
  // Two stops of the bundled walk; the odometry frame starts 3 m / 40 deg away from map.
  const Pose3 truth0 = Pose(-0.6, -1.2, 0.0, 0.0, 0.0, 70.0);
  const Pose3 truth1 = Pose(-0.5, -0.7, 0.0, 0.3, -0.4, 80.0);
  const Pose3 map_T_odom_true = Pose(3.0, -1.0, 0.0, 0.0, 0.0, 40.0);
  const Pose3 odom0 = map_T_odom_true.inverse() * truth0;
  // Odometry of the step with 1 cm / 0.5 deg of drift.
  const Pose3 odom1 = odom0 * (truth0.inverse() * truth1) * Pose(0.01, 0.0, 0.0, 0.0, 0.0, 0.5);

  measurer_->SetRobotPose(truth0);
  logic_->OnOdometry(10.0, odom0);
  Vec6 sigma;
  sigma << 0.07, 0.07, 0.07, 2 * kDeg, 2 * kDeg, 2 * kDeg;
  const Pose3 guess = Pose(-0.55, -1.24, 0.0, 0.0, 0.0, 71.5);
  logic_->OnInitialPose(10.0, guess, Mat6(sigma.cwiseAbs2().asDiagonal()));
  Pose3 m;
  ASSERT_TRUE(logic_->map_T_odom(&m));
  EXPECT_LT(((m * odom0).translation() - guess.translation()).norm(), 1e-12);

  FixOutput fix = logic_->LocalizeNow(10.2);
  ASSERT_TRUE(fix.status.usable) << fix.status.reason;
  EXPECT_EQ(fix.request, "localize");
  EXPECT_DOUBLE_EQ(fix.stamp_s, 10.0);
  // The geometric walk of the mockup fixes to about 0.5 mm (docs/localization.md); 5 mm and
  // 0.1 deg are ten times that and far below the 5 cm / 1.5 deg of the guess.
  PoseError e = PoseDifference(fix.map_T_base, truth0);
  EXPECT_LT(e.translation_m, 5e-3);
  EXPECT_LT(e.rotation_rad, 0.1 * kDeg);
  ASSERT_TRUE(fix.has_map_T_odom);
  // REP-105: map_T_odom * odom_T_base is the fix, and map_T_odom is the true offset.
  EXPECT_LT(((fix.map_T_odom * odom0).translation() - fix.map_T_base.translation()).norm(), 1e-9);
  e = PoseDifference(fix.map_T_odom, map_T_odom_true);
  EXPECT_LT(e.translation_m, 2e-2);  // the 5 mm fix error levered over the 3 m offset
  EXPECT_LT(e.rotation_rad, 0.1 * kDeg);
  EXPECT_LT((fix.covariance_xyz_rpy - CovarianceXyzRpy(fix.map_T_base, fix.covariance_tangent))
                .cwiseAbs()
                .maxCoeff(),
            1e-15);

  // Step to the second stop: the odometry increment predicts it, the fix corrects the drift.
  measurer_->SetRobotPose(truth1);
  logic_->OnOdometry(20.0, odom1);
  fix = logic_->LocalizeNow(20.1);
  ASSERT_TRUE(fix.status.usable) << fix.status.reason;
  e = PoseDifference(fix.map_T_base, truth1);
  EXPECT_LT(e.translation_m, 5e-3);
  EXPECT_LT(e.rotation_rad, 0.1 * kDeg);
  ASSERT_TRUE(logic_->map_T_odom(&m));
  EXPECT_LT(((m * odom1).translation() - truth1.translation()).norm(), 5e-3);
  // The drift moved map->odom by about the 1 cm injected.
  EXPECT_GT(PoseDifference(m, map_T_odom_true).translation_m, 5e-3);

  // "acquire" from the tracked estimate with the wide uncertainty also holds the pose.
  fix = logic_->Acquire(20.2);
  ASSERT_TRUE(fix.status.usable) << fix.status.reason;
  EXPECT_EQ(fix.request, "acquire");
  EXPECT_LT(PoseDifference(fix.map_T_base, truth1).translation_m, 5e-3);
}

}  // namespace
}  // namespace verge::ros
