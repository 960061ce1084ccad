#include "verge/simulation/scene.hpp"

#include <filesystem>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::simulation {
using namespace verge::measurement;
namespace {

TEST(Scene, BundledMockupSceneLoads) {
  const std::string path = test::DatasetPath("mockup/scene.json");
  const Scene s = LoadScene(path);
  EXPECT_EQ(s.source, path);
  EXPECT_EQ(s.model_path, test::DatasetPath("mockup/mockup.obj"));
  EXPECT_EQ(s.nominal.left.width, 640);
  EXPECT_EQ(s.nominal.left.fx, 800.0);
  EXPECT_FALSE(s.nominal.left.HasDistortion());
  // Truth = nominal + imperfections.
  EXPECT_NEAR(s.truth.left.fx, 800.0 * s.left.focal_scale, 1e-12);
  EXPECT_NEAR(s.truth.right.cx, 319.5 + s.right.principal_offset_px.x(), 1e-12);
  EXPECT_EQ(s.truth.left.distortion, s.left.distortion);
  EXPECT_THAT(s.truth.geometry.left_mount_ypr,
              test::IsNearVector(Vec3(s.left.mount_ypr_deg * kPi / 180), 1e-15));
  EXPECT_THAT(s.truth.geometry.joint_zero, test::IsNearVector(s.joint_zero, 0.0));
  EXPECT_THAT(s.nominal.geometry.joint_zero, test::IsNearVector(JointVector::Zero(), 0.0));
  // The paper's range of imperfections: misalignment within 1.5 deg.
  EXPECT_LE(s.left.mount_ypr_deg.cwiseAbs().maxCoeff(), 1.5);
  EXPECT_LE(s.right.mount_ypr_deg.cwiseAbs().maxCoeff(), 1.5);
  EXPECT_NEAR(s.spec.resolution_rad[0], DegToRad(0.007), 1e-15);
}

TEST(Scene, SaveAndLoadRoundTrip) {
  Scene s = LoadScene(test::DatasetPath("mockup/scene.json"));
  s.seed = 12345678901234ull;
  s.render.image_noise_sigma = 0.7;
  const std::string path = test::MakeTempDir("scene_roundtrip") + "/scene.json";
  SaveScene(path, s);
  const Scene r = LoadScene(path);
  EXPECT_EQ(r.seed, s.seed);
  EXPECT_EQ(r.render.image_noise_sigma, 0.7);
  EXPECT_EQ(std::filesystem::weakly_canonical(r.model_path),
            std::filesystem::weakly_canonical(s.model_path));
  EXPECT_NEAR(r.truth.left.fx, s.truth.left.fx, 1e-9);
  EXPECT_THAT(r.joint_zero, test::IsNearVector(s.joint_zero, 1e-12));
  EXPECT_THAT(r.world_T_robot, test::IsNearPose(s.world_T_robot, std::make_pair(1e-9, 1e-9)));
  EXPECT_THAT(r.truth.geometry.right_mount_ypr,
              test::IsNearVector(s.truth.geometry.right_mount_ypr, 1e-12));
}

TEST(Scene, WithImperfectionsRecomputesTheTruth) {
  const Scene s = LoadScene(test::DatasetPath("mockup/scene.json"));
  CameraImperfection l;
  l.focal_scale = 1.02;
  const Scene t = s.WithImperfections(l, CameraImperfection{}, JointVector::Zero());
  EXPECT_NEAR(t.truth.left.fx, 816.0, 1e-12);
  EXPECT_EQ(t.truth.right.fx, 800.0);
  EXPECT_THAT(t.truth.geometry.left_mount_ypr, test::IsNearVector(Vec3::Zero(), 0.0));
}

// Writes `text` as a scene next to a copy of the nominal camera and returns its path.
std::string WriteScene(const std::string& tag, const std::string& text) {
  return test::WriteBesideNominalCamera(tag, "scene.json", text);
}

std::string ErrorOf(const std::string& path) {
  try {
    LoadScene(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, ErrorsNameTheFileAndTheField) {
  const std::string ok_head = R"("head": {"baseline_m": 0.18})";
  const std::string ok_cams = R"("cameras": {"nominal": "cam.yaml"})";
  struct Case {
    std::string tag, text, expected;
  };
  const std::vector<Case> cases = {
      {"typo",
       "{\"model\": \"m.obj\", " + ok_head + ", " +
           R"("cameras": {"nominal": "cam.yaml", "left": {"focal_scal": 1.0}}})",
       "/cameras/left/focal_scal: unknown field"},
      {"missing_model", "{" + ok_head + ", " + ok_cams + "}", "/model: missing field"},
      {"bad_type", "{\"model\": \"m.obj\", \"head\": {\"baseline_m\": \"wide\"}, " + ok_cams + "}",
       "/head/baseline_m: must be a number"},
      {"bad_value", "{\"model\": \"m.obj\", \"head\": {\"baseline_m\": -1}, " + ok_cams + "}",
       "/head/baseline_m: must be in"},
      {"bad_joint_zero",
       "{\"model\": \"m.obj\", \"head\": {\"joint_zero_deg\": [0, 1, 2]}, " + ok_cams + "}",
       "/head/joint_zero_deg: must have 4 numbers"},
      {"no_camera_file",
       "{\"model\": \"m.obj\", " + ok_head + R"(, "cameras": {"nominal": "nope.yaml"}})",
       "/cameras/nominal: cannot read camera file"},
      {"render_option",
       "{\"model\": \"m.obj\", " + ok_head + ", " + ok_cams + R"(, "render": {"supersample": 0}})",
       "/render/supersample"},
      {"bad_seed", "{\"model\": \"m.obj\", " + ok_head + ", " + ok_cams + R"(, "seed": -3})",
       "/seed: must be a non-negative integer"},
      {"syntax", "{\"model\": \"m.obj\",", "invalid JSON"},
      {"unit", "{\"model\": \"m.obj\", \"unit\": \"inch\", " + ok_head + ", " + ok_cams + "}",
       "/unit: must be"},
  };
  for (const Case& c : cases) {
    const std::string path = WriteScene("scene_err_" + c.tag, c.text);
    const std::string message = ErrorOf(path);
    EXPECT_THAT(message, testing::HasSubstr(path)) << c.tag;
    EXPECT_THAT(message, testing::HasSubstr(c.expected)) << c.tag << ": " << message;
  }
  // A minimal valid scene loads with defaults.
  const Scene s = LoadScene(
      WriteScene("scene_min", "{\"model\": \"m.obj\", " + ok_head + ", " + ok_cams + "}"));
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.render.supersample, 3);
}

}  // namespace
}  // namespace verge::simulation
