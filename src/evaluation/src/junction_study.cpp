// The single-junction study's building blocks (junction_study.hpp): the calibration of each
// method, the measurement of one junction by each method and its score.
#include "verge/evaluation/junction_study.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/metrics.hpp"
#include "verge/evaluation/user_calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::evaluation {

using measurement::HeadCalibration;
using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;

const char* JunctionMethodName(JunctionMethod method) {
  switch (method) {
    case JunctionMethod::kVerging:
      return "verging";
    case JunctionMethod::kVergingProbe:
      return "verging-probe";
    case JunctionMethod::kVergingIib:
      return "verging-iib";
    case JunctionMethod::kVergingStale:
      return "verging-stale";
    case JunctionMethod::kPhotogrammetry:
      return "photogrammetry";
    case JunctionMethod::kTriangulation:
      return "triangulation";
  }
  return "unknown";
}

const char* StudyExperimentName(StudyExperiment experiment) {
  switch (experiment) {
    case StudyExperiment::kFig8:
      return "fig8";
    case StudyExperiment::kTable:
      return "table";
    case StudyExperiment::kDistance:
      return "distance";
    case StudyExperiment::kMisalignment:
      return "misalignment";
  }
  return "unknown";
}

const char* JunctionStatusName(JunctionStatus status) {
  switch (status) {
    case JunctionStatus::kOk:
      return "OK";
    case JunctionStatus::kNotConverged:
      return measurement::VergeStatusName(measurement::VergeStatus::kNotConverged);
    case JunctionStatus::kJunctionNotFound:
      return measurement::VergeStatusName(measurement::VergeStatus::kJunctionNotFound);
    case JunctionStatus::kJointLimit:
      return measurement::VergeStatusName(measurement::VergeStatus::kJointLimit);
    case JunctionStatus::kHeadFault:
      return measurement::VergeStatusName(measurement::VergeStatus::kHeadFault);
    case JunctionStatus::kNoFixation:
      return measurement::VergeStatusName(measurement::VergeStatus::kNoFixation);
    case JunctionStatus::kStereoMismatch:
      return measurement::VergeStatusName(measurement::VergeStatus::kStereoMismatch);
    case JunctionStatus::kNoDisparity:
      return "NO_DISPARITY";
    case JunctionStatus::kTriangulationFailed:
      return "TRIANGULATION_FAILED";
    case JunctionStatus::kNoStereoCalibration:
      return "NO_STEREO_CALIBRATION";
    case JunctionStatus::kNotFinite:
      return "NOT_FINITE";
    case JunctionStatus::kCalibrationFailed:
      return FixStatusName(FixStatus::kCalibrationFailed);
  }
  return "unknown";
}

JunctionStatus JunctionStatusFromVerge(measurement::VergeStatus status) {
  switch (status) {
    case measurement::VergeStatus::kConverged:
      return JunctionStatus::kOk;
    case measurement::VergeStatus::kNotConverged:
      return JunctionStatus::kNotConverged;
    case measurement::VergeStatus::kJunctionNotFound:
      return JunctionStatus::kJunctionNotFound;
    case measurement::VergeStatus::kJointLimit:
      return JunctionStatus::kJointLimit;
    case measurement::VergeStatus::kHeadFault:
      return JunctionStatus::kHeadFault;
    case measurement::VergeStatus::kNoFixation:
      return JunctionStatus::kNoFixation;
    case measurement::VergeStatus::kStereoMismatch:
      return JunctionStatus::kStereoMismatch;
  }
  return JunctionStatus::kNotConverged;
}

StudyCalibration CalibrateForStudy(simulation::SimulationRig& rig, const simulation::Scene& scene,
                                   bool truth, std::uint64_t seed, const Logger& logger) {
  // CalibrateAsUser's defaults, as `verge calibrate` runs it: stereo baseline and mounts.
  UserCalibrationOptions uo;
  uo.camera_seed = DeriveSeed(seed, 2);
  uo.mounts.seed = DeriveSeed(seed, 3);
  uo.logger = logger;
  const UserCalibration cal = CalibrateAsUser(rig, scene, uo);
  StudyCalibration c;
  c.stereo_ok = cal.cameras.ok;
  c.stereo = cal.cameras.stereo;
  if (truth) {
    c.verging = c.ii_b = c.photogrammetry = scene.truth;
    c.ok = true;
    return c;
  }
  c.ok = cal.ok;
  c.message = cal.message;
  c.verging = cal.calibrated;
  c.photogrammetry = cal.intrinsics;
  const measurement::HeadCalibrationSummary& h = cal.head;
  if (h.hard_stops.ok) {
    c.photogrammetry.geometry.joint_zero[measurement::kPan] =
        h.hard_stops.joint_zero[measurement::kPan];
    c.photogrammetry.geometry.joint_zero[measurement::kTilt] =
        h.hard_stops.joint_zero[measurement::kTilt];
  }
  // Section II.B alone: the hard-stop zeros and the vergence zeros, nominal mounts.
  c.ii_b = cal.calibrated;
  c.ii_b.geometry = cal.intrinsics.geometry;
  c.ii_b.geometry.joint_zero = h.hard_stops.joint_zero;
  c.ii_b.geometry.joint_zero[measurement::kVergeLeft] = h.vergence.zero_left_rad;
  c.ii_b.geometry.joint_zero[measurement::kVergeRight] = h.vergence.zero_right_rad;
  c.ii_b.geometry.left_mount_ypr.x() = c.ii_b.geometry.right_mount_ypr.x() = 0.0;
  return c;
}

