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

// The user's calibration of "rig" (CalibrateAsUser with its defaults, as `verge calibrate`
// runs it: the cameras with the stereo baseline, section II.B and the mounts). `rig` is used
// only for "rig"; *failure says why its calibration failed ("" when it succeeded).
HeadCalibration Believe(SimulationRig* rig, const simulation::Scene& scene, const EngineOptions& o,
                        std::string* failure) {
  if (o.head_calibration == "truth") return scene.truth;
  if (o.head_calibration == "nominal") return scene.nominal;
  if (o.head_calibration == "given") return o.given_belief;
  const std::uint64_t seed = DeriveSeed(o.seed, 2);
  UserCalibrationOptions uo;
  uo.camera_seed = seed;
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
      SimulationRig rig(env.model, scene, Observer::kSynthetic, RigSeed(o), o.rig, o.world);
      belief_ = Believe(&rig, scene, o, &calibration_failure_);
    } else {
      belief_ = Believe(nullptr, scene, o, &calibration_failure_);
    }
    simulation::GeometricMeasurerOptions mo;
    mo.method = o.method;
    mo.centring_sigma_px = scene.centring_noise_px;
    mo.seed = o.measurer_seed != 0 ? o.measurer_seed : DeriveSeed(o.seed, 3);
    measurer_ = std::make_shared<simulation::GeometricMeasurer>(
        o.world ? o.world->map : env.map, scene.truth, belief_, scene.spec, mo);
  }
  std::shared_ptr<localization::JunctionMeasurer> measurer() override { return measurer_; }
  void SetRobotPose(const Pose3& world_T_robot) override { measurer_->SetRobotPose(world_T_robot); }
  const HeadCalibration& belief() const override { return belief_; }

 private:
  HeadCalibration belief_;
  std::shared_ptr<simulation::GeometricMeasurer> measurer_;
};

// The rig's junction detectors (SimulationRig::MakeJunctionDetector) with the belief of the
// trial, each detector with its own stream: the n-th detector made draws from
// DeriveSeed(seed, n).
class RigDetectors : public localization::JunctionDetectorSource {
 public:
  RigDetectors(SimulationRig* rig, HeadCalibration belief, std::uint64_t seed)
      : rig_(rig), belief_(std::move(belief)), seed_(seed) {}
  std::unique_ptr<measurement::JunctionDetector> MakeDetector(
      int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_estimate) override {
    return rig_->MakeJunctionDetector(junction_id, p_in_world, world_T_head_estimate, belief_,
                                      DeriveSeed(seed_, made_++));
  }

 private:
  SimulationRig* rig_;  // outlives this object (both belong to one LoopTrial)
  HeadCalibration belief_;
  std::uint64_t seed_;
  std::uint64_t made_ = 0;
};

class LoopTrial : public TrialMeasurer {
 public:
  LoopTrial(Observer observer, const EngineOptions& o, const BenchEnvironment& env,
            const simulation::Scene& scene)
      : rig_(env.model, scene, observer, RigSeed(o), o.rig, o.world) {
    const std::uint64_t seed = o.seed;
    belief_ = Believe(&rig_, scene, o, &calibration_failure_);
    // The library's head measurers (the closed loop, or one photogrammetry shot) on the
    // rig's head. Synthetic: the rig's detector (the truth projected, with its own noise
    // stream per junction). Rendered: the CAD junction tracker on the images, which the
    // measurers make themselves (with the tracker window widened to their search region).
    // Both use the scene's centring noise as the detector's accuracy.
    localization::HeadMeasurerOptions ho;
    ho.centring_sigma_px = scene.centring_noise_px;
    // The synthetic observer's detectors come from the rig (truth projection plus noise);
    // on rendered images the measurers build their own CAD tracker.
    std::shared_ptr<localization::JunctionDetectorSource> detectors;
    if (observer == Observer::kSynthetic)
      detectors = std::make_shared<RigDetectors>(&rig_, belief_, DeriveSeed(seed, 3));
    if (o.method == localization::Method::kVerging) {
      measurer_ = std::make_shared<localization::VergingMeasurer>(env.model, rig_.head(), belief_,
                                                                  ho, detectors);
    } else {
      measurer_ = std::make_shared<localization::PhotogrammetryMeasurer>(env.model, rig_.head(),
                                                                         belief_, ho, detectors);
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
  VERGE_THROW_IF(options.method != localization::Method::kVerging &&
                     options.method != localization::Method::kPhotogrammetry,
                 "unknown method " << static_cast<int>(options.method));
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
