// verge localize [SEQUENCE] [--method verging|photogrammetry] [--out FILE] [--truth-out FILE]
//                [--json] [--seed S] [--simulation rendered|geometric] [--plot FILE.png]
//                [--target-sigma 1mm,0.02deg] [--head-budget 5s] [--time-plot FILE.png]
//                [--model-tolerance 3mm,0.2deg] [--survey DIR] [--plan per-second]
//                [--recover 2m,45deg[,2deg]] [--check-lines]
// Runs a walk (the bundled mockup walk by default): at every stop the robot localises
// itself from the previous estimate and the odometry; prints each stop's error, status,
// junctions and times, and a summary. Exit 1 when no fix of the walk is usable.
// --simulation rendered (default): the simulated head renders the CAD model with the
// scene's imperfections and the full chain runs on the images (CAD prediction, SUSAN,
// Hough, junction tracker, closed loop or one stereo shot). geometric: the fixations are
// drawn from the measurement noise model, no images (fast, for Monte Carlo).
// --target-sigma / --head-budget: anytime localisation (LocalizerOptions): each fix stops
// measuring once its predicted sigma meets the target or its head time is spent. Every fix
// reports its head time beside the motion bound of the junctions it visited (the joints'
// minimal trapezoidal times plus one frame a junction); --time-plot draws the anytime curve
// (error and predicted sigma of each fix after every solve, against its head time).
// --recover 2m,45deg[,2deg]: after an unusable fix the stop is localised again from an
// estimate that much wider on x and y, yaw, roll and pitch (LocalizerOptions::lost_sigma_*,
// recover_in_place): a robot carried while its odometry saw nothing.
// --check-lines: the coarse stage matches measured junctions by their lines as well as by
// their positions (CoarseOptions::check_lines).
// --plan per-second: each fix plans its visits by information per second of head time,
// looks before slewing and learns each junction's miss rate (LocalizerOptions::plan).
// --survey DIR: the as-built survey of the walk (localization/survey.hpp, survey_report.hpp):
// each part's offset from the CAD pooled over the fixes, flagged where it departs from the
// model tolerance.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "plot.hpp"
#include "survey_report.hpp"
#include "top_view.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/engine.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/localization/survey.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/simulation/geometric_measurer.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::cli {
namespace {

using namespace verge::localization;
using namespace verge::simulation;

struct LocalizeArgs {
  std::string sequence;
  std::string method;
  std::string out, truth_out;
  bool json = false;
  long long seed = -1;
  bool quiet = false;
  std::string simulation = "rendered";
  std::string plot;
  std::string head_calibration;  // empty: the sequence's
  bool refine_calibration = false;
  std::string target_sigma;     // "1mm,0.02deg": either or both
  std::string head_budget;      // "5s"
  std::string model_tolerance;  // "3mm,0.2deg", "none"; empty: the scene's
  std::string time_plot;
  std::string survey;  // folder for the as-built survey
  std::string plan = "d-optimal";
  std::string recover;       // "2m,45deg": LocalizerOptions::lost_sigma_*
  bool check_lines = false;  // CoarseOptions::check_lines
};

// --target-sigma: a length, an angle, or both, comma-separated, each with its unit.
void ParseTargetSigma(const std::string& text, LocalizerOptions* lo) {
  ForEachQuantity(
      text, "--target-sigma", "1mm or 0.02deg", "1mm,0.02deg",
      [lo](const std::string& token, double value, QuantityKind kind) {
        VERGE_THROW_IF(!(value > 0), "--target-sigma: '" << token << "' must be positive");
        if (kind == QuantityKind::kLength) {
          lo->target_sigma_translation_m = value;
        } else if (kind == QuantityKind::kAngle) {
          lo->target_sigma_rotation_rad = value;
        } else {
          throw Error("--target-sigma: '" + token + "' is a time; give a length, an angle or both");
        }
      });
}

// One point of a fix's progress: its translation error against the truth and its predicted
// 1-sigma radius (sqrt of the trace of the translation block), mm.
double ProgressErrorMm(const FixProgress& p, const Pose3& world_T_robot_truth) {
  return PoseDifference(p.world_T_robot, world_T_robot_truth).translation_m * 1e3;
}
double ProgressSigmaMm(const FixProgress& p) {
  return std::sqrt(std::max(0.0, p.covariance.topLeftCorner<3, 3>().trace())) * 1e3;
}

// The anytime curve: for every stop whose fine stage solved, the translation error and the
// predicted sigma after each solve against the head time that fine stage had spent.
void WriteTimePlot(const std::string& path, const WalkSummary& walk) {
  Plot plot;
  plot.title = "verge localize: anytime curve (solid: error, dashed: predicted sigma)";
  plot.xlabel = "head time of the fine stage that made the fix (s)";
  plot.ylabel = "translation (mm)";
  plot.log_y = true;
  for (size_t k = 0; k < walk.stops.size(); ++k) {
    const StopResult& s = walk.stops[k];
    if (s.fix.progress.empty()) continue;
    PlotSeries error, sigma;
    error.name = "stop " + std::to_string(k);
    error.color = sigma.color = PaletteColor(k);
    sigma.style = PlotSeries::Style::kDashed;
    for (const FixProgress& p : s.fix.progress) {
      error.x.push_back(p.head_time_s);
      sigma.x.push_back(p.head_time_s);
      error.y.push_back(ProgressErrorMm(p, s.truth.world_T_robot));
      sigma.y.push_back(ProgressSigmaMm(p));
    }
    plot.series.push_back(error);
    plot.series.push_back(sigma);
  }
  VERGE_THROW_IF(plot.series.empty(), "--time-plot: no fix of the walk was solved");
  // From zero: no fix exists before the first solve.
  plot.x_min = 0.0;
  for (const PlotSeries& series : plot.series)
    for (double x : series.x) plot.x_max = std::max(plot.x_max, 1.05 * x);
  WritePlotPng(plot, path);
}

// The top view of the walk: CAD lines, true and estimated trajectories, ellipses.
void WriteTopView(const std::string& path, const cad::Model& model, const WalkSummary& walk,
                  const std::string& method) {
  TopViewTrack truth, est;
  truth.name = "truth";
  est.name = method + " estimate";
  est.color = {200, 60, 20};
  for (const StopResult& s : walk.stops) {
    truth.xy.push_back(s.truth.world_T_robot.translation().head<2>());
    if (!s.fix.usable()) continue;
    est.xy.push_back(s.fix.world_T_robot.translation().head<2>());
    est.covariance_xy.push_back(s.fix.covariance.topLeftCorner<2, 2>());
  }
  WritePlotPng(
      TopViewPlot(model, {est, truth}, "verge localize: CAD lines, true and estimated walk"), path);
}

void WriteTum(const std::string& path, const WalkSummary& walk, bool truth) {
  std::ofstream f(path);
  VERGE_THROW_IF(!f, "cannot write " << path);
  f << "# timestamp tx ty tz qx qy qz qw ("
    << (truth ? "ground truth, every stop" : "estimate, usable fixes only (OK, DEGRADED)")
    << ", robot in the CAD frame)\n";
  // LOST and REJECTED stops carry the guess, not a fix: they stay out of the estimate file
  // (evo would score them as poses) and are in the JSON with their status.
  for (const StopResult& s : walk.stops) {
    if (!truth && !s.fix.usable()) continue;
    f << TumLine(s.truth.timestamp_s, truth ? s.truth.world_T_robot : s.fix.world_T_robot) << "\n";
  }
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
                     {"status", r.StatusName()},
                     {"d2", r.mahalanobis2},
                     {"head_time_s", r.head_time_s},
                     {"motion_bound_s", r.motion_bound_s},
                     {"distance_m", r.distance_m},
                     {"message", r.message}});
  j["junctions"] = tried;
  j["head_time_s"] = s.fix.head_time_s;
  j["motion_bound_s"] = s.fix.motion_bound_s;
  j["stop"] = FixStopName(s.fix.stop);
  j["attempts"] = s.fix.attempts;
  Json progress = Json::array();
  for (const FixProgress& p : s.fix.progress)
    progress.push_back({{"head_time_s", p.head_time_s},
                        {"junctions_used", p.junctions_used},
                        {"error_mm", ProgressErrorMm(p, s.truth.world_T_robot)},
                        {"sigma_mm", ProgressSigmaMm(p)}});
  j["progress"] = progress;
  j["compute_time_s"] = s.fix.compute_time_s;
  j["solver_iterations"] = s.fix.solver_iterations;
  j["chi2"] = s.fix.chi2;
  j["dof"] = s.fix.dof;
  // The CAD parts the fix measured (with a model tolerance): offset from the design.
  if (!s.fix.parts.empty()) {
    Json parts = Json::array();
    for (const PartReport& p : s.fix.parts) {
      Vec6 sigma = p.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
      parts.push_back(
          {{"part", p.part},
           {"junctions", p.junctions},
           {"shift_mm", {p.shift_m.x() * 1e3, p.shift_m.y() * 1e3, p.shift_m.z() * 1e3}},
           {"shift_sigma_mm", {sigma[0] * 1e3, sigma[1] * 1e3, sigma[2] * 1e3}},
           {"rotation_deg",
            {RadToDeg(p.rotation_rad.x()), RadToDeg(p.rotation_rad.y()),
             RadToDeg(p.rotation_rad.z())}},
           {"chi2", p.chi2},
           {"dof", p.dof},
           {"significant", p.significant},
           {"displaced", p.displaced}});
    }
    j["parts"] = parts;
  }
  return j;
}

