// The bundle-style pose solver: world_T_robot from junction measurements of the stereo head
// (verging fixations or photogrammetry), with an honest covariance.
//
// Residuals live where the noise lives:
//  * BearingObservation: the normalised image coordinates (xl, yl, xr, yr) that the CAD
//    junction (world position, metres) would have in both cameras at the measured encoder
//    angles, through HeadKinematics (HeadFromCamera / FixationResidual), minus the measured
//    ones; whitened by the inverse Cholesky factor of the 4x4 covariance that the
//    measurement reports (encoder quantisation mapped through the kinematics, plus centring
//    noise). This is the paper's fixation K(q) read as a ray pair, not as a 3D point.
//  * PointObservation: predicted p_in_head minus measured, whitened by its 3x3 covariance.
//  * An optional Gaussian prior on the pose (odometry prediction), 6x6 over the tangent.
// Shared nuisances, estimated with the pose and marginalised out of its covariance:
//  * a vergence offset per BearingObservation::vergence_group (encoder quantisation of
//    shots that did not move the vergence joints, or the calibration's zero error);
//  * the calibration's error, when HeadCalibration::error_covariance is known: one whitened
//    vector z (delta = S z, S S^T = error_covariance) common to every bearing of the solve,
//    entering each linearised (r + A z, A = CalibrationSensitivity at the initial pose)
//    with a unit normal prior. A calibration error is the same at every fixation, so it
//    does not average out over junctions; this is what keeps the covariance honest with a
//    calibrated (not true) head. Point measurements do not carry it.
//  * the model's error, when measurements carry ModelErrorTerms: one whitened 6-vector u
//    per CAD part (its shift and rotation about its centroid over their tolerances), with a
//    unit normal prior, moving the CAD position of every junction of that part (exactly,
//    inside the residual). Junctions of one displaced plate then move together instead of
//    each being an independent error; PoseSolution::part_offsets gives each part's
//    posterior and a test of whether it departs from its tolerance.
// Pose parameterisation: world_T_robot on SE(3) as the product manifold of a unit
// quaternion (Ceres' EigenQuaternionManifold: the update is R <- Exp(dtheta) * R, a rotation
// vector in the WORLD frame) and R^3 (t <- t + dt).
// Tangent order used everywhere in this module: (dt_x, dt_y, dt_z, dtheta_x, dtheta_y,
// dtheta_z), world frame, metres and radians. PoseFromTangent / TangentBetween convert.
// Thread safety: the functions are reentrant; they share no state.
#pragma once

#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/statistics.hpp"
#include "verge/common/tangent.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/observation.hpp"