double CyclopeanRange(const HeadCalibration& head, const Vec3& p_in_head) {
  return (p_in_head - Vec3(0, 0, head.geometry.tilt_axis_height_m + head.geometry.camera_up_m))
      .norm();
}

namespace {

bool IsVerging(JunctionMethod m) {
  return m == JunctionMethod::kVerging || m == JunctionMethod::kVergingProbe ||
         m == JunctionMethod::kVergingIib || m == JunctionMethod::kVergingStale;
}

// The scoring of one measurement against the truth.
struct Scorer {
  const HeadCalibration& truth;
  Vec3 p_true;
  double range;
  // `status`: the method's outcome (kOk: `p` with covariance `cov` was measured).
  void Finish(JunctionMeasurement* m, JunctionStatus status, const Vec3& p, const Mat3& cov,
              const std::string& message) const {
    m->status = status;
    if (status == JunctionStatus::kOk && !AllFinite(p)) m->status = JunctionStatus::kNotFinite;
    if (!m->ok()) {
      m->message = status == JunctionStatus::kOk ? "the point is not finite" : message;
      return;
    }
    m->error_m = (p - p_true).norm();
    m->range_error_m = CyclopeanRange(truth, p) - range;
    const Vec3 c(0, 0, truth.geometry.tilt_axis_height_m + truth.geometry.camera_up_m);
    const Vec3 dir = (p_true - c).normalized();
    m->sigma_m = std::sqrt(std::max(0.0, dir.dot(cov * dir)));
  }
};

// The closed loop on `belief`, from the prediction `p_pred`.
void MeasureByVerging(simulation::SimulationRig& rig, const simulation::Scene& scene,
                      const HeadCalibration& belief, JunctionMethod method,
                      const JunctionTarget& target, const Pose3& guess, const Vec3& p_pred,
                      std::uint64_t seed, const Scorer& score, JunctionMeasurement* m) {
  auto det = rig.MakeJunctionDetector(target.junction_id, target.p_in_world, guess, belief, seed);
  measurement::VergeOptions vo;
  vo.table = method == JunctionMethod::kVergingProbe ? measurement::TableSource::kProbe
                                                     : measurement::TableSource::kModel;
  vo.junction_id = target.junction_id;
  vo.centring_sigma_px = scene.centring_noise_px;
  // Section II.B alone does not model the mount pitch: the rows of the two cameras disagree
  // by the pitch difference (~0.9 deg on the bundled scene) and the loop's stereo gate calls
  // every fixation STEREO_MISMATCH. The comparison is about the range: gate off.
  if (method == JunctionMethod::kVergingIib)
    vo.max_consistency_chi2 = std::numeric_limits<double>::infinity();
  const measurement::VergeSummary s = measurement::Verge(rig.head(), *det, belief, p_pred, vo);
  m->iterations = s.iterations;
  m->frames = s.frames;
  m->head_time_s = s.head_time_s;
  score.Finish(m, JunctionStatusFromVerge(s.status), s.p_in_head, s.covariance, s.message);
}

// One stereo shot at the parallel setting (vergence encoders at zero, where the cameras
// were calibrated), then formula (1) and the triangulation from the same pixels.
struct Shot {
  bool taken = false, found = false;
  Vec2 pl, pr;
  JointVector encoders;
  std::string message;
  double head_time_s = 0.0;
};

void MeasureByShot(const simulation::Scene& scene, const StudyCalibration& cal,
                   JunctionMethod method, const Shot& shot, const Scorer& score,
                   JunctionMeasurement* m) {
  m->head_time_s = shot.head_time_s;
  m->frames = 1;
  if (!shot.found) {
    score.Finish(m, JunctionStatus::kJunctionNotFound, Vec3::Zero(), Mat3::Zero(), shot.message);
    return;
  }
  const HeadCalibration& belief = cal.photogrammetry;
  const HeadKinematics kin(belief.geometry);
  const Pose3 head_T_cam_left = kin.HeadTCamera(kin.TrueFromEncoder(shot.encoders), Side::kLeft);
  const double sigma_px = scene.centring_noise_px;
  if (method == JunctionMethod::kPhotogrammetry) {
    const measurement::PointObservation f1 =
        measurement::ParallelStereoPoint(shot.pl, shot.pr, belief.left, belief.right,
                                         belief.geometry.baseline_m, head_T_cam_left, sigma_px);
    score.Finish(m, AllFinite(f1.covariance) ? JunctionStatus::kOk : JunctionStatus::kNoDisparity,
                 f1.p_in_head, f1.covariance, "formula (1): no disparity");
  } else if (cal.stereo_ok) {
    const measurement::PointObservation tr = measurement::TriangulateStereoPoint(
        shot.pl, shot.pr, cal.stereo, head_T_cam_left, sigma_px);
    score.Finish(
        m, AllFinite(tr.covariance) ? JunctionStatus::kOk : JunctionStatus::kTriangulationFailed,
        tr.p_in_head, tr.covariance, "the triangulation is not finite");
  } else {
    score.Finish(m, JunctionStatus::kNoStereoCalibration, Vec3::Zero(), Mat3::Zero(),
                 "the stereo calibration failed");
  }
}

}  // namespace