// What the localiser is told of the CAD's accuracy: --model-tolerance, else the scene's.
ModelTolerance ToleranceOf(const LocalizeArgs& args, const simulation::Scene& scene) {
  ModelTolerance t = scene.model_tolerance;
  if (!args.model_tolerance.empty()) {
    ParseLengthAndAngle(args.model_tolerance, "--model-tolerance", &t.part_shift_sigma_m,
                        &t.part_rotation_sigma_rad);
  }
  return t;
}

// The survey on stdout, after the walk's table: the parts flagged or unseen.
void PrintSurveyTable(const SurveySummary& survey, const std::string& dir) {
  std::printf("survey: %zu parts measured or unseen over %d fixes, %d flagged, %d unseen (%s)\n",
              survey.parts.size(), survey.fixes, survey.flagged(), survey.unseen(), dir.c_str());
  for (const SurveyPart& p : survey.parts) {
    if (p.unseen) {
      std::printf("  part %4d unseen: %d visits to its junctions found nothing\n", p.part,
                  p.not_found);
    } else if (p.flagged) {
      const Vec3 sd = p.covariance.diagonal().head<3>().cwiseMax(0.0).cwiseSqrt();
      std::printf(
          "  part %4d flagged: shift (%.1f, %.1f, %.1f) +- (%.1f, %.1f, %.1f) mm, chi2 %.1f / "
          "%d dof, %d junctions over %d fixes\n",
          p.part, p.shift_m.x() * 1e3, p.shift_m.y() * 1e3, p.shift_m.z() * 1e3, sd.x() * 1e3,
          sd.y() * 1e3, sd.z() * 1e3, p.chi2, p.dof, p.junctions, p.fixes);
    }
  }
}

