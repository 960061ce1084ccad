#include "verge/evaluation/walk_bench.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/parallel.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/bench_shards.hpp"
#include "verge/evaluation/engine.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/localization/survey.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::evaluation {

using localization::ChiSquareQuantile;
using localization::LocalizationStatusName;
using localization::LocalizationSummary;
using localization::PoseFromTangent;
using localization::TangentBetween;

void BenchOptions::Validate() const {
  VERGE_THROW_IF(methods.empty(), "--methods: at least one method is needed");
  VERGE_THROW_IF(
      !(survey_displaced_m > 0 && std::isfinite(survey_displaced_m)),
      "--survey-displaced: must be a positive length, got " << survey_displaced_m << " m");
  VERGE_THROW_IF(!(lost_sigma_translation_m >= 0) || !std::isfinite(lost_sigma_translation_m) ||
                     !(lost_sigma_rotation_rad >= 0) || !std::isfinite(lost_sigma_rotation_rad) ||
                     !(lost_sigma_tilt_rad >= 0) || !std::isfinite(lost_sigma_tilt_rad),
                 "--recover: the sigmas must be finite and >= 0, got "
                     << lost_sigma_translation_m << " m, " << lost_sigma_rotation_rad << " rad, "
                     << lost_sigma_tilt_rad << " rad");
  for (const localization::Method m : methods)
    VERGE_THROW_IF(
        m != localization::Method::kVerging && m != localization::Method::kPhotogrammetry,
        "--methods: unknown method " << static_cast<int>(m));
  const auto engines = EngineNames();
  VERGE_THROW_IF(std::find(engines.begin(), engines.end(), engine) == engines.end(),
                 "--simulation: unknown kind '" << engine << "' (geometric, synthetic, rendered)");
  VERGE_THROW_IF(head_calibration != "rig" && head_calibration != "truth" &&
                     head_calibration != "nominal" && head_calibration != "given",
                 "--head-calibration must be rig, truth, nominal or a head file, got '"
                     << head_calibration << "'");
  VERGE_THROW_IF(refine_calibration && head_calibration != "rig",
                 "--refine-calibration needs --head-calibration rig (the only belief with an "
                 "error covariance to refine), got '"
                     << head_calibration << "'");
  rig.Validate();
  VERGE_THROW_IF(trials < 1 || trials > 100000, "--trials must be in [1, 100000], got " << trials);
  VERGE_THROW_IF(threads < 0 || threads > 256, "--threads must be in [0, 256], got " << threads);
  VERGE_THROW_IF(max_stops < 0, "--stops must be >= 0, got " << max_stops);
  VERGE_THROW_IF(!(guess_translation_m >= 0 && guess_translation_m < 5),
                 "guess_translation_m must be in [0, 5) m");
  VERGE_THROW_IF(!(guess_rotation_rad >= 0 && guess_rotation_rad < DegToRad(90.0)),
                 "guess_rotation_rad must be in [0, 90 deg)");
  VERGE_THROW_IF(!(max_misalignment_rad >= 0 && max_misalignment_rad <= DegToRad(10.0)),
                 "max_misalignment_rad must be in [0, 10 deg]");
  VERGE_THROW_IF(!(max_focal_mismatch >= 0 && max_focal_mismatch < 0.2),
                 "max_focal_mismatch must be in [0, 0.2)");
  VERGE_THROW_IF(!(max_principal_offset_px >= 0 && max_principal_offset_px < 50),
                 "max_principal_offset_px must be in [0, 50)");
  VERGE_THROW_IF(!(max_k1 >= 0 && max_k1 < 0.5), "max_k1 must be in [0, 0.5)");
  VERGE_THROW_IF(!(max_joint_zero_rad >= 0 && max_joint_zero_rad < DegToRad(5.0)),
                 "max_joint_zero_rad must be in [0, 5 deg)");
  VERGE_THROW_IF(!(gate_translation_m > 0) || !(gate_rotation_rad > 0),
                 "the false-accept gates must be positive");
  VERGE_THROW_IF(!(false_accept_probability > 0.5 && false_accept_probability < 1),
                 "false_accept_probability must be in (0.5, 1)");
  ShardTrials(trials, shard_index, shard_count);
}

