// Closed-loop verging (paper section III, Fig. 7): bring a junction to the image centre
// (principal point) of both cameras by dq = M e, then measure it as the point where the
// optical axes meet, (x, y, z) = K(q).
//
// The loop talks to the head through HeadDriver and to the images through a
// JunctionDetector, so that it runs the same way with the simulated head and the CAD
// junction tracker, with a real head, or with geometric fakes in tests.
//
// Units: joint angles in radians (encoder angles on the driver side, true angles inside
// K(q) through the calibration's joint_zero), pixels for image errors.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "verge/common/log.hpp"
#include "verge/common/random.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/observation.hpp"

namespace verge::measurement {

// One camera's detection of the junction under measure.
struct PixelDetection {
  bool found = false;
  Vec2 pixel = Vec2::Zero();  // distorted pixel as the camera sees it
  double sigma_px = 0.1;      // the detector's 1-sigma centring accuracy
  std::string reason;         // why not found
};

// Finds the junction under measure in one image of a stereo frame. `predicted_pixel` is
// where the loop expects it (tracked from the last detection); `q_true` the joint angles
// the loop believes (calibration applied to the frame's encoders), from which a CAD-based
// detector predicts the branch directions.
class JunctionDetector {
 public:
  virtual ~JunctionDetector() = default;
  virtual PixelDetection Detect(const StereoFrame& frame, Side side, const Vec2& predicted_pixel,
                                const JointVector& q_true) = 0;
};

// A simulation tool, not a vision algorithm: "detects" the junction where the TRUE camera
// projects it (given by `truth`, e.g. from a simulated head's ground truth), adds Gaussian
// centring noise of sigma_px and reports it. Isolates the loop and the head from the
// tracker (the ideal tracker of the accuracy limit, docs/method.md).
class SyntheticDetector : public JunctionDetector {
 public:
  using TruthPixel = std::function<std::optional<Vec2>(Side side)>;
  SyntheticDetector(TruthPixel truth, double sigma_px, std::uint64_t seed, int width, int height);
  PixelDetection Detect(const StereoFrame& frame, Side side, const Vec2& predicted_pixel,
                        const JointVector& q_true) override;

