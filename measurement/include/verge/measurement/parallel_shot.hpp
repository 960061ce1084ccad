// The photogrammetry stereo shot (paper sections I and IV): the head's pan and tilt aimed
// at a predicted point, the vergence joints at the "parallel" setting, one frame grabbed,
// the junction detected in both images. The single home of the shot for the localiser's
// photogrammetry measurer and the simulation rig's studies.
#pragma once

#include <functional>
#include <string>

#include "verge/common/geometry.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::measurement {

enum class ParallelShotStatus {
  kOk = 0,
  kUnreachable,   // no pan/tilt aims the believed kinematics at the point
  kMoveFailed,    // head status in ParallelShot::head_status
  kGrabFailed,    // head status in ParallelShot::head_status
  kOutsideImage,  // the point is predicted behind a camera or outside its image
  kNotFound,      // a detection failed (ParallelShot::failed_side, ::reason)
};

struct ParallelShot {
  ParallelShotStatus status = ParallelShotStatus::kUnreachable;
  HeadStatus head_status = HeadStatus::kOk;
  Side failed_side = Side::kLeft;  // kOutsideImage, kNotFound: the first side that failed
  std::string reason;              // kNotFound: the detector's reason
  JointVector encoders = JointVector::Zero();  // the frame's encoder readings (rad)
  // Distorted pixels of the junction (left, right) and the detections' centring sigmas.
  Vec2 pixel_left = Vec2::Zero();
  Vec2 pixel_right = Vec2::Zero();
  double sigma_px_left = 0.0;
  double sigma_px_right = 0.0;
  bool ok() const { return status == ParallelShotStatus::kOk; }
};

// Moves the head to pan and tilt aimed at p_in_head (metres, head frame; InverseFixate of
// the believed kinematics), rounded to whole encoder counts, with the vergence encoders at
// `vergence_encoders` (rad, as given: the caller's parallel setting); grabs one frame;
// predicts the junction in each camera with `believed` at the frame's encoders and detects
// it, left then right. Stops at the first failure: the move, the grab, a prediction behind
// a camera or outside its image (the detector is not called), a detection.
ParallelShot ShootParallelStereo(HeadDriver& head, JunctionDetector& detector,
                                 const HeadCalibration& believed, const Vec3& p_in_head,
                                 const Vec2& vergence_encoders);
// The same with the detector made for the frame: `make_detector` is called once, after the
// grab succeeds (never when the move or the grab fails).
using DetectorForFrame = std::function<JunctionDetector&()>;
ParallelShot ShootParallelStereo(HeadDriver& head, const DetectorForFrame& make_detector,
                                 const HeadCalibration& believed, const Vec3& p_in_head,
                                 const Vec2& vergence_encoders);

}  // namespace verge::measurement