std::vector<std::string> MethodNames(const std::vector<localization::Method>& methods) {
  std::vector<std::string> names;
  for (const localization::Method m : methods) names.emplace_back(localization::MethodName(m));
  return names;
}

void SortFixes(const std::vector<localization::Method>& methods, std::vector<FixRecord>* fixes) {
  std::stable_sort(fixes->begin(), fixes->end(), [&](const FixRecord& a, const FixRecord& b) {
    if (a.trial != b.trial) return a.trial < b.trial;
    const auto ia = std::find(methods.begin(), methods.end(), a.method) - methods.begin();
    const auto ib = std::find(methods.begin(), methods.end(), b.method) - methods.begin();
    if (ia != ib) return ia < ib;
    return a.stop < b.stop;
  });
}

// ---------------------------------------------------------------------------------------
// The Monte Carlo.

namespace {

using Clock = std::chrono::steady_clock;

// Stream numbers of DeriveSeed(trial_seed, stream).
enum Stream : std::uint64_t {
  kImperfections = 1,
  kGuess = 2,
  kOdometry = 3,
  kAsBuilt = 4,
  kMeasurerBase = 10,  // + method index
};

simulation::CameraImperfection DrawCamera(const BenchOptions& o, Rng& rng) {
  simulation::CameraImperfection c;
  // Drawn in degrees, the unit of CameraImperfection::mount_ypr_deg.
  const double m = RadToDecimalDeg(o.max_misalignment_rad);
  c.mount_ypr_deg = Vec3(Uniform(rng, -m, m), Uniform(rng, -m, m), Uniform(rng, -m, m));
  c.focal_scale = 1.0 + Uniform(rng, -o.max_focal_mismatch, o.max_focal_mismatch);
  c.principal_offset_px = Vec2(Uniform(rng, -o.max_principal_offset_px, o.max_principal_offset_px),
                               Uniform(rng, -o.max_principal_offset_px, o.max_principal_offset_px));
  const double k1 = -Uniform(rng, 0.0, o.max_k1);
  c.distortion = {k1, -0.2 * k1, 0.0, 0.0, 0.0};
  return c;
}

Vec6 DrawGuessError(const BenchOptions& o, Rng& rng) {
  Vec3 dir(StandardNormal(rng), StandardNormal(rng), 0.3 * StandardNormal(rng));
  if (dir.norm() < 1e-9) dir = Vec3::UnitX();
  dir.normalize();
  const double mag = o.guess_translation_m * Uniform(rng, 0.5, 1.0);
  const double yaw_sign = Uniform(rng, 0, 1) < 0.5 ? -1.0 : 1.0;
  const double yaw = yaw_sign * o.guess_rotation_rad * Uniform(rng, 0.5, 1.0);
  Vec6 e;
  e << mag * dir, DegToRad(1.0) * StandardNormal(rng), DegToRad(1.0) * StandardNormal(rng), yaw;
  return e;
}

struct TrialContext {
  const BenchOptions* options;
  const BenchEnvironment* env;
  const localization::Sequence* walk;
};

// What one trial gives: its fixes, and its survey's records when the world is as built and
// the localiser carries a model tolerance.
struct TrialOutput {
  std::vector<FixRecord> fixes;
  std::vector<SurveyRecord> survey;
};

TrialOutput RunTrial(const TrialContext& ctx, int trial) {
  const BenchOptions& o = *ctx.options;
  const BenchEnvironment& env = *ctx.env;
  const localization::Sequence& walk = *ctx.walk;
  const std::uint64_t trial_seed = DeriveSeed(o.seed, static_cast<std::uint64_t>(trial));

  // The trial's head: imperfections and joint zeros.
  Rng imp_rng(DeriveSeed(trial_seed, kImperfections));
  TrialConditions cond;
  cond.trial = trial;
  const simulation::CameraImperfection left = DrawCamera(o, imp_rng);
  const simulation::CameraImperfection right = DrawCamera(o, imp_rng);
  measurement::JointVector zero;
  const double max_zero_deg = RadToDecimalDeg(o.max_joint_zero_rad);  // drawn in degrees
  for (int i = 0; i < 4; ++i) zero[i] = DegToRad(Uniform(imp_rng, -max_zero_deg, max_zero_deg));
  // A given head file was calibrated on the scene's head: that head, as written.
  const bool given = o.head_calibration == "given";
  const simulation::Scene scene =
      given ? env.scene : env.scene.WithImperfections(left, right, zero);
  if (given) {
    const measurement::HeadGeometry& g = scene.truth.geometry;
    cond.left_ypr_deg = g.left_mount_ypr * (180.0 / kPi);
    cond.right_ypr_deg = g.right_mount_ypr * (180.0 / kPi);
    cond.left_focal_scale = scene.truth.left.fx / scene.nominal.left.fx;
    cond.right_focal_scale = scene.truth.right.fx / scene.nominal.right.fx;
    cond.left_k1 = scene.truth.left.distortion[0];
    cond.right_k1 = scene.truth.right.distortion[0];
  } else {
    cond.left_ypr_deg = left.mount_ypr_deg;
    cond.right_ypr_deg = right.mount_ypr_deg;
    cond.left_focal_scale = left.focal_scale;
    cond.right_focal_scale = right.focal_scale;
    cond.left_k1 = left.distortion[0];
    cond.right_k1 = right.distortion[0];
  }

  Rng guess_rng(DeriveSeed(trial_seed, kGuess));
  cond.guess_error = DrawGuessError(o, guess_rng);

  // The trial's walk: the bundled stops, this trial's first guess and odometry drift (the
  // same for every method: the legs walked once).
  localization::Sequence seq = walk;
  if (o.max_stops > 0 && static_cast<size_t>(o.max_stops) < seq.stops.size())
    seq.stops.resize(o.max_stops);
  seq.seed = DeriveSeed(trial_seed, kOdometry);
  seq.initial_guess_error = cond.guess_error;
  seq.initial_sigma_translation_m = o.guess_translation_m;
  seq.initial_sigma_rotation_rad = o.guess_rotation_rad;

  // The trial's world as built (every method measures the same structure).
  simulation::AsBuiltSpec as_built = o.as_built ? *o.as_built : env.scene.as_built;
  std::shared_ptr<const simulation::AsBuiltWorld> world;
  if (!as_built.exact()) {
    as_built.seed = DeriveSeed(trial_seed, kAsBuilt);
    world = std::make_shared<const simulation::AsBuiltWorld>(
        simulation::MakeAsBuiltWorld(*env.model, as_built));
  }

  TrialOutput trial_out;
  std::vector<FixRecord>& out = trial_out.fixes;
  for (size_t mi = 0; mi < o.methods.size(); ++mi) {
    const localization::Method method = o.methods[mi];
    // Each method calibrates its own head (same truth) as a user of that method would.
    EngineOptions eo;
    eo.engine = o.engine;
    eo.method = method;
    eo.head_calibration = o.head_calibration;
    eo.given_belief = o.given_belief;
    eo.seed = DeriveSeed(trial_seed, kMeasurerBase + mi);
    eo.rig = o.rig;
    eo.world = world;
    eo.logger = o.logger;
    std::unique_ptr<TrialMeasurer> measurer = MakeEngine(eo, env, scene);
    if (!measurer->calibration_failure().empty()) {
      // No walk on a head whose calibration failed: every stop is a failed fix, with why.
      for (size_t k = 0; k < seq.stops.size(); ++k) {
        FixRecord f;
        f.trial = trial;
        f.method = method;
        f.stop = static_cast<int>(k);
        f.timestamp_s = seq.stops[k].timestamp_s;
        f.status = FixStatus::kCalibrationFailed;
        f.reason = measurer->calibration_failure();
        f.truth = seq.stops[k].world_T_robot;
        f.estimate = localization::PoseFromTangent(f.truth, cond.guess_error);  // no fix ran
        f.conditions = cond;
        ScoreFix(o, &f);
        out.push_back(f);
      }
      continue;
    }
    const measurement::HeadCalibration& belief = measurer->belief();
    localization::LocalizerOptions lo;
    lo.max_junctions = seq.max_junctions;
    lo.max_attempts = std::max(lo.max_attempts, 2 * lo.max_junctions);
    lo.refine_calibration = o.refine_calibration;
    lo.plan = o.plan;
    lo.lost_sigma_translation_m = o.lost_sigma_translation_m;
    lo.lost_sigma_rotation_rad = o.lost_sigma_rotation_rad;
    lo.lost_sigma_tilt_rad = o.lost_sigma_tilt_rad;
    lo.coarse.check_lines = o.check_lines;
    lo.model_tolerance = o.model_tolerance ? *o.model_tolerance : env.scene.model_tolerance;
    localization::Localizer localizer(env.map, measurer->measurer(), belief, scene.spec, lo);
    seq.method = method;
    const localization::WalkSummary walk_summary = localization::RunWalk(
        seq, localizer, [&](const Pose3& world_T_robot) { measurer->SetRobotPose(world_T_robot); });
    for (size_t k = 0; k < walk_summary.stops.size(); ++k) {
      const localization::StopResult& r = walk_summary.stops[k];
      const LocalizationSummary& s = r.fix;
      FixRecord f;
      f.trial = trial;
      f.method = method;
      f.stop = static_cast<int>(k);
      f.timestamp_s = r.truth.timestamp_s;
      f.status = ParseFixStatus(LocalizationStatusName(s.status));
      f.reason = s.reason;
      f.truth = r.truth.world_T_robot;
      f.estimate = s.world_T_robot;
      f.covariance = s.covariance;
      f.junctions_used = static_cast<int>(s.junctions_used.size());
      f.junctions_rejected = static_cast<int>(s.junctions_rejected.size());
      f.junctions_tried = static_cast<int>(s.junctions.size());
      f.head_time_s = s.head_time_s;
      f.motion_bound_s = s.motion_bound_s;
      f.compute_time_s = s.compute_time_s;
      double sum = 0, lo_d = 1e300, hi_d = 0;
      int n = 0;
      for (const auto& j : s.junctions) {
        if (!j.used()) continue;
        sum += j.distance_m;
        lo_d = std::min(lo_d, j.distance_m);
        hi_d = std::max(hi_d, j.distance_m);
        ++n;
      }
      if (n) {
        f.distance_mean_m = sum / n;
        f.distance_min_m = lo_d;
        f.distance_max_m = hi_d;
      }
      f.conditions = cond;
      ScoreFix(o, &f);
      out.push_back(f);
    }
    if (world && !lo.model_tolerance.exact()) {
      localization::SurveyOptions so;
      so.tolerance = lo.model_tolerance;
      const std::vector<SurveyRecord> records =
          SurveyRecords(trial, method, localization::PoolWalkSurvey(walk_summary, *env.map, so),
                        world->deviations, lo.model_tolerance);
      trial_out.survey.insert(trial_out.survey.end(), records.begin(), records.end());
    }
  }
  return trial_out;
}

}  // namespace