std::vector<JunctionMeasurement> MeasureJunction(
    simulation::SimulationRig& rig, const simulation::Scene& scene, const StudyCalibration& current,
    const StudyCalibration* stale, const JunctionTarget& target,
    const MeasureJunctionOptions& options, const JunctionMeasurement& base, std::uint64_t seed) {
  rig.SetRobotPose(target.world_T_robot);
  const Pose3 world_T_head = rig.WorldTHeadTrue();
  const Vec3 p_true = world_T_head.inverse() * target.p_in_world;
  // The robot's pose guess (the loop must find the junction anyway).
  Pose3 guess = world_T_head;
  if (options.guess_sigma_m > 0 || options.guess_sigma_rad > 0) {
    Rng rng(DeriveSeed(seed, 3));
    const Vec3 dt =
        options.guess_sigma_m * Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
    const Vec3 dr = options.guess_sigma_rad *
                    Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
    guess = world_T_head * PoseFromXyzRpy(dt, dr);
  }
  const Vec3 p_pred = guess.inverse() * target.p_in_world;
  const Scorer score{scene.truth, p_true, CyclopeanRange(scene.truth, p_true)};

  JunctionMeasurement b = base;
  b.observer = rig.observer();
  b.junction_id = target.junction_id;
  b.distance_m = score.range;
  b.limit_m = measurement::DepthSigmaLimit(score.range, scene.truth.geometry.baseline_m,
                                           scene.spec.resolution_rad[measurement::kVergeLeft],
                                           scene.centring_noise_px, scene.nominal.left.fx);
  std::vector<JunctionMeasurement> out;
  Shot shot;
  for (size_t k = 0; k < options.methods.size(); ++k) {
    const JunctionMethod method = options.methods[k];
    JunctionMeasurement m = b;
    m.method = method;
    const bool stale_method = method == JunctionMethod::kVergingStale;
    VERGE_THROW_IF(stale_method && stale == nullptr,
                   "MeasureJunction: verging-stale needs the calibration before the misalignment");
    const StudyCalibration& cal = stale_method ? *stale : current;
    if (!cal.ok) {  // no measurement on a head whose calibration failed
      m.status = JunctionStatus::kCalibrationFailed;
      m.message = cal.message;
      out.push_back(m);
      continue;
    }
    if (IsVerging(method)) {
      const HeadCalibration& belief =
          method == JunctionMethod::kVergingIib ? cal.ii_b : cal.verging;
      MeasureByVerging(rig, scene, belief, method, target, guess, p_pred, DeriveSeed(seed, 10 + k),
                       score, &m);
    } else {
      if (!shot.taken) {
        auto det = rig.MakeJunctionDetector(target.junction_id, target.p_in_world, guess,
                                            cal.photogrammetry, DeriveSeed(seed, 20));
        const double t0 = rig.head().HeadTime();
        shot.found = rig.ShootParallel(*det, cal.photogrammetry, p_pred, Vec2::Zero(), &shot.pl,
                                       &shot.pr, &shot.encoders, &shot.message);
        shot.head_time_s = rig.head().HeadTime() - t0;
        shot.taken = true;
      }
      MeasureByShot(scene, cal, method, shot, score, &m);
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace verge::evaluation
