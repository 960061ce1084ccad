#include "verge/measurement/parallel_shot.hpp"

#include <cmath>

namespace verge::measurement {

ParallelShot ShootParallelStereo(HeadDriver& head, JunctionDetector& detector,
                                 const HeadCalibration& believed, const Vec3& p_in_head,
                                 const Vec2& vergence_encoders) {
  return ShootParallelStereo(
      head, [&detector]() -> JunctionDetector& { return detector; }, believed, p_in_head,
      vergence_encoders);
}

ParallelShot ShootParallelStereo(HeadDriver& head, const DetectorForFrame& make_detector,
                                 const HeadCalibration& believed, const Vec3& p_in_head,
                                 const Vec2& vergence_encoders) {
  ParallelShot shot;
  const HeadKinematics k(believed.geometry);
  const auto q = k.InverseFixate(p_in_head);
  if (!q) {
    shot.status = ParallelShotStatus::kUnreachable;
    return shot;
  }
  const HeadSpec& spec = head.spec();
  JointVector target = k.EncoderFromTrue(*q);
  for (int j : {kPan, kTilt}) {
    target[j] = std::round(target[j] / spec.resolution_rad[j]) * spec.resolution_rad[j];
  }
  target[kVergeLeft] = vergence_encoders[0];
  target[kVergeRight] = vergence_encoders[1];
  shot.head_status = head.MoveTo(target);
  if (shot.head_status != HeadStatus::kOk) {
    shot.status = ParallelShotStatus::kMoveFailed;
    return shot;
  }
  StereoFrame frame;
  shot.head_status = head.Grab(&frame);
  if (shot.head_status != HeadStatus::kOk) {
    shot.status = ParallelShotStatus::kGrabFailed;
    return shot;
  }
  shot.encoders = frame.encoders;
  JunctionDetector& detector = make_detector();
  const JointVector q_believed = k.TrueFromEncoder(frame.encoders);
  for (Side side : {Side::kLeft, Side::kRight}) {
    const CameraIntrinsics& cam = side == Side::kLeft ? believed.left : believed.right;
    const auto predicted = cam.Project(k.HeadTCamera(q_believed, side).inverse() * p_in_head);
    if (!predicted || !cam.InImage(*predicted)) {
      shot.status = ParallelShotStatus::kOutsideImage;
      shot.failed_side = side;
      return shot;
    }
    const PixelDetection d = detector.Detect(frame, side, *predicted, q_believed);
    if (!d.found) {
      shot.status = ParallelShotStatus::kNotFound;
      shot.failed_side = side;
      shot.reason = d.reason;
      return shot;
    }
    (side == Side::kLeft ? shot.pixel_left : shot.pixel_right) = d.pixel;
    (side == Side::kLeft ? shot.sigma_px_left : shot.sigma_px_right) = d.sigma_px;
  }
  shot.status = ParallelShotStatus::kOk;
  return shot;
}

}  // namespace verge::measurement