std::vector<SurveyScore> ScoreSurveys(const BenchResult& result) {
  std::vector<SurveyScore> scores;
  if (result.survey.empty()) return scores;
  for (localization::Method m : result.options.methods)
    scores.push_back(ScoreSurvey(result.survey, m, result.options.survey_displaced_m));
  return scores;
}

BenchResult RunBench(const BenchOptions& options) {
  options.Validate();
  return RunBenchOnWalk(options, localization::LoadSequence(options.sequence_path));
}

BenchResult RunBenchOnWalk(const BenchOptions& options, const localization::Sequence& walk) {
  options.Validate();
  walk.Validate();
  const auto t0 = Clock::now();
  // The scene: --scene, else the walk's own.
  const BenchEnvironment env =
      LoadEnvironment(options.scene_path.empty() ? walk.scene_path : options.scene_path);

  BenchResult result;
  result.options = options;
  // This shard's trials (all of them unsharded); trial t keeps DeriveSeed(seed, t).
  const TrialRange range = ShardTrials(options.trials, options.shard_index, options.shard_count);
  const int count = range.last - range.first;

  TrialContext ctx{&options, &env, &walk};
  std::vector<TrialOutput> per_trial(count);
  ParallelProgress progress;
  if (options.progress)
    progress = [&options](int done, int total, const std::string& label) {
      options.progress(done, total, label);
    };
  const int used = ParallelFor(
      count, options.threads, [&](int t) { per_trial[t] = RunTrial(ctx, range.first + t); },
      progress, "bench");
  result.threads_used = std::max(1, used);

  // Ordered by (trial, method, stop) whatever the thread count.
  for (TrialOutput& v : per_trial) {
    for (FixRecord& f : v.fixes) result.fixes.push_back(std::move(f));
    result.survey.insert(result.survey.end(), v.survey.begin(), v.survey.end());
  }
  SortFixes(options.methods, &result.fixes);
  // Summaries per method: walks must be contiguous per trial within a method, which the
  // order above gives when fixes are filtered by method.
  result.summaries = Summarize(result.fixes, options.methods);
  result.survey_scores = ScoreSurveys(result);
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

// ---------------------------------------------------------------------------------------
// Output.

const char* const kCsvColumns[] = {"trial",
                                   "method",
                                   "stop",
                                   "timestamp_s",
                                   "status",
                                   "reason",
                                   "true_x_m",
                                   "true_y_m",
                                   "true_z_m",
                                   "true_yaw_deg",
                                   "est_x_m",
                                   "est_y_m",
                                   "est_z_m",
                                   "est_yaw_deg",
                                   "translation_error_m",
                                   "rotation_error_deg",
                                   "e_tx_m",
                                   "e_ty_m",
                                   "e_tz_m",
                                   "e_rx_rad",
                                   "e_ry_rad",
                                   "e_rz_rad",
                                   "sigma_translation_m",
                                   "sigma_rotation_deg",
                                   "cov_xx_m2",
                                   "cov_xy_m2",
                                   "cov_yy_m2",
                                   "nees",
                                   "junctions_used",
                                   "junctions_rejected",
                                   "junctions_tried",
                                   "head_time_s",
                                   "motion_bound_s",
                                   "compute_time_s",
                                   "distance_mean_m",
                                   "distance_min_m",
                                   "distance_max_m",
                                   "left_yaw_deg",
                                   "left_pitch_deg",
                                   "left_roll_deg",
                                   "right_yaw_deg",
                                   "right_pitch_deg",
                                   "right_roll_deg",
                                   "left_focal_scale",
                                   "right_focal_scale",
                                   "left_k1",
                                   "right_k1",
                                   "false_accept_mahalanobis",
                                   "false_accept_gate"};

int CsvColumnCount() { return static_cast<int>(sizeof(kCsvColumns) / sizeof(kCsvColumns[0])); }

namespace {

std::string CsvQuote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c == '\n' ? ' ' : c;
  }
  return out + "\"";
}

