#include "verge/localization/robot_config.hpp"

#include <cmath>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::localization {
namespace {

// Every field of the robot half, compared exactly (the same numbers parsed by the same code);
// `b` is a RobotConfig or a simulation::Scene (which has the same fields).
template <class Robot>
void ExpectSameRobot(const RobotConfig& a, const Robot& b) {
  EXPECT_EQ(a.model_path, b.model_path);
  EXPECT_EQ(a.unit, b.unit);
  EXPECT_EQ(a.spec.resolution_rad, b.spec.resolution_rad);
  EXPECT_EQ(a.spec.min_rad, b.spec.min_rad);
  EXPECT_EQ(a.spec.max_rad, b.spec.max_rad);
  EXPECT_EQ(a.spec.max_velocity, b.spec.max_velocity);
  EXPECT_EQ(a.spec.max_acceleration, b.spec.max_acceleration);
  EXPECT_EQ(a.spec.frame_time_s, b.spec.frame_time_s);
  const measurement::HeadGeometry &ga = a.nominal.geometry, &gb = b.nominal.geometry;
  EXPECT_EQ(ga.baseline_m, gb.baseline_m);
  EXPECT_EQ(ga.tilt_axis_height_m, gb.tilt_axis_height_m);
  EXPECT_EQ(ga.camera_forward_m, gb.camera_forward_m);
  EXPECT_EQ(ga.camera_up_m, gb.camera_up_m);
  EXPECT_EQ(ga.joint_zero, gb.joint_zero);
  EXPECT_EQ(a.nominal.robot_T_head.matrix(), b.nominal.robot_T_head.matrix());
  for (const auto& [ca, cb] :
       {std::pair{a.nominal.left, b.nominal.left}, std::pair{a.nominal.right, b.nominal.right}}) {
    EXPECT_EQ(ca.width, cb.width);
    EXPECT_EQ(ca.height, cb.height);
    EXPECT_EQ(ca.fx, cb.fx);
    EXPECT_EQ(ca.fy, cb.fy);
    EXPECT_EQ(ca.cx, cb.cx);
    EXPECT_EQ(ca.cy, cb.cy);
    EXPECT_EQ(ca.distortion, cb.distortion);
  }
  EXPECT_EQ(a.centring_noise_px, b.centring_noise_px);
  EXPECT_EQ(a.model_tolerance.part_shift_sigma_m, b.model_tolerance.part_shift_sigma_m);
  EXPECT_EQ(a.model_tolerance.part_rotation_sigma_rad, b.model_tolerance.part_rotation_sigma_rad);
}

TEST(RobotConfig, BundledMockupRobotLoads) {
  const std::string path = test::DatasetPath("mockup/robot.json");
  const RobotConfig r = LoadRobotConfig(path);
  EXPECT_EQ(r.source, path);
  EXPECT_EQ(r.model_path, test::DatasetPath("mockup/mockup.obj"));
  EXPECT_EQ(r.unit, cad::LengthUnit::kMetre);
  EXPECT_EQ(r.nominal.geometry.baseline_m, 0.18);
  EXPECT_EQ(r.nominal.robot_T_head.translation(), Vec3(0.10, 0.0, 0.60));
  EXPECT_EQ(r.nominal.left.width, 640);
  EXPECT_EQ(r.nominal.left.fx, 800.0);
  EXPECT_FALSE(r.nominal.left.HasDistortion());
  EXPECT_NEAR(r.spec.resolution_rad[0], DegToRad(0.007), 1e-15);
  EXPECT_NEAR(r.spec.min_rad[1], DegToRad(-60.0), 1e-15);
  EXPECT_NEAR(r.spec.max_velocity[2], DegToRad(330.0), 1e-15);
  EXPECT_EQ(r.centring_noise_px, 0.1);
}

// Each bundled robot file is the robot half of the scene beside it: a localiser configured
// from either is told the same things.
TEST(RobotConfig, BundledRobotsAreTheRobotHalfOfTheirScenes) {
  for (const char* env : {"mockup", "tank"}) {
    const RobotConfig robot = LoadRobotConfig(test::DatasetPath(std::string(env) + "/robot.json"));
    const RobotConfig scene_robot =
        LoadRobotConfig(test::DatasetPath(std::string(env) + "/scene.json"));
    SCOPED_TRACE(env);
    ExpectSameRobot(robot, scene_robot);
  }
}

// LoadScene reads its robot half through LoadRobotConfig: the scene's nominal head, spec,
// model and noise are the robot file's.
TEST(RobotConfig, SceneReadAsARobotFileMatchesTheScene) {
  const std::string path = test::DatasetPath("tank/scene.json");
  const simulation::Scene scene = simulation::LoadScene(path);
  const RobotConfig robot = LoadRobotConfig(path);
  ExpectSameRobot(robot, scene);
  // The simulator's truth is not in it: nominal joint zeros, not the scene's.
  EXPECT_NE(scene.joint_zero, measurement::JointVector::Zero());
  EXPECT_EQ(robot.nominal.geometry.joint_zero, measurement::JointVector::Zero());
}

std::string WriteRobot(const std::string& tag, const std::string& text) {
  return test::WriteBesideNominalCamera(tag, "robot.json", text);
}

std::string ErrorOf(const std::string& path) {
  try {
    LoadRobotConfig(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(RobotConfig, ErrorsNameTheFileAndTheField) {
  const std::string model = R"("model": "m.obj", )";
  const std::string head = R"("head": {"baseline_m": 0.18}, )";
  const std::string cams = R"("cameras": {"nominal": "cam.yaml"})";
  struct Case {
    std::string tag, text, expected;
  };
  const std::vector<Case> cases = {
      {"missing_model", "{" + head + cams + "}", "/model: missing field"},
      {"unknown_root", "{" + model + head + cams + R"(, "rendr": {}})", "/rendr: unknown field"},
      {"unknown_spec", "{" + model + R"("head": {"spec": {"min_dg": [0, 0, 0, 0]}}, )" + cams + "}",
       "/head/spec/min_dg: unknown field"},
      {"unknown_camera", "{" + model + head + R"("cameras": {"nominal": "cam.yaml", "centre": 1}})",
       "/cameras/centre: unknown field"},
      {"bad_type", "{" + model + R"("head": {"baseline_m": "wide"}, )" + cams + "}",
       "/head/baseline_m: must be a number"},
      {"bad_spec",
       "{" + model + R"("head": {"spec": {"max_velocity_deg_s": [73, 73, 0, 330]}}, )" + cams + "}",
       "/head/spec/max_velocity_deg_s: must be positive"},
      {"bad_limits", "{" + model + R"("head": {"spec": {"min_deg": [50, 0, 0, 0]}}, )" + cams + "}",
       "/head/spec/max_deg: must exceed min_deg"},
      {"missing_cameras", "{" + model + R"("head": {"baseline_m": 0.18}})",
       "/cameras: missing field"},
      {"no_camera_file", "{" + model + head + R"("cameras": {"nominal": "nope.yaml"}})",
       "/cameras/nominal: cannot read camera file"},
      {"unit", "{" + model + R"("unit": "inch", )" + head + cams + "}", "/unit: must be"},
      {"noise", "{" + model + head + cams + R"(, "centring_noise_px": -1})",
       "/centring_noise_px: must be in [0, 100)"},
      {"syntax", "{" + model, "invalid JSON"},
  };
  for (const Case& c : cases) {
    const std::string path = WriteRobot("robot_err_" + c.tag, c.text);
    const std::string message = ErrorOf(path);
    EXPECT_THAT(message, testing::HasSubstr(path)) << c.tag;
    EXPECT_THAT(message, testing::HasSubstr(c.expected)) << c.tag << ": " << message;
  }
  // A minimal robot file loads with the Euro-Head's Table 1 and the default noise; the
  // simulated world's fields of a scene are skipped by name.
  const RobotConfig r = LoadRobotConfig(WriteRobot(
      "robot_min", "{" + model + R"("head": {"baseline_m": 0.2, "joint_zero_deg": [1, 2, 3, 4],
      "spec": {"settle_time_s": 5}}, "cameras": {"nominal": "cam.yaml", "left": {"x": 1}},
      "render": 7, "seed": -1, "robot_pose": "nonsense", "as_built": "anything"})"));
  EXPECT_EQ(r.nominal.geometry.baseline_m, 0.2);
  EXPECT_EQ(r.nominal.geometry.joint_zero, measurement::JointVector::Zero());
  EXPECT_EQ(r.spec.max_rad, measurement::HeadSpec::EuroHead().max_rad);
  EXPECT_EQ(r.centring_noise_px, 0.1);
  EXPECT_TRUE(r.model_tolerance.exact());
}

TEST(RobotConfig, ModelToleranceIsReadInRadians) {
  const std::string path = WriteRobot("robot_tolerance", R"({"model": "m.obj",
      "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"},
      "model_tolerance": {"part_shift_m": 0.004, "part_rotation_deg": 0.3}})");
  const RobotConfig r = LoadRobotConfig(path);
  EXPECT_EQ(r.model_tolerance.part_shift_sigma_m, 0.004);
  EXPECT_NEAR(r.model_tolerance.part_rotation_sigma_rad, DegToRad(0.3), 1e-16);
  EXPECT_FALSE(r.model_tolerance.exact());
  // Either sigma may be given alone; the other is zero.
  const RobotConfig s = LoadRobotConfig(WriteRobot("robot_tolerance_shift", R"({"model": "m.obj",
      "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"},
      "model_tolerance": {"part_shift_m": 0.002}})"));
  EXPECT_EQ(s.model_tolerance.part_shift_sigma_m, 0.002);
  EXPECT_EQ(s.model_tolerance.part_rotation_sigma_rad, 0.0);
  // An empty block is the exact model.
  const RobotConfig e = LoadRobotConfig(WriteRobot("robot_tolerance_empty", R"({"model": "m.obj",
      "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"}, "model_tolerance": {}})"));
  EXPECT_TRUE(e.model_tolerance.exact());
}

