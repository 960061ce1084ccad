#include "verge/simulation/scene.hpp"

#include <cmath>
#include <filesystem>

#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/robot_config.hpp"

namespace verge::simulation {

using measurement::HeadCalibration;
using measurement::HeadGeometry;
using measurement::HeadSpec;
using measurement::JointVector;

void CameraImperfection::Validate(const std::string& what) const {
  VERGE_THROW_IF(!AllFinite(mount_ypr_deg) || mount_ypr_deg.cwiseAbs().maxCoeff() > 20.0,
                 what << ": mount_ypr_deg must be finite and within +-20 deg");
  VERGE_THROW_IF(!AllFinite(mount_offset_m) || mount_offset_m.cwiseAbs().maxCoeff() > 0.1,
                 what << ": mount_offset_m must be finite and within +-0.1 m");
  VERGE_THROW_IF(!(focal_scale > 0.5 && focal_scale < 2.0),
                 what << ": focal_scale " << focal_scale << " is not in (0.5, 2)");
  VERGE_THROW_IF(!AllFinite(principal_offset_px), what << ": principal_offset_px is not finite");
  for (double d : distortion) {
    VERGE_THROW_IF(!std::isfinite(d) || std::abs(d) > 10.0,
                   what << ": distortion coefficient " << d << " is not in [-10, 10]");
  }
}

void HeadMechanics::Validate(const std::string& what) const {
  VERGE_THROW_IF(!(settle_time_s >= 0 && settle_time_s < 10),
                 what << ": settle_time_s must be in [0, 10)");
  VERGE_THROW_IF(!(hard_stop_margin_rad > 0 && hard_stop_margin_rad < 1.0),
                 what << ": hard_stop_margin_deg must be in (0, 57)");
  VERGE_THROW_IF(!(seek_velocity_fraction > 0 && seek_velocity_fraction <= 1.0),
                 what << ": seek_velocity_fraction must be in (0, 1]");
}

CameraIntrinsics TrueIntrinsics(const CameraIntrinsics& nominal, const CameraImperfection& imp) {
  CameraIntrinsics c = nominal;
  c.fx *= imp.focal_scale;
  c.fy *= imp.focal_scale;
  c.cx += imp.principal_offset_px.x();
  c.cy += imp.principal_offset_px.y();
  c.distortion = imp.distortion;
  return c;
}

HeadCalibration TrueCalibration(const HeadCalibration& nominal, const CameraImperfection& left,
                                const CameraImperfection& right, const JointVector& joint_zero) {
  HeadCalibration t = nominal;
  const auto rad = [](const Vec3& deg) {
    return Vec3(DegToRad(deg.x()), DegToRad(deg.y()), DegToRad(deg.z()));
  };
  t.geometry.left_mount_ypr = nominal.geometry.left_mount_ypr + rad(left.mount_ypr_deg);
  t.geometry.right_mount_ypr = nominal.geometry.right_mount_ypr + rad(right.mount_ypr_deg);
  t.geometry.left_mount_offset_m = nominal.geometry.left_mount_offset_m + left.mount_offset_m;
  t.geometry.right_mount_offset_m = nominal.geometry.right_mount_offset_m + right.mount_offset_m;
  t.geometry.joint_zero = nominal.geometry.joint_zero + joint_zero;
  t.left = TrueIntrinsics(nominal.left, left);
  t.right = TrueIntrinsics(nominal.right, right);
  return t;
}

void Scene::UpdateTruth() { truth = TrueCalibration(nominal, left, right, joint_zero); }

Scene Scene::WithImperfections(const CameraImperfection& l, const CameraImperfection& r,
                               const JointVector& zero) const {
  Scene s = *this;
  s.left = l;
  s.right = r;
  s.joint_zero = zero;
  s.UpdateTruth();
  s.Validate();
  return s;
}

void Scene::Validate() const {
  const std::string what = source.empty() ? std::string("scene") : source;
  left.Validate(what + ": left camera imperfection");
  right.Validate(what + ": right camera imperfection");
  mechanics.Validate(what + ": head mechanics");
  render.Validate();
  nominal.left.Validate(what + ": nominal left camera");
  nominal.right.Validate(what + ": nominal right camera");
  truth.left.Validate(what + ": true left camera");
  truth.right.Validate(what + ": true right camera");
  VERGE_THROW_IF(!(nominal.geometry.baseline_m > 0.01 && nominal.geometry.baseline_m < 2.0),
                 what << ": head baseline_m must be in (0.01, 2)");
  VERGE_THROW_IF(!AllFinite(joint_zero) || joint_zero.cwiseAbs().maxCoeff() > DegToRad(10),
                 what << ": joint_zero_deg must be finite and within +-10 deg");
  for (int j = 0; j < 4; ++j) {
    VERGE_THROW_IF(!(spec.resolution_rad[j] > 0 && spec.max_velocity[j] > 0 &&
                     spec.max_acceleration[j] > 0 && spec.min_rad[j] < spec.max_rad[j]),
                   what << ": head spec of joint " << j
                        << " needs positive resolution, velocity, acceleration and min < max");
  }
  VERGE_THROW_IF(!(spec.frame_time_s >= 0), what << ": frame_time_s must be >= 0");
  VERGE_THROW_IF(!(centring_noise_px >= 0 && centring_noise_px < 100),
                 what << ": centring_noise_px must be in [0, 100)");
  VERGE_THROW_IF(!AllFinite(world_T_robot.matrix()) || !AllFinite(nominal.robot_T_head.matrix()),
                 what << ": poses must be finite");
  try {
    model_tolerance.Validate();
  } catch (const Error& e) {
    throw Error(what, e.what());
  }
  as_built.Validate(what);
}

namespace {

JointVector Joints(const JsonReader& r, const std::string& key, double scale) {
  const auto v = r.Numbers(key, 4);
  return JointVector(v[0], v[1], v[2], v[3]) * scale;
}

CameraImperfection ReadImperfection(const JsonReader& r) {
  r.RejectUnknownKeys(
      {"mount_ypr_deg", "mount_offset_m", "focal_scale", "principal_offset_px", "distortion"});
  CameraImperfection imp;
  imp.mount_ypr_deg = r.Vector3("mount_ypr_deg", Vec3::Zero());
  imp.mount_offset_m = r.Vector3("mount_offset_m", Vec3::Zero());
  imp.focal_scale = r.Number("focal_scale", 1.0);
  if (!(imp.focal_scale > 0.5 && imp.focal_scale < 2.0))
    r.Fail("focal_scale", "must be in (0.5, 2)");
  if (r.Has("principal_offset_px")) {
    const auto p = r.Numbers("principal_offset_px", 2);
    imp.principal_offset_px = Vec2(p[0], p[1]);
  }
  if (r.Has("distortion")) {
    const auto d = r.Numbers("distortion", 5);
    for (int i = 0; i < 5; ++i) imp.distortion[i] = d[i];
    for (int i = 0; i < 5; ++i) {
      if (std::abs(d[i]) > 10.0) r.Fail("distortion", "coefficients must be within +-10");
    }
  }
  if (imp.mount_ypr_deg.cwiseAbs().maxCoeff() > 20.0) {
    r.Fail("mount_ypr_deg", "must be within +-20 deg");
  }
  if (imp.mount_offset_m.cwiseAbs().maxCoeff() > 0.1) {
    r.Fail("mount_offset_m", "must be within +-0.1 m");
  }
  return imp;
}

RenderOptions ReadRender(const JsonReader& r) {
  r.RejectUnknownKeys({"supersample", "image_noise_sigma", "blur_sigma_px", "background", "albedo",
                       "ambient", "lamp", "specular", "shininess", "fill", "fill_direction",
                       "lamp_reference_distance_m", "near_m", "target_white", "target_black"});
  RenderOptions o;
  o.supersample = r.Integer("supersample", o.supersample);
  o.image_noise_sigma = r.Number("image_noise_sigma", o.image_noise_sigma);
  o.blur_sigma_px = r.Number("blur_sigma_px", o.blur_sigma_px);
  o.background = r.Number("background", o.background);
  o.albedo = r.Number("albedo", o.albedo);
  o.ambient = r.Number("ambient", o.ambient);
  o.lamp = r.Number("lamp", o.lamp);
  o.specular = r.Number("specular", o.specular);
  o.shininess = r.Number("shininess", o.shininess);
  o.fill = r.Number("fill", o.fill);
  o.fill_direction_world = r.Vector3("fill_direction", o.fill_direction_world);
  o.lamp_reference_distance_m = r.Number("lamp_reference_distance_m", o.lamp_reference_distance_m);
  o.near_m = r.Number("near_m", o.near_m);
  o.target_white = r.Number("target_white", o.target_white);
  o.target_black = r.Number("target_black", o.target_black);
  try {
    o.Validate();
  } catch (const Error& e) {
    // RenderOptions names "render.<option>"; put it in the file's terms.
    std::string m = e.what();
    if (m.rfind("render.", 0) == 0) m = "/render/" + m.substr(7);
    throw Error(r.source(), m);
  }
  return o;
}

// The simulated head's mechanics beyond Table 1 (head.spec's other keys are the robot's).
void ReadMechanics(const JsonReader& r, HeadMechanics* mech) {
  mech->settle_time_s = r.Number("settle_time_s", mech->settle_time_s);
  if (!(mech->settle_time_s >= 0 && mech->settle_time_s < 10))
    r.Fail("settle_time_s", "must be in [0, 10)");
  mech->hard_stop_margin_rad =
      DegToRad(r.Number("hard_stop_margin_deg", RadToDeg(mech->hard_stop_margin_rad)));
  if (!(mech->hard_stop_margin_rad > 0 && mech->hard_stop_margin_rad < 1.0)) {
    r.Fail("hard_stop_margin_deg", "must be in (0, 57)");
  }
  mech->seek_velocity_fraction = r.Number("seek_velocity_fraction", mech->seek_velocity_fraction);
  if (!(mech->seek_velocity_fraction > 0 && mech->seek_velocity_fraction <= 1)) {
    r.Fail("seek_velocity_fraction", "must be in (0, 1]");
  }
}

// The simulated world's departure from the CAD model (AsBuiltSpec; degrees in the file).
AsBuiltSpec ReadAsBuilt(const JsonReader& r) {
  r.RejectUnknownKeys({"part_shift_sigma_m", "part_rotation_sigma_deg", "seed", "parts", "extra"});
  AsBuiltSpec a;
  a.part_shift_sigma_m = r.Number("part_shift_sigma_m", 0.0);
  if (!(a.part_shift_sigma_m >= 0 && a.part_shift_sigma_m <= AsBuiltSpec::kMaxShiftSigmaM)) {
    r.Fail("part_shift_sigma_m", "must be in [0, 0.5] m");
  }
  a.part_rotation_sigma_rad = DegToRad(r.Number("part_rotation_sigma_deg", 0.0));
  if (!(a.part_rotation_sigma_rad >= 0 &&
        a.part_rotation_sigma_rad <= AsBuiltSpec::kMaxRotationSigmaRad)) {
    r.Fail("part_rotation_sigma_deg", "must be in [0, 0.5] rad ([0, 28.6] deg)");
  }
  if (r.Has("seed")) {
    const Json& s = r.json().at("seed");
    if (!s.is_number_unsigned()) r.Fail("seed", "must be a non-negative integer");
    a.seed = s.get<std::uint64_t>();
  }
  const auto element = [&](const std::string& key, size_t i) {
    return JsonReader(r.Array(key)[i], r.source(), r.PathOf(key) + "/" + std::to_string(i));
  };
  if (r.Has("parts")) {
    const size_t n = r.Array("parts").size();
    for (size_t i = 0; i < n; ++i) {
      const JsonReader p = element("parts", i);
      p.RejectUnknownKeys({"part", "shift_m", "rotation_deg", "missing"});
      PartDeviation d;
      d.part = p.Integer("part");
      if (d.part < 0) p.Fail("part", "must be a part id >= 0, not " + std::to_string(d.part));
      for (size_t k = 0; k < a.parts.size(); ++k) {
        if (a.parts[k].part == d.part) {
          p.Fail("part", "part " + std::to_string(d.part) + " is listed twice (also " +
                             r.PathOf("parts") + "/" + std::to_string(k) + ")");
        }
      }
      d.shift_m = p.Vector3("shift_m", Vec3::Zero());
      d.rotation_rad = p.Vector3("rotation_deg", Vec3::Zero()) * DegToRad(1.0);
      d.missing = p.Bool("missing", false);
      a.parts.push_back(d);
    }
  }
  if (r.Has("extra")) {
    const size_t n = r.Array("extra").size();
    for (size_t i = 0; i < n; ++i) {
      const JsonReader b = element("extra", i);
      b.RejectUnknownKeys({"min_m", "max_m"});
      ExtraBox box;
      box.min_m = b.Vector3("min_m");
      box.max_m = b.Vector3("max_m");
      if (!(box.min_m.array() < box.max_m.array()).all()) {
        b.Fail("max_m", "must exceed min_m on every axis");
      }
      a.extra.push_back(box);
    }
  }
  return a;
}

// The simulated world's fields: imperfections, joint zeros, mechanics, rendering, seed, the
// default robot pose and the as-built structure. The robot reader has checked every key and
// the robot half.
void ReadSimulatedWorld(const JsonReader& root, Scene* scene) {
  const JsonReader head = root.Object("head");
  if (head.Has("joint_zero_deg")) {
    scene->joint_zero = Joints(head, "joint_zero_deg", DegToRad(1.0));
    if (scene->joint_zero.cwiseAbs().maxCoeff() > DegToRad(10)) {
      head.Fail("joint_zero_deg", "must be within +-10 deg");
    }
  }
  if (head.Has("spec")) ReadMechanics(head.Object("spec"), &scene->mechanics);
  const JsonReader cams = root.Object("cameras");
  if (cams.Has("left")) scene->left = ReadImperfection(cams.Object("left"));
  if (cams.Has("right")) scene->right = ReadImperfection(cams.Object("right"));
  if (root.Has("render")) scene->render = ReadRender(root.Object("render"));
  if (root.Has("seed")) {
    const Json& s = root.json().at("seed");
    if (!s.is_number_unsigned()) root.Fail("seed", "must be a non-negative integer");
    scene->seed = s.get<std::uint64_t>();
  }
  scene->world_T_robot = root.Pose("robot_pose", Pose3::Identity());
  if (root.Has("as_built")) scene->as_built = ReadAsBuilt(root.Object("as_built"));
}

}  // namespace

Scene LoadScene(const std::string& path) {
  // The robot half (and the check of every key) is the robot file's reader.
  const localization::RobotConfig robot = localization::LoadRobotConfig(path);
  Scene scene;
  scene.source = path;
  scene.model_path = robot.model_path;
  scene.unit = robot.unit;
  scene.spec = robot.spec;
  scene.nominal = robot.nominal;
  scene.centring_noise_px = robot.centring_noise_px;
  scene.model_tolerance = robot.model_tolerance;
  const Json json = ReadJsonFile(path);
  ReadSimulatedWorld(JsonReader(json, path), &scene);
  scene.UpdateTruth();
  scene.Validate();  // cross-field checks (true cameras); messages name the file
  return scene;
}

namespace {

Json CameraToJson(const CameraIntrinsics& c) {
  return Json{{"width", c.width},
              {"height", c.height},
              {"fx", c.fx},
              {"fy", c.fy},
              {"cx", c.cx},
              {"cy", c.cy},
              {"distortion", std::vector<double>(c.distortion.begin(), c.distortion.end())}};
}

Json ImperfectionToJson(const CameraImperfection& i) {
  return Json{
      {"mount_ypr_deg", {i.mount_ypr_deg.x(), i.mount_ypr_deg.y(), i.mount_ypr_deg.z()}},
      {"mount_offset_m", {i.mount_offset_m.x(), i.mount_offset_m.y(), i.mount_offset_m.z()}},
      {"focal_scale", i.focal_scale},
      {"principal_offset_px", {i.principal_offset_px.x(), i.principal_offset_px.y()}},
      {"distortion", std::vector<double>(i.distortion.begin(), i.distortion.end())}};
}

std::vector<double> Degrees(const JointVector& v) {
  return {RadToDeg(v[0]), RadToDeg(v[1]), RadToDeg(v[2]), RadToDeg(v[3])};
}

Json Metres(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
Json DecimalDegrees(const Vec3& v) {
  return {RadToDecimalDeg(v.x()), RadToDecimalDeg(v.y()), RadToDecimalDeg(v.z())};
}

Json AsBuiltToJson(const AsBuiltSpec& a) {
  Json parts = Json::array();
  for (const PartDeviation& d : a.parts) {
    parts.push_back(Json{{"part", d.part},
                         {"shift_m", Metres(d.shift_m)},
                         {"rotation_deg", DecimalDegrees(d.rotation_rad)},
                         {"missing", d.missing}});
  }
  Json extra = Json::array();
  for (const ExtraBox& b : a.extra) {
    extra.push_back(Json{{"min_m", Metres(b.min_m)}, {"max_m", Metres(b.max_m)}});
  }
  return Json{{"part_shift_sigma_m", a.part_shift_sigma_m},
              {"part_rotation_sigma_deg", RadToDecimalDeg(a.part_rotation_sigma_rad)},
              {"seed", a.seed},
              {"parts", parts},
              {"extra", extra}};
}

}  // namespace

void SaveScene(const std::string& path, const Scene& scene) {
  scene.Validate();
  namespace fs = std::filesystem;
  std::string model = scene.model_path;
  if (!model.empty()) {
    std::error_code ec;
    const fs::path dir = fs::absolute(fs::path(path), ec).parent_path();
    const fs::path rel = fs::relative(fs::absolute(model, ec), dir, ec);
    if (!ec && !rel.empty()) model = rel.string();
  }
  const char* unit = scene.unit == cad::LengthUnit::kMillimetre   ? "mm"
                     : scene.unit == cad::LengthUnit::kCentimetre ? "cm"
                                                                  : "m";
  const HeadGeometry& g = scene.nominal.geometry;
  const RenderOptions& o = scene.render;
  Json j;
  j["model"] = model;
  j["unit"] = unit;
  j["head"] =
      Json{{"baseline_m", g.baseline_m},
           {"tilt_axis_height_m", g.tilt_axis_height_m},
           {"camera_forward_m", g.camera_forward_m},
           {"camera_up_m", g.camera_up_m},
           {"robot_T_head", PoseToJson(scene.nominal.robot_T_head)},
           {"joint_zero_deg", Degrees(scene.joint_zero)},
           {"spec", Json{{"resolution_deg", Degrees(scene.spec.resolution_rad)},
                         {"min_deg", Degrees(scene.spec.min_rad)},
                         {"max_deg", Degrees(scene.spec.max_rad)},
                         {"max_velocity_deg_s", Degrees(scene.spec.max_velocity)},
                         {"max_acceleration_deg_s2", Degrees(scene.spec.max_acceleration)},
                         {"frame_time_s", scene.spec.frame_time_s},
                         {"settle_time_s", scene.mechanics.settle_time_s},
                         {"hard_stop_margin_deg", RadToDeg(scene.mechanics.hard_stop_margin_rad)},
                         {"seek_velocity_fraction", scene.mechanics.seek_velocity_fraction}}}};
  j["cameras"] = Json{{"nominal_left", CameraToJson(scene.nominal.left)},
                      {"nominal_right", CameraToJson(scene.nominal.right)},
                      {"left", ImperfectionToJson(scene.left)},
                      {"right", ImperfectionToJson(scene.right)}};
  j["render"] =
      Json{{"supersample", o.supersample},
           {"image_noise_sigma", o.image_noise_sigma},
           {"blur_sigma_px", o.blur_sigma_px},
           {"background", o.background},
           {"albedo", o.albedo},
           {"ambient", o.ambient},
           {"lamp", o.lamp},
           {"specular", o.specular},
           {"shininess", o.shininess},
           {"fill", o.fill},
           {"fill_direction",
            {o.fill_direction_world.x(), o.fill_direction_world.y(), o.fill_direction_world.z()}},
           {"lamp_reference_distance_m", o.lamp_reference_distance_m},
           {"near_m", o.near_m},
           {"target_white", o.target_white},
           {"target_black", o.target_black}};
  j["centring_noise_px"] = scene.centring_noise_px;
  if (!scene.model_tolerance.exact()) {
    j["model_tolerance"] =
        Json{{"part_shift_m", scene.model_tolerance.part_shift_sigma_m},
             {"part_rotation_deg", RadToDecimalDeg(scene.model_tolerance.part_rotation_sigma_rad)}};
  }
  j["seed"] = scene.seed;
  j["robot_pose"] = PoseToJson(scene.world_T_robot);
  if (!scene.as_built.exact() || scene.as_built.seed != 1) {
    j["as_built"] = AsBuiltToJson(scene.as_built);
  }
  WriteJsonFile(path, j);
}

}  // namespace verge::simulation
