#include "verge/localization/robot_config.hpp"

#include <cmath>

#include "verge/common/camera.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {

namespace {

using measurement::HeadGeometry;
using measurement::HeadSpec;
using measurement::JointVector;

// The simulated world's fields of a scene file (docs/formats.md "Scene file"): a robot
// reader skips them by name, so that a scene is also a robot file; any other key is unknown.
const std::vector<std::string> kSceneRootKeys = {"render", "seed", "robot_pose", "as_built"};
const std::vector<std::string> kSceneHeadKeys = {"joint_zero_deg"};
const std::vector<std::string> kSceneSpecKeys = {"settle_time_s", "hard_stop_margin_deg",
                                                 "seek_velocity_fraction"};
const std::vector<std::string> kSceneCameraKeys = {"left", "right"};

void RejectUnknown(const JsonReader& r, std::vector<std::string> known,
                   const std::vector<std::string>& scene_only) {
  known.insert(known.end(), scene_only.begin(), scene_only.end());
  r.RejectUnknownKeys(known);
}

JointVector Joints(const JsonReader& r, const std::string& key, double scale) {
  const auto v = r.Numbers(key, 4);
  return JointVector(v[0], v[1], v[2], v[3]) * scale;
}

cad::LengthUnit ReadUnit(const JsonReader& r) {
  const std::string unit = r.String("unit", "m");
  if (unit == "m") return cad::LengthUnit::kMetre;
  if (unit == "cm") return cad::LengthUnit::kCentimetre;
  if (unit == "mm") return cad::LengthUnit::kMillimetre;
  r.Fail("unit", "must be \"m\", \"cm\" or \"mm\", not \"" + unit + "\"");
}

CameraIntrinsics ReadCamera(const JsonReader& r, const std::string& key) {
  if (!r.Has(key)) r.Fail(key, "missing field");
  const Json& v = r.json().at(key);
  if (v.is_string()) {
    const std::string path = ResolveRelativePath(v.get<std::string>(), r.source());
    try {
      return ReadCameraYaml(path);
    } catch (const Error& e) {
      r.Fail(key, std::string("cannot read camera file: ") + e.what());
    }
  }
  if (!v.is_object()) r.Fail(key, "must be a camera YAML file name or an inline camera object");
  const JsonReader c = r.Object(key);
  c.RejectUnknownKeys({"width", "height", "fx", "fy", "cx", "cy", "distortion"});
  CameraIntrinsics cam;
  cam.width = c.Integer("width");
  cam.height = c.Integer("height");
  cam.fx = c.Number("fx");
  cam.fy = c.Number("fy", cam.fx);
  cam.cx = c.Number("cx", 0.5 * (cam.width - 1));
  cam.cy = c.Number("cy", 0.5 * (cam.height - 1));
  if (c.Has("distortion")) {
    const auto d = c.Numbers("distortion", 5);
    for (int i = 0; i < 5; ++i) cam.distortion[i] = d[i];
  }
  try {
    cam.Validate("camera");
  } catch (const Error& e) {
    r.Fail(key, e.what());
  }
  return cam;
}

// Table 1 of the spec (the mechanics of a simulated head are the scene's).
void ReadSpec(const JsonReader& r, HeadSpec* spec) {
  RejectUnknown(r,
                {"resolution_deg", "min_deg", "max_deg", "max_velocity_deg_s",
                 "max_acceleration_deg_s2", "frame_time_s"},
                kSceneSpecKeys);
  const double d = DegToRad(1.0);
  auto positive = [&](const char* key, const JointVector& v) {
    if (!(v.minCoeff() > 0)) r.Fail(key, "must be positive");
  };
  if (r.Has("resolution_deg")) {
    spec->resolution_rad = Joints(r, "resolution_deg", d);
    positive("resolution_deg", spec->resolution_rad);
  }
  if (r.Has("min_deg")) spec->min_rad = Joints(r, "min_deg", d);
  if (r.Has("max_deg")) spec->max_rad = Joints(r, "max_deg", d);
  if (!((spec->max_rad - spec->min_rad).minCoeff() > 0)) r.Fail("max_deg", "must exceed min_deg");
  if (r.Has("max_velocity_deg_s")) {
    spec->max_velocity = Joints(r, "max_velocity_deg_s", d);
    positive("max_velocity_deg_s", spec->max_velocity);
  }
  if (r.Has("max_acceleration_deg_s2")) {
    spec->max_acceleration = Joints(r, "max_acceleration_deg_s2", d);
    positive("max_acceleration_deg_s2", spec->max_acceleration);
  }
  spec->frame_time_s = r.Number("frame_time_s", spec->frame_time_s);
  if (!(spec->frame_time_s >= 0)) r.Fail("frame_time_s", "must be >= 0");
}

// The nominal head geometry, robot_T_head and the spec.
void ReadHead(const JsonReader& head, RobotConfig* robot) {
  RejectUnknown(head,
                {"baseline_m", "tilt_axis_height_m", "camera_forward_m", "camera_up_m",
                 "robot_T_head", "spec"},
                kSceneHeadKeys);
  HeadGeometry& g = robot->nominal.geometry;
  g.baseline_m = head.Number("baseline_m", g.baseline_m);
  if (!(g.baseline_m > 0.01 && g.baseline_m < 2.0))
    head.Fail("baseline_m", "must be in (0.01, 2) m");
  g.tilt_axis_height_m = head.Number("tilt_axis_height_m", g.tilt_axis_height_m);
  g.camera_forward_m = head.Number("camera_forward_m", g.camera_forward_m);
  g.camera_up_m = head.Number("camera_up_m", g.camera_up_m);
  for (const char* key : {"tilt_axis_height_m", "camera_forward_m", "camera_up_m"}) {
    if (std::abs(head.Number(key, 0.0)) > 1.0) head.Fail(key, "must be within +-1 m");
  }
  robot->nominal.robot_T_head = head.Pose("robot_T_head", Pose3::Identity());
  if (!AllFinite(robot->nominal.robot_T_head.matrix())) head.Fail("robot_T_head", "not finite");
  if (head.Has("spec")) ReadSpec(head.Object("spec"), &robot->spec);
}

// The nominal cameras: one for both sides or one per side.
void ReadNominalCameras(const JsonReader& cams, measurement::HeadCalibration* nominal) {
  RejectUnknown(cams, {"nominal", "nominal_left", "nominal_right"}, kSceneCameraKeys);
  if (cams.Has("nominal")) {
    if (cams.Has("nominal_left") || cams.Has("nominal_right")) {
      cams.Fail("nominal", "give either nominal or nominal_left and nominal_right");
    }
    nominal->left = nominal->right = ReadCamera(cams, "nominal");
  } else {
    nominal->left = ReadCamera(cams, "nominal_left");
    nominal->right = ReadCamera(cams, "nominal_right");
  }
}

// How far the structure may stand from its CAD model (ModelTolerance; degrees in the file).
ModelTolerance ReadModelTolerance(const JsonReader& r) {
  r.RejectUnknownKeys({"part_shift_m", "part_rotation_deg"});
  ModelTolerance t;
  t.part_shift_sigma_m = r.Number("part_shift_m", 0.0);
  if (!(t.part_shift_sigma_m >= 0 && t.part_shift_sigma_m <= ModelTolerance::kMaxShiftSigmaM)) {
    r.Fail("part_shift_m", "must be in [0, 1] m");
  }
  t.part_rotation_sigma_rad = DegToRad(r.Number("part_rotation_deg", 0.0));
  if (!(t.part_rotation_sigma_rad >= 0 &&
        t.part_rotation_sigma_rad <= ModelTolerance::kMaxRotationSigmaRad)) {
    r.Fail("part_rotation_deg", "must be in [0, 0.5] rad ([0, 28.6] deg)");
  }
  return t;
}

}  // namespace