// The anytime options of the fix: --target-sigma and --head-budget.
LocalizerOptions AnytimeOptions(const LocalizeArgs& args) {
  LocalizerOptions lo;
  if (!args.target_sigma.empty()) ParseTargetSigma(args.target_sigma, &lo);
  if (!args.head_budget.empty()) {
    lo.head_budget_s = ParseQuantity(args.head_budget, QuantityKind::kTime, "--head-budget");
    VERGE_THROW_IF(!(lo.head_budget_s > 0),
                   "--head-budget: '" << args.head_budget << "' must be positive");
  }
  return lo;
}

// The walk file with the command line's overrides (method, seed, head calibration).
Sequence LoadWalk(const LocalizeArgs& args, const std::string& path) {
  Sequence seq = LoadSequence(path);
  if (!args.method.empty()) seq.method = ParseMethod(args.method);
  if (args.seed >= 0) seq.seed = static_cast<std::uint64_t>(args.seed);
  if (!args.head_calibration.empty()) seq.head_calibration = args.head_calibration;
  seq.Validate();
  return seq;
}

// What the software believes about the head: truth, nominal or a calibrated head file.
measurement::HeadCalibration BelieveHead(const LocalizeArgs& args, const Sequence& seq,
                                         const simulation::Scene& scene, const Logger& logger) {
  const measurement::HeadCalibration believed =
      seq.head_calibration == "truth"     ? scene.truth
      : seq.head_calibration == "nominal" ? scene.nominal
                                          : measurement::ReadHeadCalibration(seq.head_calibration);
  if (seq.head_calibration != "truth" && seq.head_calibration != "nominal") {
    logger.Info("head calibration from " + seq.head_calibration);
  }
  if (args.refine_calibration && believed.error_covariance.size() == 0) {
    throw Error("--refine-calibration: the head calibration '" + seq.head_calibration +
                "' carries no error covariance to refine (write one with `verge calibrate --out "
                "DIR`, then pass --head-calibration DIR/head.json)");
  }
  return believed;
}

