#include "verge/evaluation/junction_study.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/parallel.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/engine.hpp"
#include "verge/evaluation/metrics.hpp"
#include "verge/evaluation/user_calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

using measurement::HeadCalibration;
using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;

void PaperOptions::Validate() const {
  rig.Validate();
  VERGE_THROW_IF(misalignments_deg.empty(), "--paper: no misalignments");
  for (double m : misalignments_deg)
    VERGE_THROW_IF(!(std::abs(m) <= 10), "--paper: misalignment " << m << " deg out of [-10, 10]");
  VERGE_THROW_IF(junctions_per_bin < 1 || junctions_per_bin > 100,
                 "--paper: junctions_per_bin must be in [1, 100]");
  VERGE_THROW_IF(table_repeats < 1 || table_repeats > 1000,
                 "--paper: table_repeats must be in [1, 1000]");
  VERGE_THROW_IF(threads < 0 || threads > 256, "--threads must be in [0, 256]");
  VERGE_THROW_IF(
      head_calibration != "rig" && head_calibration != "truth",
      "--head-calibration for --paper must be rig or truth, got '" << head_calibration << "'");
}

namespace {

using Clock = std::chrono::steady_clock;

struct Target {
  Pose3 world_T_robot;
  int junction_id;
  Vec3 p_in_world;
  double distance_m;
};

}  // namespace

PaperClaim ClaimFor(const std::string& label) {
  if (label == "~1 m") return {10.0, 20.0};
  if (label == ">=3 m") return {5.0, 20.0};
  return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
}

