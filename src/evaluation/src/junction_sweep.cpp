// The sweep preset of the single-junction study (junction_study.hpp, `verge measure`): the
// range and misalignment sweeps on the synthetic observer, the range sweep on rendered
// images.
#include <cmath>
#include <memory>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/junction_study.hpp"
#include "verge/evaluation/scene_and_model.hpp"

namespace verge::evaluation {

using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;
using simulation::Observer;
using simulation::Scene;
using simulation::SimulationRig;

void SweepOptions::Validate() const {
  VERGE_THROW_IF(trials < 1 || trials > 10000, "--trials must be in [1, 10000]");
  VERGE_THROW_IF(rendered_trials < 0 || rendered_trials > 1000,
                 "--rendered-trials must be in [0, 1000]");
  VERGE_THROW_IF(!(misalignment_distance_m >= 0.5 && misalignment_distance_m <= 10.0),
                 "--misalignment-distance must be in [0.5, 10] m");
  for (double d : distances_m)
    VERGE_THROW_IF(!(d >= 0.45), "--distances: " << d << " m is too close");
  for (double d : rendered_distances_m)
    VERGE_THROW_IF(!(d >= 0.45), "--rendered-distances: " << d << " m is too close");
  for (double m : misalignments_rad)
    VERGE_THROW_IF(!(std::abs(m) <= DegToRad(10.0)),
                   "--misalignments: " << RadToDecimalDeg(m) << " deg is beyond +-10 deg");
}

std::vector<JunctionMethod> SweepMethods() {
  return {JunctionMethod::kVerging,        JunctionMethod::kVergingProbe,
          JunctionMethod::kVergingIib,     JunctionMethod::kVergingStale,
          JunctionMethod::kPhotogrammetry, JunctionMethod::kTriangulation};
}

namespace {

// A junction the tracker can find, by the localiser's selection rules (selection.hpp): two
// visible branches of 20 px or more in clearly different directions, and no other visible
// junction within 12 px (twin corners converge on the wrong one).
bool Detectable(const cad::ViewResult& view, int junction_id) {
  const cad::VisibleJunction* me = nullptr;
  for (const auto& vj : view.junctions) {
    if (vj.junction_id == junction_id) me = &vj;
  }
  if (me == nullptr) return false;
  for (const auto& vj : view.junctions) {
    if (vj.junction_id != junction_id && (vj.pixel - me->pixel).norm() < 12.0) return false;
  }
  for (size_t a = 0; a < me->branch_lengths_px.size(); ++a) {
    for (size_t b = a + 1; b < me->branch_lengths_px.size(); ++b) {
      if (me->branch_lengths_px[a] < 20.0 || me->branch_lengths_px[b] < 20.0) continue;
      const double c = me->branch_directions_px[a].dot(me->branch_directions_px[b]);
      if (std::abs(c) < std::cos(DegToRad(20))) return true;
    }
  }
  return false;
}

// A robot pose inside the model's bounding box from which the head sees a junction drawn
// from the model at about `range` from the cameras, detectable by both and fixatable within
// the joint limits.
bool FindPlacement(const cad::Model& model, const Scene& scene, double range, Rng& rng,
                   JunctionTarget* out) {
  const auto& junctions = model.junctions();
  if (junctions.empty()) return false;
  const Vec3 lo = model.bbox_min(), hi = model.bbox_max();
  const Pose3 robot_T_head = scene.truth.robot_T_head;
  const double head_z = (scene.world_T_robot * robot_T_head).translation().z() +
                        scene.truth.geometry.tilt_axis_height_m + scene.truth.geometry.camera_up_m;
  const HeadKinematics truth(scene.truth.geometry);
  for (int attempt = 0; attempt < 600; ++attempt) {
    const cad::Junction& j =
        junctions[static_cast<size_t>(Uniform(rng, 0, static_cast<double>(junctions.size())))];
    const double dz = j.position.z() - head_z;
    if (std::abs(dz) > 0.6 * range) continue;
    const double h = std::sqrt(range * range - dz * dz);
    const double theta = Uniform(rng, -kPi, kPi);
    const Vec3 head_xy = j.position - h * Vec3(std::cos(theta), std::sin(theta), 0);
    const double yaw = theta + DegToRad(Uniform(rng, -15, 15));
    const Mat3 R = RotationFromRpy(0, 0, yaw);
    Vec3 robot_xy = head_xy - R * robot_T_head.translation();
    if (robot_xy.x() < lo.x() + 0.3 || robot_xy.x() > hi.x() - 0.3 || robot_xy.y() < lo.y() + 0.3 ||
        robot_xy.y() > hi.y() - 0.3) {
      continue;
    }
    Pose3 world_T_robot = Pose3::Identity();
    world_T_robot.linear() = R;
    world_T_robot.translation() =
        Vec3(robot_xy.x(), robot_xy.y(), scene.world_T_robot.translation().z());
    const Pose3 world_T_head = world_T_robot * robot_T_head;
    const Vec3 p = world_T_head.inverse() * j.position;
    const auto q = truth.InverseFixate(p);
    if (!q) continue;
    const JointVector enc = truth.EncoderFromTrue(*q);
    if ((enc.array() < scene.spec.min_rad.array() + 0.05).any() ||
        (enc.array() > scene.spec.max_rad.array() - 0.05).any()) {
      continue;
    }
    bool seen = true;
    for (Side s : {Side::kLeft, Side::kRight}) {
      const CameraIntrinsics& cam = s == Side::kLeft ? scene.truth.left : scene.truth.right;
      const cad::ViewResult v = model.View(cam, world_T_head * truth.HeadTCamera(*q, s));
      seen &= Detectable(v, j.id);
    }
    if (!seen) continue;
    out->junction_id = j.id;
    out->p_in_world = j.position;
    out->world_T_robot = world_T_robot;
    return true;
  }
  return false;
}

class Sweeper {
 public:
  Sweeper(const SweepOptions& o, const SceneAndModel& loaded, SweepResult* result)
      : o_(o), loaded_(loaded), result_(result), place_rng_(DeriveSeed(o.seed, 1000)) {
    total_ = (o.distances_m.size() + o.misalignments_rad.size()) * o.trials +
             o.rendered_distances_m.size() * o.rendered_trials;
  }

