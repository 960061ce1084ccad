#include "verge/simulation/scene.hpp"

#include <cmath>
#include <filesystem>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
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
  EXPECT_TRUE(s.as_built.exact());
  EXPECT_EQ(s.as_built.seed, 1u);
  EXPECT_TRUE(s.model_tolerance.exact());
}

const char* const kMinimalRobot =
    R"("model": "m.obj", "head": {"baseline_m": 0.18}, "cameras": {"nominal": "cam.yaml"})";

TEST(Scene, AsBuiltIsReadInRadians) {
  const Scene s = LoadScene(WriteScene("scene_as_built", "{" + std::string(kMinimalRobot) + R"(,
      "model_tolerance": {"part_shift_m": 0.004, "part_rotation_deg": 0.25},
      "as_built": {"part_shift_sigma_m": 0.003, "part_rotation_sigma_deg": 0.2, "seed": 7,
        "parts": [{"part": 12, "shift_m": [0, 0, 0.02], "rotation_deg": [0, 0, 0.5]},
                  {"part": 30, "missing": true}],
        "extra": [{"min_m": [0.1, 0.2, 0.0], "max_m": [0.3, 0.25, 0.4]}]}})"));
  const AsBuiltSpec& a = s.as_built;
  EXPECT_EQ(a.part_shift_sigma_m, 0.003);
  EXPECT_NEAR(a.part_rotation_sigma_rad, DegToRad(0.2), 1e-16);
  EXPECT_EQ(a.seed, 7u);
  ASSERT_EQ(a.parts.size(), 2u);
  EXPECT_EQ(a.parts[0].part, 12);
  EXPECT_THAT(a.parts[0].shift_m, test::IsNearVector(Vec3(0, 0, 0.02), 0.0));
  EXPECT_THAT(a.parts[0].rotation_rad, test::IsNearVector(Vec3(0, 0, DegToRad(0.5)), 1e-16));
  EXPECT_FALSE(a.parts[0].missing);
  EXPECT_EQ(a.parts[1].part, 30);
  EXPECT_TRUE(a.parts[1].missing);
  EXPECT_THAT(a.parts[1].shift_m, test::IsNearVector(Vec3::Zero(), 0.0));
  EXPECT_THAT(a.parts[1].rotation_rad, test::IsNearVector(Vec3::Zero(), 0.0));
  ASSERT_EQ(a.extra.size(), 1u);
  EXPECT_THAT(a.extra[0].min_m, test::IsNearVector(Vec3(0.1, 0.2, 0.0), 0.0));
  EXPECT_THAT(a.extra[0].max_m, test::IsNearVector(Vec3(0.3, 0.25, 0.4), 0.0));
  EXPECT_FALSE(a.exact());
  // The model tolerance is the robot half's (what the software is told).
  EXPECT_EQ(s.model_tolerance.part_shift_sigma_m, 0.004);
  EXPECT_NEAR(s.model_tolerance.part_rotation_sigma_rad, DegToRad(0.25), 1e-16);
}

TEST(Scene, AsBuiltAndModelToleranceRoundTrip) {
  Scene s = LoadScene(test::DatasetPath("mockup/scene.json"));
  s.model_tolerance.part_shift_sigma_m = 0.002;
  s.model_tolerance.part_rotation_sigma_rad = DegToRad(0.15);
  s.as_built.part_shift_sigma_m = 0.003;
  s.as_built.part_rotation_sigma_rad = DegToRad(0.2);
  s.as_built.seed = 98765432101ull;
  PartDeviation moved;
  moved.part = 4;
  moved.shift_m = Vec3(0.01, -0.002, 0.02);
  moved.rotation_rad = Vec3(DegToRad(0.3), 0, DegToRad(-0.5));
  PartDeviation missing;
  missing.part = 1;
  missing.missing = true;
  s.as_built.parts = {moved, missing};
  s.as_built.extra = {ExtraBox{Vec3(0.1, 0.2, 0.0), Vec3(0.3, 0.25, 0.4)}};
  const std::string path = test::MakeTempDir("scene_as_built_roundtrip") + "/scene.json";
  SaveScene(path, s);
  const Scene r = LoadScene(path);
  EXPECT_EQ(r.model_tolerance.part_shift_sigma_m, s.model_tolerance.part_shift_sigma_m);
  EXPECT_EQ(r.model_tolerance.part_rotation_sigma_rad, s.model_tolerance.part_rotation_sigma_rad);
  EXPECT_EQ(r.as_built.part_shift_sigma_m, s.as_built.part_shift_sigma_m);
  EXPECT_EQ(r.as_built.part_rotation_sigma_rad, s.as_built.part_rotation_sigma_rad);
  EXPECT_EQ(r.as_built.seed, s.as_built.seed);
  ASSERT_EQ(r.as_built.parts.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(r.as_built.parts[i].part, s.as_built.parts[i].part);
    EXPECT_EQ(r.as_built.parts[i].missing, s.as_built.parts[i].missing);
    EXPECT_THAT(r.as_built.parts[i].shift_m, test::IsNearVector(s.as_built.parts[i].shift_m, 0.0));
    EXPECT_THAT(r.as_built.parts[i].rotation_rad,
                test::IsNearVector(s.as_built.parts[i].rotation_rad, 0.0));
  }
  ASSERT_EQ(r.as_built.extra.size(), 1u);
  EXPECT_THAT(r.as_built.extra[0].min_m, test::IsNearVector(s.as_built.extra[0].min_m, 0.0));
  EXPECT_THAT(r.as_built.extra[0].max_m, test::IsNearVector(s.as_built.extra[0].max_m, 0.0));

  // The exact CAD writes neither block; a seed alone is kept.
  Scene e = LoadScene(test::DatasetPath("mockup/scene.json"));
  const std::string exact_path = test::MakeTempDir("scene_exact_roundtrip") + "/scene.json";
  SaveScene(exact_path, e);
  const Json written = ReadJsonFile(exact_path);
  EXPECT_FALSE(written.contains("as_built"));
  EXPECT_FALSE(written.contains("model_tolerance"));
  e.as_built.seed = 3;
  SaveScene(exact_path, e);
  EXPECT_TRUE(ReadJsonFile(exact_path).contains("as_built"));
  const Scene re = LoadScene(exact_path);
  EXPECT_EQ(re.as_built.seed, 3u);
  EXPECT_TRUE(re.as_built.exact());
}

