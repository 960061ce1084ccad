// The measurement engines: what stands behind the JunctionMeasurer of a localisation run,
// and what the software believes about the head.
//  * "geometric": simulation::GeometricMeasurer (no images; the exact noise model the
//    covariances claim, the true head's kinematics and joint zeros).
//  * "synthetic": the real verging loop (measurement::Verge) and the real photogrammetry
//    shot (SimulationRig::ShootParallel + PhotogrammetryBearing) on a GeometricHead, whose
//    detector projects the truth through the TRUE cameras (with their misalignment, focal
//    mismatch and distortion) plus the scene's centring noise.
//  * "rendered": the same loop on the SimulatedHead's rendered images with the CAD junction
//    tracker the measurers make with their own tracker options (slow: seconds per junction).
// `verge bench` makes one engine per trial and method; `verge localize` makes one for its
// walk. Every engine owns its head, rig and random streams:
// nothing is shared between threads but the immutable model, map and scene.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "verge/common/log.hpp"
#include "verge/evaluation/scene_and_model.hpp"
#include "verge/localization/measurer.hpp"
#include "verge/localization/method.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

// The scene, model and map an engine measures in.
using BenchEnvironment = SceneAndModel;
inline BenchEnvironment LoadEnvironment(const std::string& scene_path) {
  return LoadSceneAndModel(scene_path);
}

class TrialMeasurer {
 public:
  virtual ~TrialMeasurer() = default;
  virtual std::shared_ptr<localization::JunctionMeasurer> measurer() = 0;
  // Ground truth: where the simulated robot stands.
  virtual void SetRobotPose(const Pose3& world_T_robot) = 0;
  // What the software believes about the head (after the calibration of `head_calibration`).
  virtual const measurement::HeadCalibration& belief() const = 0;
  // Why the calibration behind belief() failed ("" when it succeeded or none was run): a
  // head whose calibration failed is not to be walked with (the bench records its fixes as
  // CALIBRATION_FAILED), and belief() is then only the best guess so far.
  const std::string& calibration_failure() const { return calibration_failure_; }

 protected:
  std::string calibration_failure_;
};

struct EngineOptions {
  std::string engine = "geometric";  // one of EngineNames()
  localization::Method method = localization::Method::kVerging;
  // The belief: "rig" = CalibrateAsUser on this engine's rig (the walk preset: no stereo
  // baseline, with the mount step), "truth", "nominal", or "given" = `given_belief`.
  std::string head_calibration = "rig";
  measurement::HeadCalibration given_belief;
  std::uint64_t seed = 1;  // the rig, calibration and detector streams derive from it
  // The geometric measurer's stream; 0 = DeriveSeed(seed, 3).
  std::uint64_t measurer_seed = 0;
  // The rig's streams (the rendered head's noise, the geometric head's, the calibration
  // targets'): DeriveSeed(seed, 1) by default; set: this seed (`verge localize` gives the
  // scene's own, the streams of a SimulatedHead made from the scene alone).
  std::optional<std::uint64_t> rig_seed;
  // Where the calibration rig puts its targets ("rig" belief).
  simulation::RigOptions rig;
  // The structure as built (simulation/as_built.hpp): rendered and measured instead of the
  // CAD model when given (the software still reads the CAD model of the environment).
  std::shared_ptr<const simulation::AsBuiltWorld> world;
  Logger logger;
};

// `scene`: the scene whose truth is the real head (a trial's draw of imperfections).
// Throws verge::Error on an unknown engine.
std::unique_ptr<TrialMeasurer> MakeEngine(const EngineOptions& options, const SceneAndModel& env,
                                          const simulation::Scene& scene);

std::vector<std::string> EngineNames();

}  // namespace verge::evaluation