 private:
  TruthPixel truth_;
  double sigma_px_;
  Rng rng_;
  int width_, height_;
};

enum class VergenceMode {
  kSymmetric,    // 3 DOF (pan, tilt, q3 = both vergences together), the paper's loop
  kIndependent,  // 4 DOF (pan, tilt, verge_left, verge_right)
};
enum class TableSource {
  kModel,  // M from the head model's image Jacobian (kinematics + nominal intrinsics)
  kProbe,  // M from small probing moves measured in the images (poorly known cameras)
};
const char* VergenceModeName(VergenceMode mode);
const char* TableSourceName(TableSource source);

// The behaviour table: dq = M e, e = (dxl, dyl, dxr, dyr) pixels from the image centre,
// dq in radians for (pan, tilt, verge_left, verge_right). In symmetric mode rows 2 and 3
// are equal.
struct BehaviourTable {
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  Eigen::Matrix4d image_jacobian = Eigen::Matrix4d::Zero();  // d e / d q (px/rad), 4 DOF
  TableSource source = TableSource::kModel;
  VergenceMode mode = VergenceMode::kSymmetric;
};

// d e / d q (px/rad) at true angles q for a point p_in_head, through the kinematics of
// `calibration.geometry` and the intrinsics' focal lengths (undistorted model).
Eigen::Matrix4d ImageJacobian(const HeadCalibration& calibration, const JointVector& q_true,
                              const Vec3& p_in_head);
// M = -pinv(J S) S^T-style: the least-squares correction for the controlled DOF of `mode`
// (S maps the 3 symmetric DOF to the 4 joints); the 4-DOF pseudo-inverse is truncated as
// PseudoInverse does (the weak yl - yr direction is left alone).
Eigen::Matrix4d BehaviourFromJacobian(const Eigen::Matrix4d& image_jacobian, VergenceMode mode);
BehaviourTable ModelBehaviourTable(const HeadCalibration& calibration, const JointVector& q_true,
                                   const Vec3& p_in_head, VergenceMode mode);

struct VergeOptions {
  VergenceMode mode = VergenceMode::kSymmetric;
  TableSource table = TableSource::kModel;
  int max_iterations = 25;
  // Stop when every joint's correction rounds to zero encoder counts (paper: M e == 0).
  // When the centring noise is about one count (0.1 px at f = 800 px is 1 pan count), the
  // paper's test can dither for long: also accept `settle_frames` consecutive detections
  // whose corrections are all within one count (the measurement refines K(q) by the
  // measured residual, so this costs no accuracy). 0 disables it (the paper's test only).
  int settle_frames = 3;
  // The model table is rebuilt at every iteration around K(q) once the axes meet.
  bool update_model_table = true;
  // Probing: each controlled DOF is moved by +-probe_px of predicted image motion (at
  // least one encoder count) around the start position.
  double probe_px = 6.0;
  // Largest correction per iteration (rad) and how much of the window the predicted
  // junction may leave before JUNCTION_NOT_FOUND (fraction of the half window).
  double max_step_rad = 0.2;
  int window_half_size_px = 48;
  // Centring noise of the detector (px, 1 sigma) for the covariance when the detector
  // reports none; and the number of consecutive lost detections tolerated.
  double centring_sigma_px = 0.1;
  int max_lost = 2;
  // Stereo consistency at convergence: the part of the last detection's residual that no
  // 3D point explains (the epipolar part; the symmetric loop cannot null it) must be
  // consistent with the noise, chi2 (1 dof) below max_consistency_chi2 (10.83: 99.9 %),
  // with the centring noise widened by calibration_sigma_px for what the calibration does
  // not know. Beyond it the two cameras locked onto different features: STEREO_MISMATCH.
  // 0 disables the test.
  double max_consistency_chi2 = 10.83;
  double calibration_sigma_px = 0.5;
  int junction_id = -1;  // copied into the observations
  Logger logger;
  void Validate() const;  // throws verge::Error naming the option
};

enum class VergeStatus {
  kConverged = 0,
  kNotConverged,      // max_iterations reached
  kJunctionNotFound,  // the detector lost the junction
  kJointLimit,        // a target was outside the joint range
  kHeadFault,         // the head reported a fault, timeout or no frame
  kNoFixation,        // the point cannot be fixated (too close, behind) or the axes do not meet
  kStereoMismatch,    // converged, but the two detections are not images of one point
};
const char* VergeStatusName(VergeStatus status);

struct VergeSummary {
  VergeStatus status = VergeStatus::kNotConverged;
  int iterations = 0;               // closed-loop corrections (grabs after the first pointing)
  int frames = 0;                   // stereo frames grabbed (probing included)
  double head_time_s = 0.0;         // head time used by this call (motion, settling, frames)
  double final_error_px = 0.0;      // max |e| of the last detection
  Vec4 final_error = Vec4::Zero();  // (dxl, dyl, dxr, dyr) px of the last detection
  JointVector encoders = JointVector::Zero();  // at the measurement
  BehaviourTable table;
  // K(q) with the calibration, in the head frame, and its covariance (m^2) from encoder
  // quantisation (res^2 / 12) and centring noise.
  Vec3 p_in_head = Vec3::Zero();
  Mat3 covariance = Mat3::Zero();
  double miss_distance_m = 0.0;    // of the optical axes at q (skew axes)
  double consistency_chi2 = 0.0;   // of the last detection (see VergeOptions)
  BearingObservation observation;  // encoders + last residual, for the solver
  PointObservation point;          // p_in_head + covariance
  std::string message;
  bool usable() const { return status == VergeStatus::kConverged; }
  std::string BriefReport() const;
};

// Verges on the junction predicted at p_in_head_predicted (head frame) and measures it.
// `calibration` is what the software believes (nominal or calibrated): it points the head
// (InverseFixate), builds the model table and evaluates K(q). The detector must find the
// junction near the predicted pixels. Statuses, not exceptions (except bad options).
VergeSummary Verge(HeadDriver& head, JunctionDetector& detector, const HeadCalibration& calibration,
                   const Vec3& p_in_head_predicted, const VergeOptions& options);

// Builds the behaviour table by probing at the head's current position: each controlled
// DOF is moved by +-delta (from probe_px through the model's Jacobian, whole encoder
// counts) and the junction's image motion is measured; M from that Jacobian. Returns false
// (with a message) when a detection or a move fails. The head returns to its start.
bool ProbeBehaviourTable(HeadDriver& head, JunctionDetector& detector,
                         const HeadCalibration& calibration, const Vec3& p_in_head,
                         const VergeOptions& options, BehaviourTable* table, int* frames,
                         std::string* message);

// Measurement of a fixation at encoders: K(q) with the calibration, its covariance and the
// bearing observation (residual xn from the last detection's pixels).
struct FixationMeasurement {
  bool valid = false;
  Vec3 p_in_head = Vec3::Zero();
  Mat3 covariance = Mat3::Zero();
  double miss_distance_m = 0.0;
  BearingObservation observation;
  // Stereo consistency of the two pixels: BearingConsistencyChi2 of `observation` from K(q),
  // min over 3D points p of the whitened squared residual (xn - r(p)), 1 dof, with the
  // centring variance widened by calibration_sigma_px^2 (see
  // VergeOptions::max_consistency_chi2); +inf when that fit fails.
  double consistency_chi2 = 0.0;
};
FixationMeasurement MeasureFixation(const HeadCalibration& calibration, const HeadSpec& spec,
                                    const JointVector& encoders, const Vec2& pixel_left,
                                    const Vec2& pixel_right, double centring_sigma_px,
                                    double calibration_sigma_px = 0.0);

// Stereo consistency of any bearing observation (verging or photogrammetry): min over 3D
// points p (Gauss-Newton from p_in_head_start) of (xn - r(q, p))^T S^-1 (xn - r(q, p)) with
// S = observation.covariance + (calibration_sigma_px / f)^2 I; chi2 with 1 dof when the
// two detections are images of one point. +inf when the Gauss-Newton fails.
double BearingConsistencyChi2(const HeadCalibration& calibration,
                              const BearingObservation& observation, const Vec3& p_in_head_start,
                              double calibration_sigma_px);

// The physical limit of docs/method.md: depth sigma of a fixation at range Z (m) with baseline b,
// vergence resolution res (rad) and centring noise sigma_px at focal f (px):
// Z^2 / b * sqrt(2) * sqrt(res^2 / 12 + (sigma_px / f)^2).
double DepthSigmaLimit(double range_m, double baseline_m, double vergence_resolution_rad,
                       double centring_sigma_px, double focal_px);

}  // namespace verge::measurement
