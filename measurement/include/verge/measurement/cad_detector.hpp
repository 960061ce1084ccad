// The verging loop's detector on real (or rendered) images: the CAD model predicts the
// junction's branches and the lines in the window from the camera pose the software
// believes (world_T_head estimate + head kinematics at the encoders), and the junction
// tracker (junction_tracker.hpp) finds it in a window around the loop's tracked pixel.
#pragma once

#include <memory>

#include "verge/cad/model.hpp"
#include "verge/measurement/junction_tracker.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::measurement {

class CadJunctionDetector : public JunctionDetector {
 public:
  // `believed`: the calibration the loop uses (cameras for the prediction); world_T_head:
  // the current estimate of the head in the world (CAD) frame.
  CadJunctionDetector(std::shared_ptr<const cad::Model> model, int junction_id,
                      const Pose3& world_T_head, const HeadCalibration& believed,
                      JunctionTrackerOptions tracker = {}, cad::ViewOptions view = {});
  PixelDetection Detect(const StereoFrame& frame, Side side, const Vec2& predicted_pixel,
                        const JointVector& q_true) override;
  // The last tracker output per camera (for reports and overlays).
  const JunctionDetection& last(Side side) const { return last_[static_cast<int>(side)]; }

 private:
  std::shared_ptr<const cad::Model> model_;
  int junction_id_;
  Pose3 world_T_head_;
  HeadCalibration believed_;
  HeadKinematics kinematics_;
  JunctionTrackerOptions tracker_;
  cad::ViewOptions view_;
  JunctionDetection last_[2];
};

}  // namespace verge::measurement
