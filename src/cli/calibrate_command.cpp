// verge calibrate [SCENE] [--out DIR] [--simulation rendered|synthetic] [--seed S] [--json] [-q]
// Calibrates the simulated head of a scene as a user would calibrate a real one:
//  1. cameras: checkerboard views in front of the head, cv::calibrateCamera per camera and
//     cv::stereoCalibrate (the photogrammetry baseline's "well-calibrated cameras");
//  2. head (paper section II.B): pan/tilt zeros from the hard stops, vergence zeros from the
//     three-crosses plate, with the calibrated intrinsics;
//  3. camera mounts (mount_calibration.hpp, unless --skip-mounts): a checkerboard in front of
//     the head, the head moved through --mount-views settings, bundle adjustment of each
//     camera's vergence zero, mount pitch, roll and optical-centre offset.
// Prints the results beside the scene's truth (stdout) and writes left.yaml, right.yaml
// (OpenCV format), head.json (docs/measurement.md, "Calibrated head file") and
// left_camera_info.yaml, right_camera_info.yaml (ROS camera_info, the stereo extrinsics of
// the head at zero joint angles in the projection matrices) into DIR.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/scene_and_model.hpp"
#include "verge/evaluation/user_calibration.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::cli {

namespace {

using namespace verge::measurement;
using namespace verge::simulation;

// The encoder reading at which each camera's optical axis is parallel to the head's
// forward direction: the joint zero plus the mount yaw (left) or minus it (right), plus the
// yaw-like effect of the principal point error of the intrinsics used (cx offset / f).
double EffectiveVergenceZero(const Scene& scene, const CameraIntrinsics& used, Side side) {
  const bool left = side == Side::kLeft;
  const HeadGeometry& g = scene.truth.geometry;
  const CameraIntrinsics& truth = left ? scene.truth.left : scene.truth.right;
  // A principal point believed dx px to the right of the true one makes the loop centre the
  // target dx px right of the optical axis: the camera is turned by -dx/f towards the left.
  const double dx = used.cx - truth.cx;
  const double turn = std::atan2(dx, truth.fx);
  return left ? g.joint_zero[kVergeLeft] + g.left_mount_ypr.x() - turn
              : g.joint_zero[kVergeRight] - g.right_mount_ypr.x() + turn;
}

// A calibration and the scene's truth it is reported beside (references into both).
struct CalibrationAndTruth {
  const CameraCalibrationSet& cams;
  const HeadCalibrationSummary& head;
  const HeadGeometry& g;  // calibrated
  const HeadGeometry& t;  // true
  // The true vergence zeros against the intrinsics the calibrated head uses (the mount step
  // corrects them), rad.
  double zl, zr;
};

CalibrationAndTruth AgainstTruth(const Scene& scene, const evaluation::UserCalibration& cal) {
  const HeadCalibrationSummary& head = cal.head;
  return {cal.cameras,
          head,
          head.calibrated.geometry,
          scene.truth.geometry,
          EffectiveVergenceZero(scene, head.calibrated.left, Side::kLeft),
          EffectiveVergenceZero(scene, head.calibrated.right, Side::kRight)};
}

// The results beside the truth, as printed by --json (pairs [estimate, truth]).
Json CalibrationJson(const Scene& scene, Observer observer,
                     const evaluation::UserCalibration& cal) {
  const CalibrationAndTruth against = AgainstTruth(scene, cal);
  const auto& [cams, head, g, t, zl, zr] =
      against;  // a lambda captures `against` (C++17: not bindings)
  Json j;
  auto cam_json = [](const CameraIntrinsics& est, const CameraIntrinsics& tru, double rms,
                     int views) {
    Json c;
    c["fx"] = {est.fx, tru.fx};
    c["fy"] = {est.fy, tru.fy};
    c["cx"] = {est.cx, tru.cx};
    c["cy"] = {est.cy, tru.cy};
    c["k1"] = {est.distortion[0], tru.distortion[0]};
    c["k2"] = {est.distortion[1], tru.distortion[1]};
    c["rms_px"] = rms;
    c["views"] = views;
    return c;
  };
  j["observer"] = ObserverName(observer);
  j["left_camera"] =
      cam_json(cams.left.intrinsics, scene.truth.left, cams.left.rms_px, cams.left.views);
  j["right_camera"] =
      cam_json(cams.right.intrinsics, scene.truth.right, cams.right.rms_px, cams.right.views);
  j["stereo_rms_px"] = cams.stereo.rms_px;
  j["stereo_baseline_m"] = cams.stereo.right_T_left.translation().norm();
  j["pan_zero_deg"] = {RadToDeg(g.joint_zero[kPan]), RadToDeg(t.joint_zero[kPan])};
  j["tilt_zero_deg"] = {RadToDeg(g.joint_zero[kTilt]), RadToDeg(t.joint_zero[kTilt])};
  j["verge_left_zero_deg"] = {RadToDeg(g.joint_zero[kVergeLeft]), RadToDeg(zl)};
  j["verge_right_zero_deg"] = {RadToDeg(g.joint_zero[kVergeRight]), RadToDeg(zr)};
  j["cross_distances_m"] = {head.vergence.distance_left_m, head.vergence.distance_right_m};
  j["head_time_s"] = head.head_time_s;
  j["frames"] = head.vergence.frames + head.mounts.frames;
  // The truth as the mount step writes its answer: mount yaw in the vergence zero.
  auto mount_json = [&against](Side side) {
    const bool left = side == Side::kLeft;
    const CameraMountEstimate& e = left ? against.head.mounts.left : against.head.mounts.right;
    const Vec3& ypr = left ? against.t.left_mount_ypr : against.t.right_mount_ypr;
    const Vec3 off = Eigen::AngleAxisd(-ypr.x(), Vec3::UnitZ()) *
                     (left ? against.t.left_mount_offset_m : against.t.right_mount_offset_m);
    Json m;
    m["pitch_deg"] = {RadToDeg(e.pitch_rad), RadToDeg(ypr.y()), RadToDeg(e.sigma_pitch_rad)};
    m["roll_deg"] = {RadToDeg(e.roll_rad), RadToDeg(ypr.z()), RadToDeg(e.sigma_roll_rad)};
    m["offset_mm"] = {
        Json{1e3 * e.offset_m.x(), 1e3 * e.offset_m.y(), 1e3 * e.offset_m.z()},
        Json{1e3 * off.x(), 1e3 * off.y(), 1e3 * off.z()},
        Json{1e3 * e.sigma_offset_m.x(), 1e3 * e.sigma_offset_m.y(), 1e3 * e.sigma_offset_m.z()}};
    m["sigma_zero_deg"] = RadToDeg(e.sigma_zero_rad);
    m["rms_px"] = e.rms_px;
    return m;
  };
  if (head.mounts.ok) {
    j["section_ii_b_zero_deg"] = {RadToDeg(head.calibrated.geometry.joint_zero[kVergeLeft] -
                                           head.mounts.left.zero_change_rad),
                                  RadToDeg(head.calibrated.geometry.joint_zero[kVergeRight] -
                                           head.mounts.right.zero_change_rad)};
    j["left_mount"] = mount_json(Side::kLeft);
    j["right_mount"] = mount_json(Side::kRight);
    j["mount_views"] = head.mounts.views;
    j["corner_sigma_px"] = head.mounts.corner_sigma_px;
  }

  return j;
}

// The results beside the truth as tables; `j` is CalibrationJson's.
void PrintCalibration(const Scene& scene, Observer observer, const evaluation::UserCalibration& cal,
                      const Json& j) {
  const auto& [cams, head, g, t, zl, zr] = AgainstTruth(scene, cal);
  const HeadSpec& spec = scene.spec;
  std::printf("camera calibration (%s, calibrateCamera + stereoCalibrate):\n",
              ObserverName(observer));
  std::printf("  %-6s %10s %10s %10s %10s %9s %9s %8s\n", "camera", "fx", "fy", "cx", "cy", "k1",
              "k2", "rms px");
  for (int s = 0; s < 2; ++s) {
    const CameraCalibrationResult& r = s == 0 ? cams.left : cams.right;
    const CameraIntrinsics& tr = s == 0 ? scene.truth.left : scene.truth.right;
    std::printf("  %-6s %10.2f %10.2f %10.2f %10.2f %9.4f %9.4f %8.3f\n", s == 0 ? "left" : "right",
                r.intrinsics.fx, r.intrinsics.fy, r.intrinsics.cx, r.intrinsics.cy,
                r.intrinsics.distortion[0], r.intrinsics.distortion[1], r.rms_px);
    std::printf("  %-6s %10.2f %10.2f %10.2f %10.2f %9.4f %9.4f\n", "truth", tr.fx, tr.fy, tr.cx,
                tr.cy, tr.distortion[0], tr.distortion[1]);
  }
  std::printf("  stereo: rms %.3f px, baseline %.4f m (%d views)\n", cams.stereo.rms_px,
              cams.stereo.right_T_left.translation().norm(), cams.stereo.views);
  std::printf("head calibration (section II.B%s):\n",
              head.mounts.ok ? ", then the camera mounts" : "");
  std::printf("  %-12s %12s %12s %12s %10s\n", "joint", "estimate", "truth", "error", "counts");
  const char* names[4] = {"pan", "tilt", "verge_left", "verge_right"};
  const double truth_zero[4] = {t.joint_zero[kPan], t.joint_zero[kTilt], zl, zr};
  for (int i = 0; i < 4; ++i) {
    const double err = g.joint_zero[i] - truth_zero[i];
    std::printf("  %-12s %10.4f deg %10.4f deg %10.4f deg %10.1f\n", names[i],
                RadToDeg(g.joint_zero[i]), RadToDeg(truth_zero[i]), RadToDeg(err),
                err / spec.resolution_rad[i]);
  }
  std::printf(
      "  (vergence truth = joint zero +- mount yaw +- principal point error / f: the "
      "setting with the optical axis parallel to the head's forward direction)\n");
  if (head.mounts.ok) {
    std::printf(
        "  section II.B alone: verge_left %.4f deg, verge_right %.4f deg (error "
        "%.4f / %.4f deg)\n",
        RadToDeg(g.joint_zero[kVergeLeft] - head.mounts.left.zero_change_rad),
        RadToDeg(g.joint_zero[kVergeRight] - head.mounts.right.zero_change_rad),
        RadToDeg(g.joint_zero[kVergeLeft] - head.mounts.left.zero_change_rad - zl),
        RadToDeg(g.joint_zero[kVergeRight] - head.mounts.right.zero_change_rad - zr));
    std::printf("camera mounts (%d views, corner sigma %.3f px), estimate / truth / sigma:\n",
                head.mounts.views, head.mounts.corner_sigma_px);
    for (Side side : {Side::kLeft, Side::kRight}) {
      const Json& m = j[side == Side::kLeft ? "left_mount" : "right_mount"];
      const Json& o = m["offset_mm"];
      std::printf(
          "  %-6s pitch %.3f / %.3f / %.3f deg, roll %.3f / %.3f / %.3f deg, "
          "zero sigma %.4f deg, rms %.3f px\n",
          side == Side::kLeft ? "left" : "right", m["pitch_deg"][0].get<double>(),
          m["pitch_deg"][1].get<double>(), m["pitch_deg"][2].get<double>(),
          m["roll_deg"][0].get<double>(), m["roll_deg"][1].get<double>(),
          m["roll_deg"][2].get<double>(), m["sigma_zero_deg"].get<double>(),
          m["rms_px"].get<double>());
      std::printf(
          "         offset (%.2f, %.2f, %.2f) / (%.2f, %.2f, %.2f) / (%.2f, %.2f, "
          "%.2f) mm\n",
          o[0][0].get<double>(), o[0][1].get<double>(), o[0][2].get<double>(),
          o[1][0].get<double>(), o[1][1].get<double>(), o[1][2].get<double>(),
          o[2][0].get<double>(), o[2][1].get<double>(), o[2][2].get<double>());
    }
    for (int k = 0; k < 2; ++k) {
      const CameraIntrinsics& est = k == 0 ? head.calibrated.left : head.calibrated.right;
      const CameraIntrinsics& tru = k == 0 ? scene.truth.left : scene.truth.right;
      std::printf(
          "  %-6s refined principal point (%.2f, %.2f) px, truth (%.2f, %.2f); fx "
          "%.2f, truth %.2f\n",
          k == 0 ? "left" : "right", est.cx, est.cy, tru.cx, tru.cy, est.fx, tru.fx);
    }
    std::printf(
        "  (the pitch truth is the mount's; a principal point error dy shows as a "
        "pitch of dy / f)\n");
  }
  std::printf("  cross distances %.4f / %.4f m; %d frames, %.1f s head time\n",
              head.vergence.distance_left_m, head.vergence.distance_right_m,
              head.vergence.frames + head.mounts.frames, head.head_time_s);
}

}  // namespace