namespace {

// Junctions the true head can fixate from the scene's robot pose turned in steps of 45 deg
// (in front, inside the joint range with a 2 deg margin, seen by both cameras), `per_bin` of each
// distance bin spread evenly over the bin.
std::vector<Target> ChooseTargets(const BenchEnvironment& env, const std::vector<PaperBin>& bins,
                                  int per_bin) {
  const simulation::Scene& scene = env.scene;
  const HeadKinematics kin(scene.truth.geometry);
  const double margin = DegToRad(2.0);
  std::vector<std::vector<Target>> in_bin(bins.size());
  std::map<int, bool> seen;  // one measurement per junction
  for (int k = 0; k < 8; ++k) {
    Pose3 pose = scene.world_T_robot;
    pose.linear() = RotationFromRpy(0, 0, DegToRad(45.0 * k)) * pose.linear();
    const Pose3 world_T_head = pose * scene.truth.robot_T_head;
    for (const cad::Junction& j : env.model->junctions()) {
      if (seen[j.id]) continue;
      const Vec3 p = world_T_head.inverse() * j.position;
      const double d = p.norm();
      if (d < bins.front().lo_m || d >= bins.back().hi_m) continue;
      const auto q = kin.InverseFixate(p);
      if (!q) continue;
      const JointVector e = kin.EncoderFromTrue(*q);
      bool ok = true;
      for (int i = 0; i < 4; ++i)
        ok = ok && e[i] > scene.spec.min_rad[i] + margin && e[i] < scene.spec.max_rad[i] - margin;
      for (Side side : {Side::kLeft, Side::kRight})
        ok = ok && env.model->IsVisible((world_T_head * kin.HeadTCamera(*q, side)).translation(),
                                        j.position);
      if (!ok) continue;
      for (size_t b = 0; b < bins.size(); ++b) {
        if (d >= bins[b].lo_m && d < bins[b].hi_m) {
          in_bin[b].push_back({pose, j.id, j.position, d});
          seen[j.id] = true;
        }
      }
    }
  }
  std::vector<Target> out;
  for (auto& v : in_bin) {
    std::sort(v.begin(), v.end(),
              [](const Target& a, const Target& b) { return a.distance_m < b.distance_m; });
    const int n = static_cast<int>(v.size());
    const int take = std::min(per_bin, n);
    for (int i = 0; i < take; ++i) out.push_back(v[(2 * i + 1) * n / (2 * take)]);
  }
  return out;
}

// One setting: a rig with its own imperfections, calibrated for each method, measuring every
// target by verging, formula (1) and triangulation.
std::vector<PaperMeasurement> RunSetting(const BenchEnvironment& env, const PaperOptions& o,
                                         const std::vector<Target>& targets,
                                         const std::string& experiment, int setting,
                                         double misalignment_deg, const simulation::Scene& scene,
                                         std::uint64_t seed) {
  simulation::SimulationRig rig(
      env.model, scene,
      o.rendered ? simulation::Observer::kRendered : simulation::Observer::kSynthetic,
      DeriveSeed(seed, 1), o.rig);
  // Each method as its user calibrates it (user_calibration.hpp, the `verge calibrate`
  // preset: stereo baseline and camera mounts). Verging: the calibrated head.
  UserCalibrationOptions uo;
  uo.camera_seed = DeriveSeed(seed, 2);
  uo.stereo_baseline = true;
  uo.calibrate_mounts = true;
  uo.mounts.seed = DeriveSeed(seed, 3);
  uo.logger = o.logger;
  const UserCalibration cal = CalibrateAsUser(rig, scene, uo);
  const simulation::CameraCalibrationSet& cs = cal.cameras;
  HeadCalibration vbelief = cal.calibrated;
  // Photogrammetry: the calibrated intrinsics and baseline, pan/tilt zeros from the hard
  // stops, the vergence at its nominal parallel setting (where the cameras were calibrated).
  HeadCalibration pbelief = cal.intrinsics;
  if (cal.head.hard_stops.ok) {
    pbelief.geometry.joint_zero[measurement::kPan] =
        cal.head.hard_stops.joint_zero[measurement::kPan];
    pbelief.geometry.joint_zero[measurement::kTilt] =
        cal.head.hard_stops.joint_zero[measurement::kTilt];
  }
  const Vec2 parallel = Vec2::Zero();
  if (o.head_calibration == "truth") vbelief = pbelief = scene.truth;
  const HeadKinematics pkin(pbelief.geometry);
  const double sigma_px = scene.centring_noise_px;

  std::vector<PaperMeasurement> out;
  if (!cal.ok && o.head_calibration != "truth") {
    // No measurement on a head whose calibration failed: each target and method says so.
    for (const Target& t : targets) {
      rig.SetRobotPose(t.world_T_robot);
      PaperMeasurement m;
      m.experiment = experiment;
      m.setting = setting;
      m.misalignment_deg = misalignment_deg;
      m.junction_id = t.junction_id;
      m.distance_m = (rig.WorldTHeadTrue().inverse() * t.p_in_world).norm();
      m.status = kCalibrationFailed;
      for (const char* method : {"verging", "photogrammetry", "triangulation"}) {
        m.method = method;
        out.push_back(m);
      }
    }
    return out;  // CalibrateAsUser has warned through o.logger
  }
  std::uint64_t stream = 10;
  for (const Target& t : targets) {
    rig.SetRobotPose(t.world_T_robot);
    const Pose3 world_T_head = rig.WorldTHeadTrue();
    const Vec3 p_true = world_T_head.inverse() * t.p_in_world;
    PaperMeasurement base;
    base.experiment = experiment;
    base.setting = setting;
    base.misalignment_deg = misalignment_deg;
    base.junction_id = t.junction_id;
    base.distance_m = p_true.norm();
    auto finish = [&](PaperMeasurement m, bool ok, const Vec3& p, const std::string& status) {
      m.ok = ok && AllFinite(p);
      m.status = m.ok ? "OK" : status;
      if (m.ok) {
        m.error_m = (p - p_true).norm();
        m.range_error_m = p.norm() - p_true.norm();
      }
      out.push_back(m);
    };
    {  // Verging.
      auto det = rig.MakeJunctionDetector(t.junction_id, t.p_in_world, world_T_head, vbelief,
                                          DeriveSeed(seed, stream++));
      measurement::VergeOptions vo;
      vo.junction_id = t.junction_id;
      vo.centring_sigma_px = sigma_px;
      const measurement::VergeSummary vs =
          measurement::Verge(rig.head(), *det, vbelief, p_true, vo);
      PaperMeasurement m = base;
      m.method = "verging";
      m.head_time_s = vs.head_time_s;
      finish(m, vs.usable(), vs.p_in_head, measurement::VergeStatusName(vs.status));
    }
    {  // Photogrammetry at the parallel setting.
      auto det = rig.MakeJunctionDetector(t.junction_id, t.p_in_world, world_T_head, pbelief,
                                          DeriveSeed(seed, stream++));
      Vec2 pl, pr;
      JointVector enc;
      std::string message;
      const double t0 = rig.head().HeadTime();
      const bool shot =
          rig.ShootParallel(*det, pbelief, p_true, parallel, &pl, &pr, &enc, &message);
      PaperMeasurement m = base;
      m.head_time_s = rig.head().HeadTime() - t0;
      m.method = "photogrammetry";
      if (!shot) {
        finish(m, false, Vec3::Zero(), message);
        m.method = "triangulation";
        finish(m, false, Vec3::Zero(), message);
        continue;
      }
      const Pose3 head_T_cam_left = pkin.HeadTCamera(pkin.TrueFromEncoder(enc), Side::kLeft);
      const measurement::PointObservation f1 =
          measurement::ParallelStereoPoint(pl, pr, pbelief.left, pbelief.right,
                                           pbelief.geometry.baseline_m, head_T_cam_left, sigma_px);
      finish(m, AllFinite(f1.covariance), f1.p_in_head, "no disparity");
      m.method = "triangulation";
      if (cs.ok) {
        const measurement::PointObservation tr =
            measurement::TriangulateStereoPoint(pl, pr, cs.stereo, head_T_cam_left, sigma_px);
        finish(m, AllFinite(tr.covariance), tr.p_in_head, "triangulation failed");
      } else {
        finish(m, false, Vec3::Zero(), "no stereo calibration");
      }
    }
  }
  return out;
}

}  // namespace