std::string Num(double v) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : (v < 0 ? "-inf" : "nan");
  std::ostringstream os;
  os << std::setprecision(9) << v;
  return os.str();
}

std::ofstream OpenOut(const std::string& path) {
  std::ofstream out(path);
  VERGE_THROW_IF(!out, path << ": cannot open for writing");
  return out;
}

double YawDeg(const Pose3& p) { return RadToDeg(RpyFromRotation(p.linear()).z()); }

}  // namespace

void WriteFixesCsv(const std::string& path, const std::vector<FixRecord>& fixes) {
  std::ofstream out = OpenOut(path);
  for (int i = 0; i < CsvColumnCount(); ++i) out << (i ? "," : "") << kCsvColumns[i];
  out << "\n";
  for (const FixRecord& f : fixes) {
    const TrialConditions& c = f.conditions;
    const std::vector<std::string> row = {std::to_string(f.trial),
                                          localization::MethodName(f.method),
                                          std::to_string(f.stop),
                                          Num(f.timestamp_s),
                                          FixStatusName(f.status),
                                          CsvQuote(f.reason),
                                          Num(f.truth.translation().x()),
                                          Num(f.truth.translation().y()),
                                          Num(f.truth.translation().z()),
                                          Num(YawDeg(f.truth)),
                                          Num(f.estimate.translation().x()),
                                          Num(f.estimate.translation().y()),
                                          Num(f.estimate.translation().z()),
                                          Num(YawDeg(f.estimate)),
                                          Num(f.translation_error_m),
                                          Num(f.rotation_error_deg),
                                          Num(f.error_tangent[0]),
                                          Num(f.error_tangent[1]),
                                          Num(f.error_tangent[2]),
                                          Num(f.error_tangent[3]),
                                          Num(f.error_tangent[4]),
                                          Num(f.error_tangent[5]),
                                          Num(f.sigma_translation_m),
                                          Num(f.sigma_rotation_deg),
                                          Num(f.covariance(0, 0)),
                                          Num(f.covariance(0, 1)),
                                          Num(f.covariance(1, 1)),
                                          Num(f.nees),
                                          std::to_string(f.junctions_used),
                                          std::to_string(f.junctions_rejected),
                                          std::to_string(f.junctions_tried),
                                          Num(f.head_time_s),
                                          Num(f.motion_bound_s),
                                          Num(f.compute_time_s),
                                          Num(f.distance_mean_m),
                                          Num(f.distance_min_m),
                                          Num(f.distance_max_m),
                                          Num(c.left_ypr_deg.x()),
                                          Num(c.left_ypr_deg.y()),
                                          Num(c.left_ypr_deg.z()),
                                          Num(c.right_ypr_deg.x()),
                                          Num(c.right_ypr_deg.y()),
                                          Num(c.right_ypr_deg.z()),
                                          Num(c.left_focal_scale),
                                          Num(c.right_focal_scale),
                                          Num(c.left_k1),
                                          Num(c.right_k1),
                                          f.false_accept_mahalanobis ? "1" : "0",
                                          f.false_accept_gate ? "1" : "0"};
    VERGE_CHECK(static_cast<int>(row.size()) == CsvColumnCount());
    for (size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << row[i];
    out << "\n";
  }
  VERGE_THROW_IF(!out, path << ": write failed");
}

namespace {

Json SummaryJson(const MethodSummary& s) {
  return Json{{"method", localization::MethodName(s.method)},
              {"fixes", s.fixes},
              {"ok", s.ok},
              {"degraded", s.degraded},
              {"lost", s.lost},
              {"rejected", s.rejected},
              {"calibration_failed", s.calibration_failed},
              {"success_rate", s.success_rate},
              {"usable_rate", s.usable_rate},
              {"translation_p50_m", s.translation_p50_m},
              {"translation_p95_m", s.translation_p95_m},
              {"translation_max_m", s.translation_max_m},
              {"rotation_p50_deg", s.rotation_p50_deg},
              {"rotation_p95_deg", s.rotation_p95_deg},
              {"rotation_max_deg", s.rotation_max_deg},
              {"ate_m", s.ate_m},
              {"ate_rotation_deg", s.ate_rotation_deg},
              {"rpe_translation_m", s.rpe_translation_m},
              {"rpe_rotation_deg", s.rpe_rotation_deg},
              {"rpe_pairs", s.rpe_pairs},
              {"nees_mean", s.nees_mean},
              {"nees_mean_95_lo", s.nees_mean_lo},
              {"nees_mean_95_hi", s.nees_mean_hi},
              {"nees_in_chi2_95_fraction", s.nees_in_bound_fraction},
              {"sigma_translation_mean_m", s.sigma_translation_mean_m},
              {"head_time_mean_s", s.head_time_mean_s},
              {"motion_bound_mean_s", s.motion_bound_mean_s},
              {"compute_time_mean_s", s.compute_time_mean_s},
              {"junctions_used_mean", s.junctions_used_mean},
              {"false_accepts", s.false_accepts},
              {"false_accepts_mahalanobis", s.false_accepts_mahalanobis},
              {"false_accepts_gate", s.false_accepts_gate}};
}

}  // namespace

void WriteSummaryCsv(const std::string& path, const std::vector<MethodSummary>& summaries) {
  std::ofstream out = OpenOut(path);
  bool header = true;
  for (const MethodSummary& s : summaries) {
    const Json j = SummaryJson(s);
    if (header) {
      bool first = true;
      for (auto it = j.begin(); it != j.end(); ++it)
        out << (first ? "" : ",") << it.key(), first = false;
      out << "\n";
      header = false;
    }
    bool first = true;
    for (auto it = j.begin(); it != j.end(); ++it) {
      out << (first ? "" : ",");
      if (it->is_string())
        out << it->get<std::string>();
      else
        out << it->dump();
      first = false;
    }
    out << "\n";
  }
  VERGE_THROW_IF(!out, path << ": write failed");
}

Json ResultToJson(const BenchResult& r) {
  const BenchOptions& o = r.options;
  Json j;
  j["options"] = Json{{"scene", o.scene_path},
                      {"sequence", o.sequence_path},
                      {"methods", MethodNames(o.methods)},
                      {"engine", o.engine},
                      {"trials", o.trials},
                      {"seed", o.seed},
                      {"threads", r.threads_used},
                      {"max_stops", o.max_stops},
                      {"guess_translation_m", o.guess_translation_m},
                      {"guess_rotation_deg", RadToDecimalDeg(o.guess_rotation_rad)},
                      {"max_misalignment_deg", RadToDecimalDeg(o.max_misalignment_rad)},
                      {"max_focal_mismatch", o.max_focal_mismatch},
                      {"max_principal_offset_px", o.max_principal_offset_px},
                      {"max_k1", o.max_k1},
                      {"max_joint_zero_deg", RadToDecimalDeg(o.max_joint_zero_rad)},
                      {"head_calibration", o.head_calibration},
                      {"head_calibration_file", o.given_belief_path},
                      {"refine_calibration", o.refine_calibration},
                      {"plan", localization::VisitPlanName(o.plan)},
                      {"lost_sigma_translation_m", o.lost_sigma_translation_m},
                      {"lost_sigma_rotation_deg", RadToDecimalDeg(o.lost_sigma_rotation_rad)},
                      {"lost_sigma_tilt_deg", RadToDecimalDeg(o.lost_sigma_tilt_rad)},
                      {"check_lines", o.check_lines},
                      {"gate_translation_m", o.gate_translation_m},
                      {"gate_rotation_deg", RadToDecimalDeg(o.gate_rotation_rad)},
                      {"false_accept_probability", o.false_accept_probability}};
  j["wall_time_s"] = r.wall_time_s;
  j["summaries"] = Json::array();
  for (const MethodSummary& s : r.summaries) j["summaries"].push_back(SummaryJson(s));
  j["fixes"] = Json::array();
  for (const FixRecord& f : r.fixes) {
    std::vector<double> cov(f.covariance.data(), f.covariance.data() + 36);
    std::vector<double> e(f.error_tangent.data(), f.error_tangent.data() + 6);
    const TrialConditions& c = f.conditions;
    auto finite = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
    j["fixes"].push_back(
        Json{{"trial", f.trial},
             {"method", localization::MethodName(f.method)},
             {"stop", f.stop},
             {"timestamp_s", f.timestamp_s},
             {"status", FixStatusName(f.status)},
             {"reason", f.reason},
             {"truth", PoseToJson(f.truth)},
             {"estimate", PoseToJson(f.estimate)},
             {"covariance_tangent", cov},
             {"translation_error_m", f.translation_error_m},
             {"rotation_error_deg", f.rotation_error_deg},
             {"error_tangent", e},
             {"sigma_translation_m", f.sigma_translation_m},
             {"sigma_rotation_deg", f.sigma_rotation_deg},
             {"nees", finite(f.nees)},
             {"junctions_used", f.junctions_used},
             {"junctions_rejected", f.junctions_rejected},
             {"junctions_tried", f.junctions_tried},
             {"head_time_s", f.head_time_s},
             {"motion_bound_s", f.motion_bound_s},
             {"compute_time_s", f.compute_time_s},
             {"distance_mean_m", f.distance_mean_m},
             {"distance_min_m", f.distance_min_m},
             {"distance_max_m", f.distance_max_m},
             {"left_ypr_deg", {c.left_ypr_deg.x(), c.left_ypr_deg.y(), c.left_ypr_deg.z()}},
             {"right_ypr_deg", {c.right_ypr_deg.x(), c.right_ypr_deg.y(), c.right_ypr_deg.z()}},
             {"focal_scale", {c.left_focal_scale, c.right_focal_scale}},
             {"k1", {c.left_k1, c.right_k1}},
             {"false_accept_mahalanobis", f.false_accept_mahalanobis},
             {"false_accept_gate", f.false_accept_gate}});
  }
  if (!r.survey.empty()) {
    j["options"]["survey_displaced_m"] = o.survey_displaced_m;
    j["survey_scores"] = Json::array();
    for (const SurveyScore& s : r.survey_scores) j["survey_scores"].push_back(SurveyScoreJson(s));
    j["survey"] = Json::array();
    for (const SurveyRecord& rec : r.survey) j["survey"].push_back(SurveyRecordJson(rec));
  }
  return j;
}

}  // namespace verge::evaluation