// A scene's model tolerance is the robot half's: LoadScene copies it, and its "as_built"
// block (the simulated world) is skipped by the robot reader.
TEST(RobotConfig, SceneModelToleranceIsTheRobotHalfs) {
  const std::string path = WriteRobot("robot_tolerance_scene", R"({"model": "m.obj",
      "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"},
      "model_tolerance": {"part_shift_m": 0.003, "part_rotation_deg": 0.2},
      "as_built": {"part_shift_sigma_m": 0.003, "parts": [{"part": 2, "missing": true}]}})");
  const RobotConfig robot = LoadRobotConfig(path);
  const simulation::Scene scene = simulation::LoadScene(path);
  ExpectSameRobot(robot, scene);
  EXPECT_EQ(scene.model_tolerance.part_shift_sigma_m, 0.003);
  EXPECT_EQ(scene.as_built.part_shift_sigma_m, 0.003);
}

TEST(RobotConfig, ModelToleranceErrorsNameTheFileAndTheField) {
  const std::string base =
      R"({"model": "m.obj", "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"}, )";
  struct Case {
    std::string tag, block, expected;
  };
  const std::vector<Case> cases = {
      {"unknown", R"({"part_shfit_m": 0.01})", "/model_tolerance/part_shfit_m: unknown field"},
      {"not_object", "0.01", "/model_tolerance: must be an object"},
      {"bad_type", R"({"part_shift_m": "1 mm"})",
       "/model_tolerance/part_shift_m: must be a number"},
      {"negative_shift", R"({"part_shift_m": -0.001})",
       "/model_tolerance/part_shift_m: must be in [0, 1] m"},
      {"large_shift", R"({"part_shift_m": 1.5})",
       "/model_tolerance/part_shift_m: must be in [0, 1] m"},
      {"negative_rotation", R"({"part_rotation_deg": -0.1})",
       "/model_tolerance/part_rotation_deg: must be in [0, 0.5] rad"},
      {"large_rotation", R"({"part_rotation_deg": 30})",
       "/model_tolerance/part_rotation_deg: must be in [0, 0.5] rad"},
  };
  for (const Case& c : cases) {
    const std::string path =
        WriteRobot("robot_tolerance_err_" + c.tag, base + R"("model_tolerance": )" + c.block + "}");
    const std::string message = ErrorOf(path);
    EXPECT_THAT(message, testing::HasSubstr(path)) << c.tag;
    EXPECT_THAT(message, testing::HasSubstr(c.expected)) << c.tag << ": " << message;
  }
}

TEST(ModelTolerance, ValidateRejectsBadSigmas) {
  const auto message = [](double shift_m, double rotation_rad) -> std::string {
    ModelTolerance t;
    t.part_shift_sigma_m = shift_m;
    t.part_rotation_sigma_rad = rotation_rad;
    try {
      t.Validate();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(message(0.0, 0.0), "");
  EXPECT_EQ(message(1.0, 0.5), "");
  EXPECT_THAT(message(-0.001, 0.0), testing::HasSubstr("part_shift_m -0.001 must be in"));
  EXPECT_THAT(message(1.01, 0.0), testing::HasSubstr("part_shift_m 1.01 must be in"));
  EXPECT_THAT(message(std::nan(""), 0.0), testing::HasSubstr("part_shift_m nan must be in"));
  EXPECT_THAT(message(0.0, -0.01), testing::HasSubstr("part_rotation_deg"));
  EXPECT_THAT(message(0.0, 0.51), testing::HasSubstr("part_rotation_deg"));
  EXPECT_THAT(message(0.0, INFINITY), testing::HasSubstr("part_rotation_deg inf must be in"));
}

}  // namespace
}  // namespace verge::localization