PaperResult RunPaper(const PaperOptions& options) {
  options.Validate();
  const auto t0 = Clock::now();
  PaperResult r;
  r.options = options;
  const BenchEnvironment env = LoadEnvironment(options.scene_path);
  r.bins = {{"~1 m", 0.7, 1.5}, {"~2 m", 1.5, 2.5}, {">=3 m", 2.5, 4.5}};
  const std::vector<Target> targets = ChooseTargets(env, r.bins, options.junctions_per_bin);
  VERGE_THROW_IF(targets.empty(), options.scene_path
                                      << ": no junction at 0.7-4.5 m from the scene's robot pose "
                                         "can be fixated and seen by both cameras");
  r.baseline_m = env.scene.nominal.geometry.baseline_m;
  r.focal_px = env.scene.nominal.left.fx;
  r.vergence_resolution_rad = env.scene.spec.resolution_rad[measurement::kVergeLeft];
  r.centring_px = env.scene.centring_noise_px;

  // Jobs: Fig. 8 settings, then the table's repeats.
  struct Job {
    std::string experiment;
    int setting;
    double misalignment_deg;
    simulation::Scene scene;
  };
  std::vector<Job> jobs;
  for (size_t i = 0; i < options.misalignments_deg.size(); ++i) {
    // The paper's theoretical case: only the left camera's yaw, nothing else imperfect.
    simulation::CameraImperfection left, right;
    left.mount_ypr_deg = Vec3(options.misalignments_deg[i], 0, 0);
    jobs.push_back({"fig8", static_cast<int>(i), options.misalignments_deg[i],
                    env.scene.WithImperfections(left, right, JointVector::Zero())});
  }
  for (int k = 0; k < options.table_repeats; ++k)
    jobs.push_back({"table", k, env.scene.left.mount_ypr_deg.x(), env.scene});

  std::vector<std::vector<PaperMeasurement>> results(jobs.size());
  ParallelProgress progress;
  if (options.progress)
    progress = [&options](int done, int total, const std::string& label) {
      options.progress(done, total, label);
    };
  ParallelFor(
      static_cast<int>(jobs.size()), options.threads,
      [&](int j) {
        const Job& job = jobs[j];
        results[j] = RunSetting(env, options, targets, job.experiment, job.setting,
                                job.misalignment_deg, job.scene, DeriveSeed(options.seed, j));
      },
      progress, "paper");
  for (auto& v : results)
    for (auto& m : v) r.measurements.push_back(std::move(m));
  r.wall_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

double MeanErrorPercent(const PaperResult& r, const std::string& experiment,
                        const std::string& method, int setting, double lo_m, double hi_m,
                        int* count) {
  double sum = 0;
  int n = 0;
  for (const PaperMeasurement& m : r.measurements) {
    if (m.experiment != experiment || m.method != method || !m.ok) continue;
    if (setting >= 0 && m.setting != setting) continue;
    if (m.distance_m < lo_m || m.distance_m >= hi_m) continue;
    sum += m.error_percent();
    ++n;
  }
  if (count) *count = n;
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double LimitPercent(const PaperResult& r, double distance_m) {
  return 100.0 *
         measurement::DepthSigmaLimit(distance_m, r.baseline_m, r.vergence_resolution_rad,
                                      r.centring_px, r.focal_px) /
         distance_m;
}

}  // namespace verge::evaluation
