// The paper's preset of the single-junction study (junction_study.hpp): Fig. 8 and the
// table of section IV (`verge bench --paper`).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/parallel.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/engine.hpp"
#include "verge/evaluation/junction_study.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::evaluation {

using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;

void PaperOptions::Validate() const {
  rig.Validate();
  VERGE_THROW_IF(misalignments_rad.empty(), "--paper: no misalignments");
  for (double m : misalignments_rad)
    VERGE_THROW_IF(!(std::abs(m) <= DegToRad(10.0)),
                   "--paper: misalignment " << RadToDecimalDeg(m) << " deg out of [-10, 10]");
  VERGE_THROW_IF(junctions_per_bin < 1 || junctions_per_bin > 100,
                 "--paper: junctions_per_bin must be in [1, 100]");
  VERGE_THROW_IF(table_repeats < 1 || table_repeats > 1000,
                 "--paper: table_repeats must be in [1, 1000]");
  VERGE_THROW_IF(threads < 0 || threads > 256, "--threads must be in [0, 256]");
  VERGE_THROW_IF(
      head_calibration != "rig" && head_calibration != "truth",
      "--head-calibration for --paper must be rig or truth, got '" << head_calibration << "'");
}

PaperClaim ClaimFor(const std::string& label) {
  if (label == "~1 m") return {10.0, 20.0};
  if (label == ">=3 m") return {5.0, 20.0};
  return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
}

namespace {

using Clock = std::chrono::steady_clock;

struct BinnedTarget {
  JunctionTarget target;
  double range_m;
};

// Junctions the true head can fixate from the scene's robot pose turned in steps of 45 deg
// (in front, inside the joint range with a 2 deg margin, seen by both cameras), `per_bin` of
// each range bin (from the cyclopean point) spread evenly over the bin.
std::vector<JunctionTarget> ChooseTargets(const BenchEnvironment& env,
                                          const std::vector<PaperBin>& bins, int per_bin) {
  const simulation::Scene& scene = env.scene;
  const HeadKinematics kin(scene.truth.geometry);
  const double margin = DegToRad(2.0);
  std::vector<std::vector<BinnedTarget>> in_bin(bins.size());
  std::map<int, bool> seen;  // one measurement per junction
  for (int k = 0; k < 8; ++k) {
    Pose3 pose = scene.world_T_robot;
    pose.linear() = RotationFromRpy(0, 0, DegToRad(45.0 * k)) * pose.linear();
    const Pose3 world_T_head = pose * scene.truth.robot_T_head;
    for (const cad::Junction& j : env.model->junctions()) {
      if (seen[j.id]) continue;
      const Vec3 p = world_T_head.inverse() * j.position;
      const double d = CyclopeanRange(scene.truth, p);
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
          in_bin[b].push_back({{pose, j.id, j.position}, d});
          seen[j.id] = true;
        }
      }
    }
  }
  std::vector<JunctionTarget> out;
  for (auto& v : in_bin) {
    std::sort(v.begin(), v.end(),
              [](const BinnedTarget& a, const BinnedTarget& b) { return a.range_m < b.range_m; });
    const int n = static_cast<int>(v.size());
    const int take = std::min(per_bin, n);
    for (int i = 0; i < take; ++i) out.push_back(v[(2 * i + 1) * n / (2 * take)].target);
  }
  return out;
}

// One setting: a rig with its own imperfections, calibrated for each method, measuring every
// target by verging, formula (1) and triangulation from the true prediction.
std::vector<PaperMeasurement> RunSetting(const BenchEnvironment& env, const PaperOptions& o,
                                         const std::vector<JunctionTarget>& targets,
                                         const PaperMeasurement& base,
                                         const simulation::Scene& scene, std::uint64_t seed) {
  simulation::SimulationRig rig(
      env.model, scene,
      o.rendered ? simulation::Observer::kRendered : simulation::Observer::kSynthetic,
      DeriveSeed(seed, 1), o.rig);
  // CalibrateAsUser warns through o.logger when the calibration fails.
  const StudyCalibration cal =
      CalibrateForStudy(rig, scene, o.head_calibration == "truth", seed, o.logger);
  MeasureJunctionOptions mo;
  mo.methods = {JunctionMethod::kVerging, JunctionMethod::kPhotogrammetry,
                JunctionMethod::kTriangulation};
  std::vector<PaperMeasurement> out;
  for (size_t i = 0; i < targets.size(); ++i) {
    for (PaperMeasurement& m :
         MeasureJunction(rig, scene, cal, nullptr, targets[i], mo, base, DeriveSeed(seed, 100 + i)))
      out.push_back(std::move(m));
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
  const std::vector<JunctionTarget> targets = ChooseTargets(env, r.bins, options.junctions_per_bin);
  VERGE_THROW_IF(targets.empty(), options.scene_path
                                      << ": no junction at 0.7-4.5 m from the scene's robot pose "
                                         "can be fixated and seen by both cameras");
  r.baseline_m = env.scene.nominal.geometry.baseline_m;
  r.focal_px = env.scene.nominal.left.fx;
  r.vergence_resolution_rad = env.scene.spec.resolution_rad[measurement::kVergeLeft];
  r.centring_px = env.scene.centring_noise_px;

  // Jobs: Fig. 8 settings, then the table's repeats.
  struct Job {
    PaperMeasurement base;
    simulation::Scene scene;
  };
  std::vector<Job> jobs;
  for (size_t i = 0; i < options.misalignments_rad.size(); ++i) {
    // The paper's theoretical case: only the left camera's yaw, nothing else imperfect.
    const double yaw_deg = RadToDecimalDeg(options.misalignments_rad[i]);
    simulation::CameraImperfection left, right;
    left.mount_ypr_deg = Vec3(yaw_deg, 0, 0);
    Job job;
    job.scene = env.scene.WithImperfections(left, right, JointVector::Zero());
    job.base.experiment = StudyExperiment::kFig8;
    job.base.setting = static_cast<int>(i);
    job.base.misalignment_deg = yaw_deg;
    jobs.push_back(job);
  }
  for (int k = 0; k < options.table_repeats; ++k) {
    Job job;
    job.scene = env.scene;
    job.base.experiment = StudyExperiment::kTable;
    job.base.setting = k;
    job.base.misalignment_deg = env.scene.left.mount_ypr_deg.x();
    jobs.push_back(job);
  }

  std::vector<std::vector<PaperMeasurement>> results(jobs.size());
  ParallelProgress progress;
  if (options.progress)
    progress = [&options](int done, int total, const std::string& label) {
      options.progress(done, total, label);
    };
  ParallelFor(
      static_cast<int>(jobs.size()), options.threads,
      [&](int j) {
        results[j] = RunSetting(env, options, targets, jobs[j].base, jobs[j].scene,
                                DeriveSeed(options.seed, j));
      },
      progress, "paper");
  for (auto& v : results)
    for (auto& m : v) r.measurements.push_back(std::move(m));
  r.wall_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

double MeanErrorPercent(const PaperResult& r, StudyExperiment experiment, JunctionMethod method,
                        int setting, double lo_m, double hi_m, int* count) {
  double sum = 0;
  int n = 0;
  for (const PaperMeasurement& m : r.measurements) {
    if (m.experiment != experiment || m.method != method || !m.ok()) continue;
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
