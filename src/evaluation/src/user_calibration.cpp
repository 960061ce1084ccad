#include "verge/evaluation/user_calibration.hpp"

namespace verge::evaluation {

UserCalibration CalibrateAsUser(simulation::SimulationRig& rig, const simulation::Scene& scene,
                                const UserCalibrationOptions& options) {
  UserCalibration out;
  out.cameras = rig.CalibrateCameras(scene.nominal, Vec2::Zero(), options.camera_seed);
  out.intrinsics = scene.nominal;
  out.cameras_ok = out.cameras.left.ok && out.cameras.right.ok;
  if (out.cameras_ok) {
    out.intrinsics.left = out.cameras.left.intrinsics;
    out.intrinsics.right = out.cameras.right.intrinsics;
  } else {
    out.message = "camera calibration: " + out.cameras.message;
    options.logger.Warning(out.message + "; nominal intrinsics");
  }
  if (options.stereo_baseline && out.cameras.ok)
    out.intrinsics.geometry.baseline_m = out.cameras.stereo.right_T_left.translation().norm();
  out.head = options.calibrate_mounts
                 ? rig.CalibrateHead(out.intrinsics, options.vergence, options.mounts)
                 : rig.CalibrateHead(out.intrinsics, options.vergence);
  if (!out.head.ok) {
    if (out.message.empty()) out.message = out.head.BriefReport();
    options.logger.Warning("head calibration failed: " + out.head.BriefReport());
    out.calibrated = out.intrinsics;
    return out;
  }
  out.calibrated = out.head.calibrated;
  out.ok = out.cameras_ok;
  return out;
}

}  // namespace verge::evaluation