// The measurement engine of verge::evaluation with the walk's belief: the full chain on
// rendered images (the head's streams from the scene's seed), or the geometric noise model.
std::unique_ptr<evaluation::TrialMeasurer> MakeWalkEngine(
    const LocalizeArgs& args, const Sequence& seq, const evaluation::SceneAndModel& loaded,
    const measurement::HeadCalibration& believed,
    std::shared_ptr<const simulation::AsBuiltWorld> world) {
  evaluation::EngineOptions eo;
  eo.method = seq.method;
  eo.head_calibration = "given";
  eo.given_belief = believed;
  if (args.simulation == "rendered") {
    eo.engine = "rendered";
    eo.rig_seed = loaded.scene.seed;
  } else {
    eo.engine = "geometric";
    eo.measurer_seed = DeriveSeed(seq.seed, 2002);
  }
  eo.world = std::move(world);
  return evaluation::MakeEngine(eo, loaded, loaded.scene);
}

// Runs the localiser along the walk with a progress bar per junction: the stops done plus
// the fraction of this stop's junction attempts, never moving back when a later stage
// (coarse, hypotheses) starts its own count; a fix that ends early jumps to the next stop.
// The time left is at the rate so far. *calibration: the head calibration after the walk.
WalkSummary LocalizeAlongWalk(const LocalizeArgs& args, const Sequence& seq,
                              const evaluation::SceneAndModel& loaded,
                              const measurement::HeadCalibration& believed,
                              std::shared_ptr<const simulation::AsBuiltWorld> world,
                              measurement::HeadCalibration* calibration) {
  const std::unique_ptr<evaluation::TrialMeasurer> engine =
      MakeWalkEngine(args, seq, loaded, believed, std::move(world));
  LocalizerOptions lo = AnytimeOptions(args);
  lo.plan = ParseVisitPlan(args.plan);
  if (!args.recover.empty())
    ParseRecover(args.recover, "--recover", &lo.lost_sigma_translation_m,
                 &lo.lost_sigma_rotation_rad, &lo.lost_sigma_tilt_rad);
  lo.coarse.check_lines = args.check_lines;
  lo.max_junctions = seq.max_junctions;
  lo.max_attempts = 3 * seq.max_junctions;  // rendered images: many fail fast (a status)
  lo.selection.centring_sigma_px = args.simulation != "rendered" && seq.method != Method::kVerging
                                       ? GeometricMeasurerOptions{}.detection_sigma_px
                                       : loaded.scene.centring_noise_px;
  lo.refine_calibration = args.refine_calibration;
  lo.model_tolerance = ToleranceOf(args, loaded.scene);
  lo.logger = StderrLogger(LogLevel::kWarning);
  ProgressBar bar("localize", !args.quiet);
  const size_t stop_count = seq.stops.size();
  size_t stops_done = 0;
  double within = 0.0;
  lo.progress = [&bar, &stops_done, &within, stop_count](size_t tried, size_t cap,
                                                         const std::string& stage) {
    if (cap == 0) return;
    within = std::max(within, std::min(0.99, static_cast<double>(tried) / cap));
    bar.Update(static_cast<double>(stops_done) + within, stop_count,
               Format("stop %zu: %s %zu/%zu", stops_done + 1, stage.c_str(), tried, cap));
  };
  Localizer localizer(loaded.map, engine->measurer(), believed, loaded.scene.spec, lo);
  const ProgressCallback stop_done = [&bar, &stops_done, &within](size_t done, size_t total,
                                                                  const std::string&) {
    stops_done = done;
    within = 0.0;
    bar.Update(static_cast<double>(done), total);
  };
  evaluation::TrialMeasurer* trial = engine.get();
  const WalkSummary walk = RunWalk(
      seq, localizer, [trial](const Pose3& p) { trial->SetRobotPose(p); }, stop_done,
      StderrLogger(LogLevel::kWarning));
  bar.Finish();
  *calibration = localizer.calibration();
  return walk;
}

