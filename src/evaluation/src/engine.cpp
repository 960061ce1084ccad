#include "verge/evaluation/engine.hpp"

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/evaluation/user_calibration.hpp"
#include "verge/localization/head_measurers.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/geometric_measurer.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

using localization::JunctionMeasurement;
using localization::MeasureStatus;
using measurement::HeadCalibration;
using measurement::JointVector;
using simulation::Observer;
using simulation::SimulationRig;

std::vector<std::string> EngineNames() { return {"geometric", "synthetic", "rendered"}; }

namespace {

std::uint64_t RigSeed(const EngineOptions& o) {
  return o.rig_seed ? *o.rig_seed : DeriveSeed(o.seed, 1);
}

// The walk preset of the user's calibration: the cameras, section II.B and the mounts, with
// the nominal baseline. `rig` is used only for "rig"; *failure says why its calibration
// failed ("" when it succeeded).
HeadCalibration Believe(SimulationRig* rig, const simulation::Scene& scene, const EngineOptions& o,
                        std::string* failure) {
  if (o.head_calibration == "truth") return scene.truth;
  if (o.head_calibration == "nominal") return scene.nominal;
  if (o.head_calibration == "given") return o.given_belief;
  const std::uint64_t seed = DeriveSeed(o.seed, 2);
  UserCalibrationOptions uo;
  uo.camera_seed = seed;
  uo.stereo_baseline = false;
  uo.calibrate_mounts = true;
  uo.mounts.seed = DeriveSeed(seed, 7);
  uo.logger = o.logger;
  const UserCalibration cal = CalibrateAsUser(*rig, scene, uo);
  if (!cal.ok) *failure = cal.message.empty() ? "head calibration failed" : cal.message;
  return cal.calibrated;
}

class GeometricTrial : public TrialMeasurer {
 public:
  GeometricTrial(const EngineOptions& o, const BenchEnvironment& env,
                 const simulation::Scene& scene) {
    if (o.head_calibration == "rig") {
      SimulationRig rig(env.model, scene, Observer::kSynthetic, RigSeed(o), o.rig);
      belief_ = Believe(&rig, scene, o, &calibration_failure_);
    } else {
      belief_ = Believe(nullptr, scene, o, &calibration_failure_);
    }
    simulation::GeometricMeasurerOptions mo;
    mo.method = o.method;
    mo.centring_sigma_px = scene.centring_noise_px;
    mo.seed = o.measurer_seed != 0 ? o.measurer_seed : DeriveSeed(o.seed, 3);
    measurer_ = std::make_shared<simulation::GeometricMeasurer>(env.map, scene.truth, belief_,
                                                                scene.spec, mo);
  }
  std::shared_ptr<localization::JunctionMeasurer> measurer() override { return measurer_; }
  void SetRobotPose(const Pose3& world_T_robot) override { measurer_->SetRobotPose(world_T_robot); }
  const HeadCalibration& belief() const override { return belief_; }

 private:
  HeadCalibration belief_;
  std::shared_ptr<simulation::GeometricMeasurer> measurer_;
};

class LoopTrial : public TrialMeasurer {
 public:
  LoopTrial(Observer observer, const EngineOptions& o, const BenchEnvironment& env,
            const simulation::Scene& scene)
      : rig_(env.model, scene, observer, RigSeed(o), o.rig) {
    const std::string& method = o.method;
    const std::uint64_t seed = o.seed;
    belief_ = Believe(&rig_, scene, o, &calibration_failure_);
    // The library's head measurers (the closed loop, or one photogrammetry shot) on the
    // rig's head. Synthetic: the rig's detector (the truth projected, with its own noise
    // stream per junction). Rendered: the CAD junction tracker on the images, which the
    // measurers make themselves (with the tracker window widened to their search region).
    // Both use the scene's centring noise as the detector's accuracy.
    localization::HeadMeasurerOptions ho;
    ho.centring_sigma_px = scene.centring_noise_px;
    if (observer == Observer::kSynthetic) {
      SimulationRig* rig = &rig_;
      const HeadCalibration belief = belief_;
      const std::uint64_t detector_seed = DeriveSeed(seed, 3);
      auto counter = std::make_shared<std::uint64_t>(0);
      ho.detector_factory = [rig, belief, detector_seed, counter](int id, const Vec3& p_in_world,
                                                                  const Pose3& world_T_head) {
        return rig->MakeJunctionDetector(id, p_in_world, world_T_head, belief,
                                         DeriveSeed(detector_seed, (*counter)++));
      };
    }
    if (method == "verging") {
      measurer_ =
          std::make_shared<localization::VergingMeasurer>(env.model, rig_.head(), belief_, ho);
    } else {
      measurer_ = std::make_shared<localization::PhotogrammetryMeasurer>(env.model, rig_.head(),
                                                                         belief_, ho);
    }
  }
  std::shared_ptr<localization::JunctionMeasurer> measurer() override { return measurer_; }
  void SetRobotPose(const Pose3& world_T_robot) override { rig_.SetRobotPose(world_T_robot); }
  const HeadCalibration& belief() const override { return belief_; }

 private:
  SimulationRig rig_;
  HeadCalibration belief_;
  std::shared_ptr<localization::JunctionMeasurer> measurer_;
};

}  // namespace

std::unique_ptr<TrialMeasurer> MakeEngine(const EngineOptions& options, const SceneAndModel& env,
                                          const simulation::Scene& scene) {
  VERGE_THROW_IF(options.method != "verging" && options.method != "photogrammetry",
                 "unknown method '" << options.method << "' (verging, photogrammetry)");
  VERGE_THROW_IF(
      options.head_calibration != "rig" && options.head_calibration != "truth" &&
          options.head_calibration != "nominal" && options.head_calibration != "given",
      "unknown head calibration '" << options.head_calibration << "' (rig, truth, nominal, given)");
  if (options.engine == "geometric") return std::make_unique<GeometricTrial>(options, env, scene);
  if (options.engine == "synthetic")
    return std::make_unique<LoopTrial>(Observer::kSynthetic, options, env, scene);
  if (options.engine == "rendered")
    return std::make_unique<LoopTrial>(Observer::kRendered, options, env, scene);
  throw Error("--simulation: unknown kind '" + options.engine +
              "' (geometric, synthetic, rendered)");
}

}  // namespace verge::evaluation
