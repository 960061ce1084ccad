// verge bench [--scene SCENE] [--sequence SEQ] [--methods verging,photogrammetry]
//             [--trials N] [--seed S] [--out DIR] [--threads N] [--simulation S] [--paper]
//             [--shard K/N] [--merge DIR...]
// Monte Carlo of whole localisation fixes along the bundled walk (evaluation/walk_bench.hpp),
// or with --paper the paper's single-junction experiments (evaluation/junction_study.hpp).
// --shard K/N runs the K-th (1-based) of N disjoint slices of the trials and writes its raw
// records to --out/shard-K-of-N.json; --merge combines shards into the unsharded tables and
// plots (evaluation/bench_shards.hpp). Results on stdout, progress on stderr; CSV, JSON and
// PNG plots in --out.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "bench_report.hpp"
#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/common/error.hpp"
#include "verge/common/reproducibility.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/bench_shards.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/simulation/scene.hpp"

namespace verge::cli {

namespace {

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

struct BenchArgs {
  std::string scene, sequence, methods = "verging,photogrammetry", out = "bench-out";
  std::string simulation = "geometric", head_calibration = "rig";
  int trials = 20, threads = 0, stops = 0;
  std::uint64_t seed = 1;
  bool paper = false, no_plots = false, quiet = false, json = false, refine_calibration = false;
  double guess_m = 0.3, guess_deg = 10.0, misalignment_deg = 1.5;
  int paper_junctions = 6, paper_repeats = 4;
  std::string paper_misalignments;  // empty: the study's default
  std::string shard;                // "K/N"
  std::vector<std::string> merge;   // shard folders or files
  std::string as_built;             // "3mm,0.2deg"
  std::string model_tolerance;      // "3mm,0.2deg", "none"
  std::string survey_displaced = "5mm";
  std::string plan = "d-optimal";
  std::string recover;  // "2m,45deg"
  bool check_lines = false;
};

// "K/N" with 1 <= K <= N: the 0-based index and the count.
void ParseShard(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  int k = 0, n = 0;
  try {
    size_t used_k = 0, used_n = 0;
    VERGE_THROW_IF(slash == std::string::npos, "");
    k = std::stoi(text.substr(0, slash), &used_k);
    n = std::stoi(text.substr(slash + 1), &used_n);
    VERGE_THROW_IF(used_k != slash || used_n != text.size() - slash - 1, "");
  } catch (const std::exception&) {
    throw Error("--shard: expected K/N (e.g. 3/8), got '" + text + "'");
  }
  VERGE_THROW_IF(n < 1 || k < 1 || k > n,
                 "--shard: expected K/N with 1 <= K <= N, got '" << text << "'");
  *index = k - 1;
  *count = n;
}

void AddBenchOptions(CLI::App& sub, BenchArgs* a) {
  sub.add_option("--scene", a->scene, "Scene file (default: the walk's scene, or the mockup's)");
  sub.add_option("--sequence", a->sequence, "Walk (sequence file; default: the bundled walk)");
  sub.add_option("--methods", a->methods, "Comma-separated methods: verging, photogrammetry")
      ->capture_default_str();
  sub.add_option("--trials", a->trials, "Monte Carlo trials (one walk each)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  sub.add_option("--seed", a->seed, "Seed of every random draw")->capture_default_str();
  sub.add_option("--out", a->out, "Output folder (CSV, JSON, PNG)")->capture_default_str();
  sub.add_option("--threads", a->threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  sub.add_option("--simulation", a->simulation,
                 "What measures: geometric (fixations drawn from the noise model), synthetic "
                 "(the verging loop and photogrammetry code on a geometric head, detectors "
                 "projecting the truth with noise), rendered (the same on rendered images)")
      ->check(CLI::IsMember({"geometric", "synthetic", "rendered"}))
      ->capture_default_str();
  sub.add_option("--head-calibration", a->head_calibration,
                 "What the software believes: rig (section II.B calibration per trial), truth, "
                 "nominal, or a head file from `verge calibrate --out DIR` (DIR/head.json; the "
                 "trials' head is then the scene's own, as calibrated)")
      ->capture_default_str();
  sub.add_flag("--refine-calibration", a->refine_calibration,
               "Refine the head calibration along each trial's walk (with --head-calibration "
               "rig): each OK fix's estimate of the calibration error becomes the next fix's "
               "prior");
  AddPlanOption(sub, &a->plan);
  AddRecoverOption(sub, &a->recover);
  AddCheckLinesOption(sub, &a->check_lines);
  sub.add_option("--as-built", a->as_built,
                 "Draw every trial's structure as built: each CAD part shifted and turned about "
                 "its centroid by Gaussian amounts of these sigmas per axis (e.g. 3mm,0.2deg), "
                 "the parts and boxes the scene's \"as_built\" lists as listed (default: the "
                 "scene's sigmas)");
  sub.add_option("--model-tolerance", a->model_tolerance,
                 "What the localiser is told of the CAD's accuracy (part shift and rotation "
                 "sigmas, e.g. 3mm,0.2deg, or none; default: the scene's \"model_tolerance\")");
  sub.add_option("--survey-displaced", a->survey_displaced,
                 "With an as-built world and a model tolerance, each trial's walk is surveyed "
                 "(survey.csv): a part truly shifted by this much or more should be flagged")
      ->capture_default_str();
  sub.add_option("--stops", a->stops, "Use only the first N stops of the walk (0 = all)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  sub.add_option("--guess-error", a->guess_m, "First guess translation error (m)")
      ->capture_default_str();
  sub.add_option("--guess-rotation", a->guess_deg, "First guess yaw error (deg)")
      ->capture_default_str();
  sub.add_option("--max-misalignment", a->misalignment_deg,
                 "Largest camera mount yaw/pitch/roll drawn per trial (deg)")
      ->capture_default_str();
  sub.add_flag("--paper", a->paper,
               "Reproduce the paper's experiments (Fig. 8 and the table of section IV)");
  sub.add_option("--paper-junctions", a->paper_junctions,
                 "--paper: junctions per distance bin (~1 m, ~2 m, >= 3 m)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  sub.add_option("--paper-repeats", a->paper_repeats,
                 "--paper: independently calibrated rigs of the section IV table")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  sub.add_option("--paper-misalignments", a->paper_misalignments,
                 "--paper: comma-separated left-camera yaws (deg) of Fig. 8 (default "
                 "-1.5 to 1.5 in steps of 0.25)");
  auto* shard = sub.add_option("--shard", a->shard,
                               "Run only the K-th of N disjoint slices of the trials (K/N, "
                               "1 <= K <= N) and write its raw records to "
                               "OUT/shard-K-of-N.json; each trial keeps its unsharded seed");
  auto* merge = sub.add_option("--merge", a->merge,
                               "Combine shards (folders of shard-*.json, or shard files) into "
                               "the tables, CSV, JSON and plots of the unsharded run");
  shard->excludes(merge);
  auto* paper = sub.get_option("--paper");
  paper->excludes(shard);
  paper->excludes(merge);
  sub.add_flag("--no-plots", a->no_plots, "Do not write PNG plots");
  AddJsonFlag(sub, &a->json,
              "the results (bench.json, or paper.json with --paper) instead of "
              "the table");
  AddQuietFlag(sub, &a->quiet);
}

int RunPaperJob(const BenchArgs& a, const Logger& logger) {
  evaluation::PaperOptions po;
  po.scene_path = a.scene.empty() ? DefaultScenePath() : a.scene;
  po.seed = a.seed;
  po.threads = a.threads;
  po.rendered = a.simulation == "rendered";
  po.head_calibration = a.head_calibration;
  po.junctions_per_bin = a.paper_junctions;
  po.table_repeats = a.paper_repeats;
  if (!a.paper_misalignments.empty()) {
    po.misalignments_rad.clear();
    for (const std::string& v : SplitList(a.paper_misalignments)) {
      try {
        size_t used = 0;
        po.misalignments_rad.push_back(DegToRad(std::stod(v, &used)));
        VERGE_THROW_IF(used != v.size(), "");
      } catch (const std::exception&) {
        throw Error("--paper-misalignments: '" + v + "' is not a number (deg)");
      }
    }
  }
  po.logger = logger;
  ProgressBar bar("bench --paper", !a.quiet);
  po.progress = bar.Callback();
  const evaluation::PaperResult r = evaluation::RunPaper(po);
  bar.Finish();
  if (a.json)
    std::printf("%s\n", bench::PaperJson(r).dump(2).c_str());
  else
    std::printf("%s", bench::PaperReport(r).c_str());
  const std::vector<std::string> files = bench::WritePaperOutputs(r, a.out, !a.no_plots);
  if (!a.quiet)
    for (const std::string& f : files) std::fprintf(stderr, "verge bench: wrote %s\n", f.c_str());
  return 0;
}

evaluation::BenchOptions WalkOptions(const BenchArgs& a, const Logger& logger) {
  evaluation::BenchOptions o;
  o.sequence_path = a.sequence.empty() ? DefaultSequencePath() : a.sequence;
  o.scene_path = a.scene;
  o.methods.clear();
  for (const std::string& m : SplitList(a.methods)) {
    try {
      o.methods.push_back(localization::ParseMethod(m));
    } catch (const Error& e) {
      throw Error(std::string("--methods: ") + e.what());
    }
  }
  o.engine = a.simulation;
  o.head_calibration = a.head_calibration;
  if (a.head_calibration != "rig" && a.head_calibration != "truth" &&
      a.head_calibration != "nominal") {
    o.head_calibration = "given";
    o.given_belief = measurement::ReadHeadCalibration(a.head_calibration);
    o.given_belief_path = a.head_calibration;
  }
  o.refine_calibration = a.refine_calibration;
  o.plan = localization::ParseVisitPlan(a.plan);
  if (!a.recover.empty())
    ParseRecover(a.recover, "--recover", &o.lost_sigma_translation_m, &o.lost_sigma_rotation_rad,
                 &o.lost_sigma_tilt_rad);
  o.check_lines = a.check_lines;
  o.trials = a.trials;
  o.seed = a.seed;
  o.threads = a.threads;
  o.max_stops = a.stops;
  o.guess_translation_m = a.guess_m;
  o.guess_rotation_rad = DegToRad(a.guess_deg);
  o.max_misalignment_rad = DegToRad(a.misalignment_deg);
  if (!a.shard.empty()) ParseShard(a.shard, &o.shard_index, &o.shard_count);
  if (!a.as_built.empty()) {
    // The scene's as-built block with these sigmas: its listed parts and extra boxes stay.
    const std::string scene_path = o.scene_path.empty()
                                       ? localization::LoadSequence(o.sequence_path).scene_path
                                       : o.scene_path;
    simulation::AsBuiltSpec spec = simulation::LoadScene(scene_path).as_built;
    ParseLengthAndAngle(a.as_built, "--as-built", &spec.part_shift_sigma_m,
                        &spec.part_rotation_sigma_rad);
    spec.Validate("--as-built");
    o.as_built = spec;
  }
  o.survey_displaced_m =
      ParseQuantity(a.survey_displaced, QuantityKind::kLength, "--survey-displaced");
  if (!a.model_tolerance.empty()) {
    localization::ModelTolerance t;
    ParseLengthAndAngle(a.model_tolerance, "--model-tolerance", &t.part_shift_sigma_m,
                        &t.part_rotation_sigma_rad);
    t.Validate();
    o.model_tolerance = t;
  }
  o.logger = logger;
  return o;
}

// The table on stdout; CSV, JSON and plots into a.out.
int ReportWalk(const BenchArgs& a, const evaluation::BenchResult& r) {
  if (a.json)
    std::printf("%s\n", evaluation::ResultToJson(r).dump(2).c_str());
  else
    std::printf("%s", bench::SummaryTable(r).c_str());
  const std::string fixes_csv = a.out + "/fixes.csv";
  const std::string summary_csv = a.out + "/summary.csv";
  const std::string json = a.out + "/bench.json";
  evaluation::WriteFixesCsv(fixes_csv, r.fixes);
  evaluation::WriteSummaryCsv(summary_csv, r.summaries);
  Json record = evaluation::ResultToJson(r);
  // Which LAPACK made the figures (docs/reliability.md "Determinism").
  record["lapack"] = LoadedLibraryPath("liblapack.so");
  WriteJsonFile(json, record);
  std::vector<std::string> files = {fixes_csv, summary_csv, json};
  if (!r.survey.empty()) {
    const std::string survey_csv = a.out + "/survey.csv";
    evaluation::WriteSurveyCsv(survey_csv, r.survey);
    files.push_back(survey_csv);
  }
  if (!a.no_plots) {
    const std::string scene = r.options.scene_path.empty()
                                  ? localization::LoadSequence(r.options.sequence_path).scene_path
                                  : r.options.scene_path;
    for (const std::string& f : bench::WriteBenchPlots(r, a.out, scene)) files.push_back(f);
  }
  if (!a.quiet)
    for (const std::string& f : files) std::fprintf(stderr, "verge bench: wrote %s\n", f.c_str());
  const int code = bench::WalkExitCode(r);
  if (code != 0) {
    int false_accepts = 0;
    for (const auto& s : r.summaries) false_accepts += s.false_accepts;
    std::fprintf(stderr, "verge bench: %d FALSE ACCEPTS (OK fixes beyond the gates): exit %d\n",
                 false_accepts, code);
  }
  return code;
}

int RunWalkJob(const BenchArgs& a, const Logger& logger) {
  evaluation::BenchOptions o = WalkOptions(a, logger);
  ProgressBar bar("bench", !a.quiet);
  o.progress = bar.Callback();
  const evaluation::BenchResult r = evaluation::RunBench(o);
  bar.Finish();
  if (o.shard_count > 1 || !a.shard.empty()) {
    // A shard: its slice's table on stdout (for a look), the raw records for --merge.
    std::printf("%s", bench::SummaryTable(r).c_str());
    const std::string path = a.out + "/" + evaluation::ShardFileName(o.shard_index, o.shard_count);
    evaluation::WriteShard(path, r);
    if (!a.quiet) std::fprintf(stderr, "verge bench: wrote %s\n", path.c_str());
    return 0;
  }
  return ReportWalk(a, r);
}

int RunMergeJob(const BenchArgs& a) {
  const std::vector<std::string> files = evaluation::FindShardFiles(a.merge);
  std::vector<evaluation::BenchResult> shards;
  for (const std::string& f : files) shards.push_back(evaluation::ReadShard(f));
  const evaluation::BenchResult r = evaluation::MergeShards(shards, files);
  if (!a.quiet)
    std::fprintf(stderr, "verge bench: merged %zu shards (%zu fixes)\n", shards.size(),
                 r.fixes.size());
  return ReportWalk(a, r);
}

}  // namespace

CommandJob SetupBench(CLI::App& sub) {
  auto a = std::make_shared<BenchArgs>();
  AddBenchOptions(sub, a.get());
  return [a]() -> int {
    std::error_code ec;
    std::filesystem::create_directories(a->out, ec);
    VERGE_THROW_IF(ec, a->out << ": cannot create the output folder: " << ec.message());
    const Logger logger = StderrLogger(LogLevel::kWarning);
    // Trials split over threads or shards give the figures of one thread only where the
    // numerical libraries are bit-reproducible (verge/common/reproducibility.hpp).
    if (a->merge.empty() && (a->threads != 1 || !a->shard.empty())) {
      const std::string warning = ReproducibilityWarning();
      if (!warning.empty()) logger.Warning(warning);
    }
    if (a->paper) return RunPaperJob(*a, logger);
    if (!a->merge.empty()) return RunMergeJob(*a);
    return RunWalkJob(*a, logger);
  };
}

}  // namespace verge::cli