// What the walk taught about the vergence zeros (the calibration's depth scale).
void ReportRefinement(const Logger& logger, const measurement::HeadCalibration& believed,
                      const measurement::HeadCalibration& now) {
  const int vl = measurement::kVergeLeft, vr = measurement::kVergeRight;
  const int right_zero = measurement::kCalibrationErrorPerCamera;
  logger.Info(
      Format("calibration refined along the walk: vergence zeros moved %.4f / %.4f deg, sigma "
             "%.4f / %.4f -> %.4f / %.4f deg",
             RadToDeg(now.geometry.joint_zero[vl] - believed.geometry.joint_zero[vl]),
             RadToDeg(now.geometry.joint_zero[vr] - believed.geometry.joint_zero[vr]),
             RadToDeg(std::sqrt(believed.error_covariance(0, 0))),
             RadToDeg(std::sqrt(believed.error_covariance(right_zero, right_zero))),
             RadToDeg(std::sqrt(now.error_covariance(0, 0))),
             RadToDeg(std::sqrt(now.error_covariance(right_zero, right_zero)))));
}

// The walk as one JSON document on stdout: every stop and the summary.
void PrintWalkJson(const std::string& path, const Sequence& seq,
                   const std::string& measurement_kind, const WalkSummary& walk,
                   const Json* survey) {
  Json j;
  j["sequence"] = path;
  j["method"] = MethodName(seq.method);
  j["measurement"] = measurement_kind;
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
                  {"motion_bound_s", walk.motion_bound_s},
                  {"compute_time_s", walk.compute_time_s}};
  if (survey) j["survey"] = *survey;
  std::printf("%s\n", j.dump(2).c_str());
}

// The walk as a table on stdout: one line a stop, the reason of each unusable fix, the
// summary.
void PrintWalkTable(const std::string& path, const Sequence& seq,
                    const std::string& measurement_kind, const WalkSummary& walk) {
  std::printf("# %s: method %s, head model %s, seed %llu (%s)\n", path.c_str(),
              MethodName(seq.method), seq.head_calibration.c_str(),
              static_cast<unsigned long long>(seq.seed), measurement_kind.c_str());
  std::printf("%4s %8s %-9s %9s %9s %8s %8s %5s %5s %7s %7s %9s %s\n", "stop", "t_s", "status",
              "err_mm", "err_deg", "sig_mm", "sig_deg", "used", "rej", "head_s", "bound_s",
              "compute_ms", "stopped_by");
  for (size_t k = 0; k < walk.stops.size(); ++k) {
    const StopResult& s = walk.stops[k];
    const double st = std::sqrt(std::max(0.0, s.fix.covariance.topLeftCorner<3, 3>().trace()));
    const double sr = std::sqrt(std::max(0.0, s.fix.covariance.bottomRightCorner<3, 3>().trace()));
    std::printf("%4zu %8.1f %-9s %9.3f %9.4f %8.3f %8.4f %5zu %5zu %7.2f %7.2f %9.1f %s\n", k,
                s.truth.timestamp_s, LocalizationStatusName(s.fix.status),
                s.error.translation_m * 1e3, RadToDeg(s.error.rotation_rad), st * 1e3, RadToDeg(sr),
                s.fix.junctions_used.size(), s.fix.junctions_rejected.size(), s.fix.head_time_s,
                s.fix.motion_bound_s, s.fix.compute_time_s * 1e3, FixStopName(s.fix.stop));
    if (!s.fix.usable()) std::printf("     reason: %s\n", s.fix.reason.c_str());
  }
  std::printf("summary: %s\n", walk.BriefReport().c_str());
}