TEST(Scene, AsBuiltErrorsNameTheFileAndTheField) {
  struct Case {
    std::string tag, block, expected;
  };
  const std::vector<Case> cases = {
      {"not_object", "[]", "/as_built: must be an object"},
      {"unknown", R"({"sede": 7})", "/as_built/sede: unknown field"},
      {"unknown_in_part", R"({"parts": [{"part": 1}, {"part": 2, "shfit_m": [0, 0, 1]}]})",
       "/as_built/parts/1/shfit_m: unknown field"},
      {"unknown_in_box", R"({"extra": [{"min_m": [0, 0, 0], "max_m": [1, 1, 1], "colour": 1}]})",
       "/as_built/extra/0/colour: unknown field"},
      {"negative_shift_sigma", R"({"part_shift_sigma_m": -0.01})",
       "/as_built/part_shift_sigma_m: must be in [0, 0.5] m"},
      {"large_shift_sigma", R"({"part_shift_sigma_m": 0.6})",
       "/as_built/part_shift_sigma_m: must be in [0, 0.5] m"},
      {"negative_rotation_sigma", R"({"part_rotation_sigma_deg": -1})",
       "/as_built/part_rotation_sigma_deg: must be in [0, 0.5] rad"},
      {"large_rotation_sigma", R"({"part_rotation_sigma_deg": 29})",
       "/as_built/part_rotation_sigma_deg: must be in [0, 0.5] rad"},
      {"bad_seed", R"({"seed": -2})", "/as_built/seed: must be a non-negative integer"},
      {"fraction_seed", R"({"seed": 1.5})", "/as_built/seed: must be a non-negative integer"},
      {"parts_not_array", R"({"parts": {"part": 1}})", "/as_built/parts: must be an array"},
      {"part_not_object", R"({"parts": [3]})", "/as_built/parts/0 must be a JSON object"},
      {"part_missing_id", R"({"parts": [{"shift_m": [0, 0, 1]}]})",
       "/as_built/parts/0/part: missing field"},
      {"part_id_type", R"({"parts": [{"part": 1.5}]})",
       "/as_built/parts/0/part: must be an integer"},
      {"negative_part", R"({"parts": [{"part": -1}]})",
       "/as_built/parts/0/part: must be a part id >= 0, not -1"},
      {"part_twice", R"({"parts": [{"part": 3}, {"part": 4}, {"part": 3, "missing": true}]})",
       "/as_built/parts/2/part: part 3 is listed twice (also /as_built/parts/0)"},
      {"part_shift_size", R"({"parts": [{"part": 3, "shift_m": [0, 1]}]})",
       "/as_built/parts/0/shift_m: must have 3 numbers"},
      {"part_rotation_type", R"({"parts": [{"part": 3, "rotation_deg": [0, "a", 1]}]})",
       "/as_built/parts/0/rotation_deg: must be an array of numbers"},
      {"part_missing_type", R"({"parts": [{"part": 3, "missing": 1}]})",
       "/as_built/parts/0/missing: must be true or false"},
      {"box_missing_max", R"({"extra": [{"min_m": [0, 0, 0]}]})",
       "/as_built/extra/0/max_m: missing field"},
      {"box_inverted", R"({"extra": [{"min_m": [0, 0, 0], "max_m": [1, 1, 1]},
                                     {"min_m": [0, 0, 0.5], "max_m": [1, 1, 0.5]}]})",
       "/as_built/extra/1/max_m: must exceed min_m on every axis"},
  };
  for (const Case& c : cases) {
    const std::string path =
        WriteScene("scene_as_built_err_" + c.tag,
                   "{" + std::string(kMinimalRobot) + R"(, "as_built": )" + c.block + "}");
    const std::string message = ErrorOf(path);
    EXPECT_THAT(message, testing::HasSubstr(path)) << c.tag;
    EXPECT_THAT(message, testing::HasSubstr(c.expected)) << c.tag << ": " << message;
  }
}