namespace verge::localization {

// The error of a CAD position as built: the junction really is at
// p_in_world + d_p_d_u * u, u ~ N(0, I_6) the whitened offset of `part`, shared by every
// measurement of the solve that names the same part.
struct ModelErrorTerm {
  int part = -1;                                                              // cad::ModelPart::id
  Eigen::Matrix<double, 3, 6> d_p_d_u = Eigen::Matrix<double, 3, 6>::Zero();  // metres per unit
};

// The model-error terms of junction j under `tolerance`: one per part of the junction, each
// weighted 1/(number of parts) (a corner where parts meet moves with their mean),
// u = (shift / part_shift_sigma_m, rotation / part_rotation_sigma_rad), the rotation about
// the part's centroid. Empty when the tolerance is exact or the junction names no part.
std::vector<ModelErrorTerm> ModelErrorTerms(const MapJunction& j, const ModelTolerance& tolerance);

// A junction measurement paired with the CAD position it is supposed to be.
struct PoseMeasurement {
  enum class Kind { kBearing, kPoint };
  Kind kind = Kind::kBearing;
  Vec3 p_in_world = Vec3::Zero();           // CAD junction position (world = CAD frame), metres
  measurement::BearingObservation bearing;  // when kind == kBearing
  measurement::PointObservation point;      // when kind == kPoint
  // How the CAD position may be wrong (empty: taken as exact).
  std::vector<ModelErrorTerm> model_error;
  int junction_id() const {
    return kind == Kind::kBearing ? bearing.junction_id : point.junction_id;
  }
  int dimension() const { return kind == Kind::kBearing ? 4 : 3; }
  static PoseMeasurement Bearing(const Vec3& p_in_world, measurement::BearingObservation obs);
  static PoseMeasurement Point(const Vec3& p_in_world, measurement::PointObservation obs);
};

// A Gaussian belief on world_T_robot: mean and 6x6 covariance over the tangent at the mean
// (order above).
struct PosePrior {
  Pose3 world_T_robot = Pose3::Identity();
  Mat6 covariance = Mat6::Identity();
};

enum class RobustLoss { kNone, kHuber, kCauchy };
const char* RobustLossName(RobustLoss loss);
RobustLoss ParseRobustLoss(const std::string& name);  // "none", "huber", "cauchy"; throws

struct PoseSolverOptions {
  RobustLoss loss = RobustLoss::kHuber;
  // Scale of the robust loss in whitened units (norm of the whitened residual of one
  // measurement); 3.08 = sqrt(chi2_4(0.95)).
  double loss_scale = 3.08;
  int max_iterations = 50;
  double function_tolerance = 1e-12;
  double parameter_tolerance = 1e-12;
  // Rank: eigenvalues of the pose's information (nuisances marginalised, m and rad) below
  // this fraction of its largest count as null space; also the floor of the covariance
  // (ceres::Covariance, DENSE_SVD) on the whole problem.
  double min_reciprocal_condition_number = 1e-12;
  // A solution whose predicted standard deviation along any tangent direction exceeds
  // these is DEGRADED (too few or badly placed junctions).
  double max_sigma_translation_m = 0.05;
  double max_sigma_rotation_rad = 0.0175;  // 1 deg
  void Validate() const;                   // throws verge::Error naming the field
};

enum class SolveStatus {
  kOk = 0,
  kDegraded,    // solved, but the geometry leaves the pose poorly determined
  kNoSolution,  // nothing to solve, or the solver failed (non-finite, no convergence)
};
const char* SolveStatusName(SolveStatus status);

struct PoseSolution {
  SolveStatus status = SolveStatus::kNoSolution;
  std::string message;
  Pose3 world_T_robot = Pose3::Identity();
  // Tangent covariance at the solution (order above); valid when status != kNoSolution.
  // When the information is rank deficient the null-space directions get a variance of
  // kUnobservableVariance so that the matrix stays usable (and says "unknown").
  Mat6 covariance = Mat6::Identity();
  bool covariance_full_rank = false;
  int information_rank = 0;
  int iterations = 0;
  double initial_cost = 0.0;  // Ceres cost (half the sum of squared whitened residuals)
  double final_cost = 0.0;
  // Sum of squared whitened residuals of the measurements (without robust loss or prior)
  // and its degrees of freedom (measurement dimensions + prior dimensions - 6).
  double chi2 = 0.0;
  int dof = 0;
  // Per measurement, in input order: squared norm of the whitened residual at the solution.
  std::vector<double> residual_chi2;
  // When the calibration carries its error covariance (the shared nuisance is estimated):
  // the calibration error this fix estimates (kCalibrationErrorSize, CalibrationErrorNames
  // order, the delta of measurement::PerturbedCalibration) and its posterior covariance
  // (the prior HeadCalibration::error_covariance updated by this fix's measurements, the
  // pose marginalised out). Empty otherwise, or when the pose is not fully determined.
  Eigen::VectorXd calibration_error;
  Eigen::MatrixXd calibration_error_covariance;
  // One per part named by the measurements' ModelErrorTerms (in order of first
  // appearance), when the pose is fully determined: the whitened offset u it estimates,
  // its posterior covariance (everything else marginalised), and the part's departure
  // test: chi2 = u^T (I - P)^+ u over the `dof` directions the measurements inform
  // (I - P eigenvalues above 1e-3), chi-square with dof degrees of freedom while the part
  // is within its tolerance.
  struct PartOffset {
    int part = -1;
    Vec6 u = Vec6::Zero();
    Mat6 covariance = Mat6::Identity();
    double chi2 = 0.0;
    int dof = 0;
  };
  std::vector<PartOffset> part_offsets;
  double compute_time_s = 0.0;
};

// Solves world_T_robot from `measurements` (and the prior, if any), starting from
// `initial`. Never throws on geometry: an empty or degenerate problem is a status.
// Precondition: calibration.geometry is the one the encoders' joint_zero refers to.
PoseSolution SolvePose(const std::vector<PoseMeasurement>& measurements,
                       const measurement::HeadCalibration& calibration, const Pose3& initial,
                       const PosePrior* prior, const PoseSolverOptions& options);

// Whitened residual (4 or 3 numbers) of one measurement at world_T_robot, and its Jacobian
// with respect to the tangent perturbation of world_T_robot (order above), by automatic
// differentiation through the same code the solver uses.
Eigen::VectorXd WhitenedResidual(const PoseMeasurement& m,
                                 const measurement::HeadCalibration& calibration,
                                 const Pose3& world_T_robot,
                                 Eigen::Matrix<double, Eigen::Dynamic, 6>* jacobian = nullptr);

// Whitened sensitivity A (dimension x k) of a measurement's residual at world_T_robot to the
// calibration's whitened error z (delta = S z with S S^T = calibration.error_covariance,
// k = its rank): the calibration alone gives the whitened residual a covariance A A^T.
// 0 columns when the calibration has no error covariance, or for a point measurement.
Eigen::MatrixXd CalibrationSensitivity(const PoseMeasurement& m,
                                       const measurement::HeadCalibration& calibration,
                                       const Pose3& world_T_robot);

// Whitened sensitivity B (dimension x 6 per term) of a measurement's residual to its
// ModelErrorTerms' u at world_T_robot: the model alone gives the whitened residual a
// covariance B B^T (within one measurement; measurements of one part also correlate).
// 0 columns when the measurement has no term.
Eigen::MatrixXd ModelErrorSensitivity(const PoseMeasurement& m,
                                      const measurement::HeadCalibration& calibration,
                                      const Pose3& world_T_robot);
// The same from the residual's pose Jacobian at world_T_robot (WhitenedResidual's): the
// residual depends on the CAD position through p - t, so d r / d p = -d r / d dt.
Eigen::MatrixXd ModelErrorSensitivity(
    const PoseMeasurement& m, const Eigen::Matrix<double, Eigen::Dynamic, 6>& pose_jacobian);
// [CalibrationSensitivity | ModelErrorSensitivity]: what the innovation gates add to a
// measurement's whitened covariance besides the pose; `pose_jacobian` is the residual's
// (WhitenedResidual at world_T_robot), which the gates have already evaluated.
Eigen::MatrixXd NuisanceSensitivity(const PoseMeasurement& m,
                                    const measurement::HeadCalibration& calibration,
                                    const Pose3& world_T_robot,
                                    const Eigen::Matrix<double, Eigen::Dynamic, 6>& pose_jacobian);

// A bearing's normalised image coordinates, read through `read_with`'s intrinsics, read
// again from the same pixels through `now`'s (the rest unchanged): a measurement made with
// one calibration, used with a refined one.
measurement::BearingObservation RereadBearing(const measurement::BearingObservation& bearing,
                                              const measurement::HeadCalibration& read_with,
                                              const measurement::HeadCalibration& now);

// The tangent and statistics helpers live in verge/common (tangent.hpp, statistics.hpp);
// these names keep them reachable as localization::.
using verge::ChiSquareQuantile;
using verge::CovarianceXyzRpy;
using verge::PoseFromTangent;
using verge::SqrtInformation;
using verge::TangentBetween;

// Variance (m^2 or rad^2) given to unobservable directions.
constexpr double kUnobservableVariance = 1e6;

}  // namespace verge::localization
