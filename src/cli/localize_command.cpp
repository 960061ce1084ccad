// verge localize [SEQUENCE] [--method verging|photogrammetry] [--out FILE] [--truth-out FILE]
//                [--json] [--seed S]
// Runs a walk (the bundled mockup walk by default): at every stop the robot localises
// itself from the previous estimate and the odometry; prints each stop's error, status,
// junctions and times, and a summary. Exit 1 when no fix of the walk is usable.
#include <cstdio>
#include <fstream>
#include <memory>

#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/geometric_measurer.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/measurement/scene.hpp"

namespace verge::cli {
namespace {

using namespace verge::localization;

struct LocalizeArgs {
  std::string sequence;
  std::string method;
  std::string out, truth_out;
  bool json = false;
  long long seed = -1;
  bool quiet = false;
};

void WriteTum(const std::string& path, const WalkSummary& walk, bool truth) {
  std::ofstream f(path);
  VERGE_THROW_IF(!f, "cannot write " << path);
  f << "# timestamp tx ty tz qx qy qz qw (" << (truth ? "ground truth" : "estimate")
    << ", robot in the CAD frame)\n";
  for (const StopResult& s : walk.stops)
    f << TumLine(s.truth.timestamp_s, truth ? s.truth.world_T_robot : s.fix.world_T_robot) << "\n";
  VERGE_THROW_IF(!f, "error writing " << path);
}

Json StopJson(const StopResult& s) {
  Json j;
  j["t"] = s.truth.timestamp_s;
  j["status"] = LocalizationStatusName(s.fix.status);
  j["reason"] = s.fix.reason;
  j["pose"] = PoseToJson(s.fix.world_T_robot);
  j["truth"] = PoseToJson(s.truth.world_T_robot);
  j["guess"] = PoseToJson(s.guess);
  j["error_mm"] = s.error.translation_m * 1e3;
  j["error_deg"] = RadToDeg(s.error.rotation_rad);
  j["nees"] = s.nees;
  std::vector<double> cov(s.fix.covariance_xyzrpy.data(), s.fix.covariance_xyzrpy.data() + 36);
  j["covariance_xyzrpy"] = cov;  // row-major == column-major (symmetric)
  j["junctions_used"] = s.fix.junctions_used;
  j["junctions_rejected"] = s.fix.junctions_rejected;
  Json tried = Json::array();
  for (const JunctionReport& r : s.fix.junctions)
    tried.push_back({{"id", r.junction_id},
                     {"status", r.status},
                     {"d2", r.mahalanobis2},
                     {"head_time_s", r.head_time_s},
                     {"distance_m", r.distance_m}});
  j["junctions"] = tried;
  j["head_time_s"] = s.fix.head_time_s;
  j["compute_time_s"] = s.fix.compute_time_s;
  j["solver_iterations"] = s.fix.solver_iterations;
  return j;
}

int Run(const LocalizeArgs& args) {
  const std::string path = args.sequence.empty() ? DefaultSequencePath() : args.sequence;
  Sequence seq = LoadSequence(path);
  if (!args.method.empty()) seq.method = args.method;
  if (args.seed >= 0) seq.seed = static_cast<std::uint64_t>(args.seed);
  seq.Validate();
  const Logger logger = StderrLogger(args.quiet ? LogLevel::kWarning : LogLevel::kInfo);
  const measurement::Scene scene = measurement::LoadScene(seq.scene_path);
  logger.Info("loading " + scene.model_path);
  cad::ImportOptions import;
  import.unit = scene.unit;
  auto model = std::make_shared<const cad::Model>(cad::Model::Load(scene.model_path, import));
  auto map = std::make_shared<const ModelJunctionMap>(model);
  logger.Info(Format("%zu junctions, %zu lines", model->junctions().size(), model->lines().size()));

  const measurement::HeadCalibration& believed =
      seq.head_calibration == "truth" ? scene.truth : scene.nominal;
  GeometricMeasurerOptions mo;
  mo.method = seq.method;
  mo.centring_sigma_px = scene.centring_noise_px;
  mo.seed = DeriveSeed(seq.seed, 2002);
  auto measurer = std::make_shared<GeometricMeasurer>(map, scene.truth, believed, scene.spec, mo);
  LocalizerOptions lo;
  lo.max_junctions = seq.max_junctions;
  lo.max_attempts = 2 * seq.max_junctions;
  lo.selection.centring_sigma_px =
      seq.method == "verging" ? mo.centring_sigma_px : mo.detection_sigma_px;
  lo.logger = StderrLogger(LogLevel::kWarning);
  Localizer localizer(map, measurer, believed, scene.spec, lo);

  ProgressBar bar("localize", !args.quiet);
  const WalkSummary walk = RunWalk(
      seq, localizer, [&](const Pose3& p) { measurer->SetRobotPose(p); }, bar.Callback(),
      StderrLogger(LogLevel::kWarning));
  bar.Finish();

  if (!args.out.empty()) WriteTum(args.out, walk, false);
  if (!args.truth_out.empty()) WriteTum(args.truth_out, walk, true);
  if (args.json) {
    Json j;
    j["sequence"] = path;
    j["method"] = seq.method;
    j["measurement"] = "geometric simulation of the fixation noise model";
    j["head_calibration"] = seq.head_calibration;
    j["seed"] = seq.seed;
    Json stops = Json::array();
    for (const StopResult& s : walk.stops) stops.push_back(StopJson(s));
    j["stops"] = stops;
    j["summary"] = {{"ok", walk.ok},
                    {"degraded", walk.degraded},
                    {"lost", walk.lost},
                    {"rejected", walk.rejected},
                    {"rms_translation_mm", walk.rms_translation_m * 1e3},
                    {"rms_rotation_deg", RadToDeg(walk.rms_rotation_rad)},
                    {"predicted_translation_mm", walk.predicted_translation_m * 1e3},
                    {"predicted_rotation_deg", RadToDeg(walk.predicted_rotation_rad)},
                    {"mean_nees", walk.mean_nees},
                    {"head_time_s", walk.head_time_s},
                    {"compute_time_s", walk.compute_time_s}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf(
        "# %s: method %s, head model %s, seed %llu (geometric simulation of the "
        "fixation noise model)\n",
        path.c_str(), seq.method.c_str(), seq.head_calibration.c_str(),
        static_cast<unsigned long long>(seq.seed));
    std::printf("%4s %8s %-9s %9s %9s %8s %8s %5s %5s %7s %9s\n", "stop", "t_s", "status", "err_mm",
                "err_deg", "sig_mm", "sig_deg", "used", "rej", "head_s", "compute_ms");
    for (size_t k = 0; k < walk.stops.size(); ++k) {
      const StopResult& s = walk.stops[k];
      const double st = std::sqrt(std::max(0.0, s.fix.covariance.topLeftCorner<3, 3>().trace()));
      const double sr =
          std::sqrt(std::max(0.0, s.fix.covariance.bottomRightCorner<3, 3>().trace()));
      std::printf("%4zu %8.1f %-9s %9.3f %9.4f %8.3f %8.4f %5zu %5zu %7.2f %9.1f\n", k,
                  s.truth.timestamp_s, LocalizationStatusName(s.fix.status),
                  s.error.translation_m * 1e3, RadToDeg(s.error.rotation_rad), st * 1e3,
                  RadToDeg(sr), s.fix.junctions_used.size(), s.fix.junctions_rejected.size(),
                  s.fix.head_time_s, s.fix.compute_time_s * 1e3);
      if (!s.fix.usable()) std::printf("     reason: %s\n", s.fix.reason.c_str());
    }
    std::printf("summary: %s\n", walk.BriefReport().c_str());
  }
  return walk.failed() ? 1 : 0;
}

}  // namespace

CommandJob SetupLocalize(CLI::App& sub) {
  auto args = std::make_shared<LocalizeArgs>();
  sub.add_option("sequence", args->sequence,
                 "Sequence file (JSON, docs/localization.md); default: the bundled mockup walk");
  sub.add_option("--method", args->method, "verging or photogrammetry (default: the sequence's)")
      ->check(CLI::IsMember({"verging", "photogrammetry"}));
  sub.add_option("--out", args->out, "Write the estimated trajectory (TUM format)");
  sub.add_option("--truth-out", args->truth_out, "Write the ground-truth trajectory (TUM format)");
  sub.add_flag("--json", args->json, "Print the results as JSON");
  sub.add_option("--seed", args->seed, "Seed of the odometry and measurement noise")
      ->check(CLI::NonNegativeNumber);
  sub.add_flag("-q,--quiet", args->quiet, "No progress or info messages");
  return [args]() { return Run(*args); };
}

}  // namespace verge::cli