  // One sweep over `values` (distances, or extra left-camera yaws at the misalignment
  // distance) on `observer`.
  void Run(Observer observer, const std::vector<double>& values, bool misalign, int trials) {
    if (values.empty() || trials == 0) return;
    const Scene& scene = loaded_.scene;
    const bool rendered = observer == Observer::kRendered;
    // The calibration "before": the scene as given.
    SimulationRig rig0(loaded_.model, scene, observer, DeriveSeed(o_.seed, rendered ? 7 : 8));
    o_.logger.Info(std::string("calibrating (") + simulation::ObserverName(observer) + ")");
    const StudyCalibration before =
        CalibrateForStudy(rig0, scene, false, DeriveSeed(o_.seed, 9), o_.logger);
    VERGE_THROW_IF(!before.ok, "calibration failed: " << before.message);
    MeasureJunctionOptions mo;
    mo.guess_sigma_m = 0.01;
    mo.guess_sigma_rad = DegToRad(0.3);
    for (JunctionMethod m : SweepMethods())
      if (misalign || m != JunctionMethod::kVergingStale) mo.methods.push_back(m);
    for (size_t vi = 0; vi < values.size(); ++vi) {
      JunctionMeasurement base;
      base.experiment = misalign ? StudyExperiment::kMisalignment : StudyExperiment::kDistance;
      base.nominal_distance_m = misalign ? o_.misalignment_distance_m : values[vi];
      base.misalignment_deg = misalign ? RadToDecimalDeg(values[vi]) : 0.0;
      Scene s = scene;
      if (base.misalignment_deg != 0.0) {
        simulation::CameraImperfection left = scene.left;
        left.mount_ypr_deg.x() += base.misalignment_deg;
        s = scene.WithImperfections(left, scene.right, scene.joint_zero);
      }
      const std::uint64_t vseed =
          DeriveSeed(o_.seed, 100 * (vi + 1) + (misalign ? 50 : 0) + (rendered ? 7 : 0));
      std::unique_ptr<SimulationRig> rig_mis;
      SimulationRig* rig = &rig0;
      StudyCalibration after = before;
      if (base.misalignment_deg != 0.0) {
        rig_mis = std::make_unique<SimulationRig>(loaded_.model, s, observer, vseed);
        rig = rig_mis.get();
        after = CalibrateForStudy(*rig, s, false, DeriveSeed(vseed, 9), o_.logger);
      }
      for (int t = 0; t < trials; ++t) {
        base.trial = t;
        JunctionTarget target;
        if (!FindPlacement(*loaded_.model, s, base.nominal_distance_m, place_rng_, &target)) {
          o_.logger.Warning("no junction placement at " + std::to_string(base.nominal_distance_m) +
                            " m");
        } else {
          for (JunctionMeasurement& m :
               MeasureJunction(*rig, s, after, &before, target, mo, base, DeriveSeed(vseed, 1 + t)))
            result_->measurements.push_back(std::move(m));
        }
        ++done_;
        if (o_.progress) o_.progress(done_, total_, "measure");
      }
    }
  }

 private:
  const SweepOptions& o_;
  const SceneAndModel& loaded_;
  SweepResult* result_;
  Rng place_rng_;
  size_t total_ = 0, done_ = 0;
};

}  // namespace

SweepResult RunSweep(const SweepOptions& options) {
  options.Validate();
  const SceneAndModel loaded = LoadSceneAndModel(options.scene_path);
  SweepResult r;
  r.options = options;
  const Scene& scene = loaded.scene;
  r.baseline_m = scene.truth.geometry.baseline_m;
  r.focal_px = scene.nominal.left.fx;
  r.vergence_resolution_rad = scene.spec.resolution_rad[measurement::kVergeLeft];
  r.centring_px = scene.centring_noise_px;
  Sweeper sweeper(options, loaded, &r);
  sweeper.Run(Observer::kSynthetic, options.distances_m, false, options.trials);
  sweeper.Run(Observer::kSynthetic, options.misalignments_rad, true, options.trials);
  sweeper.Run(Observer::kRendered, options.rendered_distances_m, false, options.rendered_trials);
  return r;
}

}  // namespace verge::evaluation