CommandJob SetupCalibrate(CLI::App& sub) {
  struct Args {
    std::string scene;
    std::string out;
    std::string observer = "rendered";
    std::uint64_t seed = 0;
    bool seed_set = false;
    bool json = false;
    bool quiet = false;
    int views = 12;
    int mount_views = 32;
    bool skip_mounts = false;
  };
  auto args = std::make_shared<Args>();
  sub.add_option("scene", args->scene, "Scene file (JSON); default: the bundled mockup scene");
  sub.add_option("--out", args->out,
                 "Output folder for left.yaml, right.yaml, head.json and the ROS "
                 "left_camera_info.yaml, right_camera_info.yaml");
  sub.add_option("--simulation", args->observer,
                 "rendered: images and the image detectors; synthetic: no images, the "
                 "detectors project the truth with the scene's noise")
      ->check(CLI::IsMember({"rendered", "synthetic"}));
  sub.add_option("--seed", args->seed, "Seed (default: the scene's)")
      ->each([args](const std::string&) { args->seed_set = true; });
  sub.add_option("--views", args->views, "Checkerboard views")->check(CLI::Range(3, 200));
  sub.add_option("--mount-views", args->mount_views,
                 "Head settings per board placement of the mount calibration (two placements)")
      ->check(CLI::Range(6, 500));
  sub.add_flag("--skip-mounts", args->skip_mounts,
               "Section II.B only: no mount calibration (the optical centres are taken to lie "
               "on the vergence axes)");
  AddJsonFlag(sub, &args->json, "the results beside the scene's truth");
  AddQuietFlag(sub, &args->quiet);
  return [args]() -> int {
    const std::string scene_path = args->scene.empty() ? DefaultScenePath() : args->scene;
    const Logger log = StderrLogger(args->quiet ? LogLevel::kWarning : LogLevel::kInfo);
    const evaluation::SceneAndModel loaded = evaluation::LoadSceneAndModel(scene_path);
    const Scene& scene = loaded.scene;
    const std::uint64_t seed = args->seed_set ? args->seed : scene.seed;
    RigOptions rig_options;
    rig_options.board_views = args->views;
    const Observer observer =
        args->observer == "rendered" ? Observer::kRendered : Observer::kSynthetic;
    SimulationRig rig(loaded.model, scene, observer, seed, rig_options);

    log.Info("camera calibration: " + std::to_string(args->views) +
             " checkerboard views; head calibration: hard stops and the three-crosses plate");
    if (!args->skip_mounts) {
      log.Info("then the camera mounts: a checkerboard, " + std::to_string(args->mount_views) +
               " head settings");
    }
    // The user's calibration (evaluation/user_calibration.hpp), the baseline from
    // cv::stereoCalibrate (see docs/measurement.md).
    evaluation::UserCalibrationOptions uo;
    uo.camera_seed = DeriveSeed(seed, 11);
    uo.calibrate_mounts = !args->skip_mounts;
    uo.mounts.views = args->mount_views;
    uo.mounts.seed = DeriveSeed(seed, 12);
    uo.mounts.logger = log;
    const evaluation::UserCalibration cal = evaluation::CalibrateAsUser(rig, scene, uo);
    const CameraCalibrationSet& cams = cal.cameras;
    if (!cams.ok) {
      std::fprintf(stderr, "verge calibrate: camera calibration failed: %s\n",
                   cams.message.c_str());
      return 1;
    }
    const HeadCalibrationSummary& head = cal.head;
    if (!head.ok) {
      std::fprintf(stderr, "verge calibrate: %s\n", head.BriefReport().c_str());
      return 1;
    }
    const Json j = CalibrationJson(scene, observer, cal);
    if (args->json) {
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      PrintCalibration(scene, observer, cal, j);
    }
    if (!args->out.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(args->out, ec);
      VERGE_THROW_IF(ec, args->out << ": cannot create the output folder (" << ec.message() << ")");
      // The intrinsics the calibrated head uses (corrected by the mount step).
      WriteCameraYaml(args->out + "/left.yaml", head.calibrated.left);
      WriteCameraYaml(args->out + "/right.yaml", head.calibrated.right);
      WriteHeadCalibration(args->out + "/head.json", head.calibrated, "left.yaml", "right.yaml");
      // ROS camera_info for a stereo pipeline: the cameras at true zero joint angles (pan,
      // tilt and both vergences zero: parallel optical axes, up to the calibrated mounts).
      const HeadKinematics kinematics(head.calibrated.geometry);
      const JointVector zero = JointVector::Zero();
      const Pose3 right_T_left = kinematics.HeadTCamera(zero, Side::kRight).inverse() *
                                 kinematics.HeadTCamera(zero, Side::kLeft);
      WriteStereoCameraInfoYaml(args->out + "/left_camera_info.yaml",
                                args->out + "/right_camera_info.yaml", head.calibrated.left,
                                head.calibrated.right, right_T_left, "verge_head");
      if (!args->quiet)
        std::fprintf(stderr,
                     "verge calibrate: wrote %s/{left.yaml,right.yaml,head.json,"
                     "left_camera_info.yaml,right_camera_info.yaml}\n",
                     args->out.c_str());
    }
    return 0;
  };
}

}  // namespace verge::cli