int Run(const LocalizeArgs& args) {
  AnytimeOptions(args);  // the options' errors before the scene loads
  const std::string path = args.sequence.empty() ? DefaultSequencePath() : args.sequence;
  const Sequence seq = LoadWalk(args, path);
  const Logger logger = StderrLogger(args.quiet ? LogLevel::kWarning : LogLevel::kInfo);
  logger.Info("loading " + seq.scene_path);
  const evaluation::SceneAndModel loaded = evaluation::LoadSceneAndModel(seq.scene_path);
  const cad::Model& model = *loaded.model;
  logger.Info(Format("%zu junctions, %zu lines", model.junctions().size(), model.lines().size()));
  const measurement::HeadCalibration believed = BelieveHead(args, seq, loaded.scene, logger);
  SurveyOptions survey_options;
  if (!args.survey.empty()) {
    survey_options.tolerance = ToleranceOf(args, loaded.scene);
    VERGE_THROW_IF(survey_options.tolerance.exact(),
                   "--survey: the localiser takes the CAD as exact, so it measures no part; give "
                   "the scene a \"model_tolerance\" or pass --model-tolerance (e.g. 3mm,0.2deg)");
    survey_options.Validate();
  }
  // The scene's structure as built (its "as_built" block, its own seed): what the simulated
  // head measures, and the survey's truth.
  std::shared_ptr<const simulation::AsBuiltWorld> world;
  if (!loaded.scene.as_built.exact()) {
    world = std::make_shared<const simulation::AsBuiltWorld>(
        simulation::MakeAsBuiltWorld(model, loaded.scene.as_built));
  }
  measurement::HeadCalibration refined;
  const WalkSummary walk = LocalizeAlongWalk(args, seq, loaded, believed, world, &refined);
  std::optional<Json> survey_json;
  SurveySummary survey;
  if (!args.survey.empty()) {
    survey = PoolWalkSurvey(walk, *loaded.map, survey_options);
    const std::vector<simulation::PartDeviation> none;
    const std::vector<simulation::PartDeviation>& truth = world ? world->deviations : none;
    WriteSurveyReport(args.survey, model, survey, survey_options.tolerance, truth);
    survey_json = SurveyToJson(survey, truth);
    logger.Info("survey written to " + args.survey +
                " (survey.csv, survey.json, "
                "survey_top.png, survey_side.png)");
  }

  if (!args.out.empty()) WriteTum(args.out, walk, false);
  if (!args.truth_out.empty()) WriteTum(args.truth_out, walk, true);
  if (args.refine_calibration) ReportRefinement(logger, believed, refined);
  if (!args.plot.empty()) {
    WriteTopView(args.plot, model, walk, MethodName(seq.method));
    logger.Info("top view written to " + args.plot);
  }
  if (!args.time_plot.empty()) {
    WriteTimePlot(args.time_plot, walk);
    logger.Info("anytime curve written to " + args.time_plot);
  }
  const std::string measurement_kind =
      args.simulation == "rendered" ? "rendered images, CAD junction tracker"
                                    : "geometric simulation of the fixation noise model, no images";
  if (args.json) {
    PrintWalkJson(path, seq, measurement_kind, walk, survey_json ? &*survey_json : nullptr);
  } else {
    PrintWalkTable(path, seq, measurement_kind, walk);
    if (survey_json) PrintSurveyTable(survey, args.survey);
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
  AddJsonFlag(sub, &args->json, "every stop with every junction tried, and the summary");
  sub.add_option("--seed", args->seed, "Seed of the odometry and measurement noise")
      ->check(CLI::NonNegativeNumber);
  AddQuietFlag(sub, &args->quiet);
  sub.add_option("--simulation", args->simulation,
                 "rendered: the full chain on images the simulated head renders; geometric: "
                 "fixations drawn from the noise model, no images (fast)")
      ->capture_default_str()
      ->check(CLI::IsMember({"rendered", "geometric"}));
  sub.add_option("--head-calibration", args->head_calibration,
                 "What the software believes about the head: truth, nominal, or a calibrated "
                 "head file from `verge calibrate --out DIR` (DIR/head.json); default: the "
                 "sequence's");
  sub.add_flag("--refine-calibration", args->refine_calibration,
               "Refine the head calibration along the walk (needs a head file with its error "
               "covariance, from `verge calibrate`): each OK fix's estimate of the calibration "
               "error becomes the next fix's prior");
  sub.add_option("--plot", args->plot,
                 "Write a top view (PNG) of the CAD lines with the true and estimated walk");
  sub.add_option("--target-sigma", args->target_sigma,
                 "Stop each fix once its predicted 1-sigma meets this: a length, an angle or "
                 "both, e.g. 1mm,0.02deg");
  sub.add_option("--head-budget", args->head_budget,
                 "Head time a fix may spend, e.g. 5s: no junction is visited whose predicted "
                 "time would exceed it");
  AddPlanOption(sub, &args->plan);
  AddRecoverOption(sub, &args->recover);
  AddCheckLinesOption(sub, &args->check_lines);
  sub.add_option("--model-tolerance", args->model_tolerance,
                 "What the localiser is told of the CAD's accuracy: part shift and rotation "
                 "sigmas (e.g. 3mm,0.2deg) or none (default: the scene's \"model_tolerance\")");
  sub.add_option("--survey", args->survey,
                 "Write the as-built survey into this folder: every CAD part the walk measured, "
                 "its offset from the CAD pooled over the fixes with a covariance and a flag "
                 "where it departs from the model tolerance (survey.csv, survey.json, "
                 "survey_top.png, survey_side.png); needs a model tolerance");
  sub.add_option("--time-plot", args->time_plot,
                 "Write the anytime curve (PNG): each fix's error and predicted sigma after "
                 "every solve against its head time");
  return [args]() { return Run(*args); };
}

}  // namespace verge::cli