void ModelTolerance::Validate() const {
  VERGE_THROW_IF(!(std::isfinite(part_shift_sigma_m) && part_shift_sigma_m >= 0 &&
                   part_shift_sigma_m <= ModelTolerance::kMaxShiftSigmaM),
                 "model_tolerance: part_shift_m " << part_shift_sigma_m << " must be in [0, 1] m");
  VERGE_THROW_IF(!(std::isfinite(part_rotation_sigma_rad) && part_rotation_sigma_rad >= 0 &&
                   part_rotation_sigma_rad <= ModelTolerance::kMaxRotationSigmaRad),
                 "model_tolerance: part_rotation_deg "
                     << RadToDeg(part_rotation_sigma_rad)
                     << " must be in [0, 0.5] rad ([0, 28.6] deg)");
}

RobotConfig LoadRobotConfig(const std::string& path) {
  const Json json = ReadJsonFile(path);
  const JsonReader root(json, path);
  RejectUnknown(
      root, {"model", "unit", "head", "cameras", "centring_noise_px", "model_tolerance", "comment"},
      kSceneRootKeys);
  RobotConfig robot;
  robot.source = path;
  robot.model_path = ResolveRelativePath(root.String("model"), path);
  robot.unit = ReadUnit(root);
  ReadHead(root.Object("head"), &robot);
  ReadNominalCameras(root.Object("cameras"), &robot.nominal);
  robot.centring_noise_px = root.Number("centring_noise_px", robot.centring_noise_px);
  if (!(robot.centring_noise_px >= 0 && robot.centring_noise_px < 100)) {
    root.Fail("centring_noise_px", "must be in [0, 100)");
  }
  if (root.Has("model_tolerance")) {
    robot.model_tolerance = ReadModelTolerance(root.Object("model_tolerance"));
  }
  return robot;
}

}  // namespace verge::localization
