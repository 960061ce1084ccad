#include "verge/measurement/cad_detector.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace verge::measurement {

CadJunctionDetector::CadJunctionDetector(std::shared_ptr<const cad::Model> model, int junction_id,
                                         const Pose3& world_T_head, const HeadCalibration& believed,
                                         JunctionTrackerOptions tracker, cad::ViewOptions view)
    : model_(std::move(model)),
      junction_id_(junction_id),
      world_T_head_(world_T_head),
      believed_(believed),
      kinematics_(believed.geometry),
      tracker_(std::move(tracker)),
      view_(view) {
  tracker_.Validate();
  view_.window_half_size_px = tracker_.window_half_size_px;
  view_.Validate();
}

PixelDetection CadJunctionDetector::Detect(const StereoFrame& frame, Side side,
                                           const Vec2& predicted_pixel, const JointVector& q_true) {
  PixelDetection d;
  const CameraIntrinsics& cam = side == Side::kLeft ? believed_.left : believed_.right;
  const Image& image = side == Side::kLeft ? frame.left : frame.right;
  if (image.empty()) {
    d.reason = "no image";
    return d;
  }
  const Pose3 world_T_cam = world_T_head_ * kinematics_.HeadTCamera(q_true, side);
  const cad::ViewResult view = model_->View(cam, world_T_cam, view_);
  const cad::VisibleJunction* vj = nullptr;
  for (const cad::VisibleJunction& j : view.junctions) {
    if (j.junction_id == junction_id_) vj = &j;
  }
  if (vj == nullptr) {
    d.reason = "junction " + std::to_string(junction_id_) + " not visible from the predicted pose";
    return d;
  }
  // The model gives the branches and the line count; the loop's tracking gives the place.
  cad::VisibleJunction tracked = *vj;
  tracked.pixel = predicted_pixel;
  JunctionDetection& det = last_[static_cast<int>(side)];
  det = DetectJunction(image, tracked, tracker_);
  if (!det.found()) {
    d.reason = std::string(JunctionStatusName(det.status)) + ": " + det.reason;
    return d;
  }
  d.found = true;
  d.pixel = det.pixel;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(det.covariance);
  d.sigma_px = std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
  return d;
}

}  // namespace verge::measurement
