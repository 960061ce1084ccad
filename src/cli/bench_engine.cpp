#include "bench_engine.hpp"

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/localization/geometric_measurer.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/photogrammetry.hpp"
#include "verge/measurement/simulation_rig.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::cli::bench {

using localization::JunctionMeasurement;
using localization::MeasureStatus;
using measurement::HeadCalibration;
using measurement::JointVector;
using measurement::Observer;
using measurement::SimulationRig;

std::vector<std::string> EngineNames() { return {"geometric", "synthetic", "rendered"}; }

BenchEnvironment LoadEnvironment(const std::string& scene_path) {
  BenchEnvironment env;
  env.scene = measurement::LoadScene(scene_path);
  cad::ImportOptions import;
  import.unit = env.scene.unit;
  env.model = std::make_shared<const cad::Model>(cad::Model::Load(env.scene.model_path, import));
  env.map = std::make_shared<const localization::ModelJunctionMap>(env.model);
  return env;
}

namespace {

// What the software believes about the head, calibrated on `rig` as section II.B says
// (hard stops, three-crosses plate); photogrammetry also calibrates its cameras
// (checkerboard views, cv::calibrateCamera) at the parallel setting it will shoot with.
HeadCalibration Believe(SimulationRig& rig, const measurement::Scene& scene,
                        const std::string& mode, const std::string& method, std::uint64_t seed,
                        const Logger& logger) {
  if (mode == "truth") return scene.truth;
  if (mode == "nominal") return scene.nominal;
  // As `verge calibrate`: the cameras first (checkerboards at the nominal parallel
  // setting), then section II.B with the calibrated intrinsics.
  HeadCalibration believed = scene.nominal;
  const measurement::CameraCalibrationSet cs =
      rig.CalibrateCameras(scene.nominal, Vec2::Zero(), seed);
  if (cs.left.ok && cs.right.ok) {
    believed.left = cs.left.intrinsics;
    believed.right = cs.right.intrinsics;
  } else {
    logger.Warning("camera calibration failed (" + cs.message + "); nominal intrinsics");
  }
  const measurement::HeadCalibrationSummary hs =
      rig.CalibrateHead(believed, measurement::VergenceCalibrationOptions{});
  if (!hs.ok) {
    logger.Warning("head calibration failed (" + hs.message + "); the trial uses the nominal head");
    return believed;
  }
  if (method == "verging") return hs.calibrated;
  // Photogrammetry keeps its cameras at the parallel setting it was calibrated at
  // (vergence encoders 0) and takes the pan/tilt zeros from the hard stops.
  HeadCalibration belief = believed;
  belief.geometry.joint_zero[measurement::kPan] = hs.hard_stops.joint_zero[measurement::kPan];
  belief.geometry.joint_zero[measurement::kTilt] = hs.hard_stops.joint_zero[measurement::kTilt];
  return belief;
}

// The real measurement code behind the localiser's interface: the closed verging loop, or a
// photogrammetry shot at the parallel setting, on the rig's head.
class LoopMeasurer : public localization::JunctionMeasurer {
 public:
  LoopMeasurer(SimulationRig* rig, std::string method, HeadCalibration belief, double sigma_px,
               std::uint64_t seed)
      : rig_(rig),
        method_(std::move(method)),
        belief_(std::move(belief)),
        sigma_px_(sigma_px),
        seed_(seed) {}
  std::string method() const override { return method_; }
  JointVector CurrentEncoders() const override { return rig_->head().ReadEncoders(); }

  JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                              const Pose3& world_T_head_estimate) override {
    JunctionMeasurement out;
    const double t0 = rig_->head().HeadTime();
    const Vec3 p_pred = world_T_head_estimate.inverse() * p_in_world;
    std::unique_ptr<measurement::JunctionDetector> det = rig_->MakeJunctionDetector(
        junction_id, p_in_world, world_T_head_estimate, belief_, DeriveSeed(seed_, counter_++));
    if (method_ == "verging") {
      measurement::VergeOptions vo;
      vo.junction_id = junction_id;
      vo.centring_sigma_px = sigma_px_;
      const measurement::VergeSummary vs =
          measurement::Verge(rig_->head(), *det, belief_, p_pred, vo);
      out.iterations = vs.iterations;
      out.message = vs.message;
      switch (vs.status) {
        case measurement::VergeStatus::kConverged:
          out.status = MeasureStatus::kOk;
          break;
        case measurement::VergeStatus::kNotConverged:
          out.status = MeasureStatus::kNotConverged;
          break;
        case measurement::VergeStatus::kJointLimit:
          out.status = MeasureStatus::kJointLimit;
          break;
        case measurement::VergeStatus::kHeadFault:
          out.status = MeasureStatus::kHeadFault;
          break;
        default:
          out.status = MeasureStatus::kNotFound;
          break;
      }
      if (out.status == MeasureStatus::kOk) {
        out.kind = localization::PoseMeasurement::Kind::kBearing;
        out.bearing = vs.observation;
        out.bearing.junction_id = junction_id;
        out.bearing.method = method_;
      }
    } else {
      Vec2 pl, pr;
      JointVector enc;
      std::string message;
      const Vec2 parallel = Vec2::Zero();  // the setting the cameras were calibrated at
      if (rig_->ShootParallel(*det, belief_, p_pred, parallel, &pl, &pr, &enc, &message)) {
        out.status = MeasureStatus::kOk;
        out.kind = localization::PoseMeasurement::Kind::kBearing;
        out.bearing = measurement::PhotogrammetryBearing(
            belief_, enc, rig_->head().spec().resolution_rad, pl, pr, sigma_px_);
        out.bearing.junction_id = junction_id;
        out.bearing.method = method_;
        out.iterations = 1;
      } else {
        out.message = message;
        out.status = message.find("JOINT_LIMIT") != std::string::npos ? MeasureStatus::kJointLimit
                     : message.find("not found") != std::string::npos ? MeasureStatus::kNotFound
                     : message.find("aimed") != std::string::npos     ? MeasureStatus::kNotFound
                                                                      : MeasureStatus::kHeadFault;
      }
    }
    out.head_time_s = rig_->head().HeadTime() - t0;
    return out;
  }

 private:
  SimulationRig* rig_;
  std::string method_;
  HeadCalibration belief_;
  double sigma_px_;
  std::uint64_t seed_;
  std::uint64_t counter_ = 0;
};

class GeometricTrial : public TrialMeasurer {
 public:
  GeometricTrial(const std::string& method, const BenchEnvironment& env,
                 const measurement::Scene& scene, const std::string& mode, std::uint64_t seed,
                 const Logger& logger) {
    {
      SimulationRig rig(env.model, scene, Observer::kSynthetic, DeriveSeed(seed, 1));
      belief_ = Believe(rig, scene, mode, method, DeriveSeed(seed, 2), logger);
    }
    localization::GeometricMeasurerOptions mo;
    mo.method = method;
    mo.centring_sigma_px = scene.centring_noise_px;
    mo.seed = DeriveSeed(seed, 3);
    measurer_ = std::make_shared<localization::GeometricMeasurer>(env.map, scene.truth, belief_,
                                                                  scene.spec, mo);
  }
  std::shared_ptr<localization::JunctionMeasurer> measurer() override { return measurer_; }
  void SetRobotPose(const Pose3& world_T_robot) override { measurer_->SetRobotPose(world_T_robot); }
  const HeadCalibration& belief() const override { return belief_; }

 private:
  HeadCalibration belief_;
  std::shared_ptr<localization::GeometricMeasurer> measurer_;
};

class LoopTrial : public TrialMeasurer {
 public:
  LoopTrial(Observer observer, const std::string& method, const BenchEnvironment& env,
            const measurement::Scene& scene, const std::string& mode, std::uint64_t seed,
            const Logger& logger)
      : rig_(env.model, scene, observer, DeriveSeed(seed, 1)) {
    belief_ = Believe(rig_, scene, mode, method, DeriveSeed(seed, 2), logger);
    // Photogrammetry detects the junction once per shot; verging centres it over several
    // frames: both use the scene's centring noise as the detector's accuracy.
    measurer_ = std::make_shared<LoopMeasurer>(&rig_, method, belief_, scene.centring_noise_px,
                                               DeriveSeed(seed, 3));
  }
  std::shared_ptr<localization::JunctionMeasurer> measurer() override { return measurer_; }
  void SetRobotPose(const Pose3& world_T_robot) override { rig_.SetRobotPose(world_T_robot); }
  const HeadCalibration& belief() const override { return belief_; }

 private:
  SimulationRig rig_;
  HeadCalibration belief_;
  std::shared_ptr<LoopMeasurer> measurer_;
};

}  // namespace

std::unique_ptr<TrialMeasurer> MakeTrialMeasurer(const std::string& engine,
                                                 const std::string& method,
                                                 const BenchEnvironment& env,
                                                 const measurement::Scene& scene,
                                                 const std::string& head_calibration,
                                                 std::uint64_t seed, const Logger& logger) {
  if (engine == "geometric")
    return std::make_unique<GeometricTrial>(method, env, scene, head_calibration, seed, logger);
  if (engine == "synthetic")
    return std::make_unique<LoopTrial>(Observer::kSynthetic, method, env, scene, head_calibration,
                                       seed, logger);
  if (engine == "rendered")
    return std::make_unique<LoopTrial>(Observer::kRendered, method, env, scene, head_calibration,
                                       seed, logger);
  throw Error("--engine: unknown engine '" + engine + "' (geometric, synthetic, rendered)");
}

}  // namespace verge::cli::bench
