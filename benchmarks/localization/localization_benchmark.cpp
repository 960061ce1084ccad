// The localiser's compute without images, on both bundled environments (Arg 0: the
// mockup, Arg 1: the tank): one tracked fix on the geometric measurer (prediction and
// D-optimal selection, the fine stage's re-solves with covariance and the calibration
// nuisance), the candidate prediction alone, and the library peer on the same number of
// points: Eigen::umeyama, the closed-form rigid fit of as many 3-D points as the fix used
// (what a fit without covariances, planning or outlier tests costs).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "verge/common/random.hpp"
#include "verge/common/tangent.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/scene_and_model.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/selection.hpp"
#include "verge/simulation/geometric_measurer.hpp"

namespace verge {
namespace {

const evaluation::SceneAndModel& Environment(int which) {
  static const evaluation::SceneAndModel mockup =
      evaluation::LoadSceneAndModel(std::string(VERGE_DATASETS_DIR) + "/mockup/scene.json");
  static const evaluation::SceneAndModel tank =
      evaluation::LoadSceneAndModel(std::string(VERGE_DATASETS_DIR) + "/tank/scene.json");
  return which == 0 ? mockup : tank;
}

// The robot at the scene's pose, its estimate 1 cm / 0.3 deg off with a 2 cm / 0.6 deg
// covariance (a tracked stop), the head believed as it is.
void BM_GeometricTrackedFix(benchmark::State& state) {
  const evaluation::SceneAndModel& env = Environment(static_cast<int>(state.range(0)));
  simulation::GeometricMeasurerOptions mo;
  mo.seed = 1;
  auto measurer = std::make_shared<simulation::GeometricMeasurer>(
      env.map, env.scene.truth, env.scene.truth, env.scene.spec, mo);
  measurer->SetRobotPose(env.scene.world_T_robot);
  localization::Localizer localizer(env.map, measurer, env.scene.truth, env.scene.spec, {});
  const Vec6 off = (Vec6() << 0.01, -0.005, 0.0, 0.0, 0.0, DegToRad(0.3)).finished();
  int used = 0, fixes = 0;
  for (auto _ : state) {
    localizer.SetEstimate(PoseFromTangent(env.scene.world_T_robot, off),
                          localization::DiagonalCovariance(0.02, DegToRad(0.6)));
    const localization::LocalizationSummary s = localizer.LocalizeTracked();
    benchmark::DoNotOptimize(s.world_T_robot);
    used += static_cast<int>(s.junctions_used.size());
    ++fixes;
  }
  state.counters["junctions_used"] = fixes ? static_cast<double>(used) / fixes : 0.0;
}
BENCHMARK(BM_GeometricTrackedFix)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Every junction of the map tested for a fixation from the scene's pose (the inverse
// kinematics, joint range, isolation, visibility, branch lengths, information).
void BM_PredictCandidates(benchmark::State& state) {
  const evaluation::SceneAndModel& env = Environment(static_cast<int>(state.range(0)));
  size_t n = 0;
  for (auto _ : state) {
    const auto c = localization::PredictCandidates(*env.map, env.scene.truth, env.scene.spec,
                                                   env.scene.world_T_robot, {}, {});
    n = c.size();
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["candidates"] = static_cast<double>(n);
  state.counters["junctions"] = static_cast<double>(env.map->junctions().size());
}
BENCHMARK(BM_PredictCandidates)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// Eigen::umeyama on 12 junctions of the map (the fix's count) seen from the scene's pose
// with 0.5 mm of noise.
void BM_EigenUmeyamaPeer(benchmark::State& state) {
  const evaluation::SceneAndModel& env = Environment(static_cast<int>(state.range(0)));
  const int n = 12;
  Eigen::Matrix3Xd world(3, n), robot(3, n);
  Rng rng(1);
  const auto& junctions = env.map->junctions();
  for (int i = 0; i < n; ++i) {
    world.col(i) = junctions[(i * junctions.size()) / n].p_in_world;
    robot.col(i) = env.scene.world_T_robot.inverse() * world.col(i) +
                   5e-4 * Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
  }
  for (auto _ : state) {
    const Eigen::Matrix4d T = Eigen::umeyama(robot, world, false);
    benchmark::DoNotOptimize(T.data());
  }
}
BENCHMARK(BM_EigenUmeyamaPeer)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace verge

BENCHMARK_MAIN();