std::string ValidateError(const AsBuiltSpec& a) {
  try {
    a.Validate("scene.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(AsBuiltSpec, ValidateNamesTheSceneAndTheValue) {
  EXPECT_EQ(ValidateError(AsBuiltSpec{}), "");
  struct Case {
    std::string tag;
    AsBuiltSpec spec;
    std::string expected;
  };
  std::vector<Case> cases;
  const auto add = [&](const std::string& tag, const std::string& expected, auto edit) {
    AsBuiltSpec a;
    edit(a);
    cases.push_back({tag, a, expected});
  };
  add("negative_shift", "scene.json: as_built part_shift_sigma_m -0.1 must be in [0, 0.5] m",
      [](AsBuiltSpec& a) { a.part_shift_sigma_m = -0.1; });
  add("large_shift", "part_shift_sigma_m 0.7 must be in",
      [](AsBuiltSpec& a) { a.part_shift_sigma_m = 0.7; });
  add("nan_shift", "part_shift_sigma_m nan must be in",
      [](AsBuiltSpec& a) { a.part_shift_sigma_m = std::nan(""); });
  add("negative_rotation", "part_rotation_sigma_deg",
      [](AsBuiltSpec& a) { a.part_rotation_sigma_rad = -0.01; });
  add("large_rotation", "part_rotation_sigma_deg",
      [](AsBuiltSpec& a) { a.part_rotation_sigma_rad = 0.6; });
  add("inf_rotation", "part_rotation_sigma_deg inf must be in",
      [](AsBuiltSpec& a) { a.part_rotation_sigma_rad = INFINITY; });
  add("negative_part", "scene.json: as_built parts[0]: part id -2 must be >= 0",
      [](AsBuiltSpec& a) {
        a.parts = {PartDeviation{-2, Vec3::Zero(), Vec3::Zero(), false}};
      });
  add("nan_shift_in_part", "scene.json: as_built part 5: shift_m (0, nan, 0)", [](AsBuiltSpec& a) {
    a.parts = {PartDeviation{5, Vec3(0, std::nan(""), 0), Vec3::Zero(), false}};
  });
  add("inf_rotation_in_part", "scene.json: as_built part 5:", [](AsBuiltSpec& a) {
    a.parts = {PartDeviation{5, Vec3::Zero(), Vec3(INFINITY, 0, 0), false}};
  });
  add("part_twice", "scene.json: as_built part 5 is listed twice", [](AsBuiltSpec& a) {
    a.parts = {PartDeviation{5, Vec3::Zero(), Vec3::Zero(), false},
               PartDeviation{5, Vec3::Zero(), Vec3::Zero(), true}};
  });
  add("box_inverted",
      "scene.json: as_built extra box 0: min_m 0.4 is not below max_m 0.3 on axis y",
      [](AsBuiltSpec& a) {
        a.extra = {ExtraBox{Vec3(0, 0.4, 0), Vec3(1, 0.3, 1)}};
      });
  add("box_empty", "scene.json: as_built extra box 0: min_m 1 is not below max_m 1 on axis z",
      [](AsBuiltSpec& a) {
        a.extra = {ExtraBox{Vec3(0, 0, 1), Vec3(1, 1, 1)}};
      });
  add("box_nan", "scene.json: as_built extra box 0: min_m (0, 0, 0) and max_m (1, nan, 1)",
      [](AsBuiltSpec& a) {
        a.extra = {ExtraBox{Vec3(0, 0, 0), Vec3(1, std::nan(""), 1)}};
      });
  for (const Case& c : cases) {
    EXPECT_THAT(ValidateError(c.spec), testing::HasSubstr(c.expected)) << c.tag;
  }
}

// Scene::Validate (and so SaveScene) checks both blocks and names the scene.
TEST(Scene, ValidateChecksTheAsBuiltAndTheModelTolerance) {
  Scene s = LoadScene(test::DatasetPath("mockup/scene.json"));
  s.as_built.part_shift_sigma_m = -1;
  try {
    s.Validate();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr(s.source + ": as_built part_shift_sigma_m -1"));
  }
  s.as_built = AsBuiltSpec{};
  s.model_tolerance.part_rotation_sigma_rad = 0.6;
  try {
    s.Validate();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr(s.source + ": model_tolerance: part_rotation_deg"));
  }
}

}  // namespace
}  // namespace verge::simulation
