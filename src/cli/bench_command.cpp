// verge bench [--scene SCENE] [--sequence SEQ] [--methods verging,photogrammetry]
//             [--trials N] [--seed S] [--out DIR] [--threads N] [--engine E] [--paper]
// Monte Carlo of whole localisation fixes along the bundled walk (bench.hpp), or with
// --paper the paper's single-junction experiments (bench_paper.hpp). Results on stdout,
// progress on stderr; CSV, JSON and PNG plots in --out.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "bench.hpp"
#include "bench_paper.hpp"
#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/common/error.hpp"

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

}  // namespace

CommandJob SetupBench(CLI::App& sub) {
  struct Args {
    std::string scene, sequence, methods = "verging,photogrammetry", out = "bench-out";
    std::string engine = "geometric", head_calibration = "rig";
    int trials = 20, threads = 0, stops = 0;
    std::uint64_t seed = 1;
    bool paper = false, no_plots = false, quiet = false, refine_calibration = false;
    double guess_m = 0.3, guess_deg = 10.0, misalignment_deg = 1.5;
  };
  auto a = std::make_shared<Args>();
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
  sub.add_option("--engine", a->engine,
                 "Measurement engine: geometric (noise model), synthetic (the verging loop and "
                 "photogrammetry code on a geometric head), rendered (on rendered images)")
      ->check(CLI::IsMember({"geometric", "synthetic", "rendered"}))
      ->capture_default_str();
  sub.add_option("--head-calibration", a->head_calibration,
                 "What the software believes: rig (section II.B calibration per trial), truth, "
                 "nominal")
      ->check(CLI::IsMember({"rig", "truth", "nominal"}))
      ->capture_default_str();
  sub.add_flag("--refine-calibration", a->refine_calibration,
               "Refine the head calibration along each trial's walk (with --head-calibration "
               "rig): each OK fix's estimate of the calibration error becomes the next fix's "
               "prior");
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
  sub.add_flag("--no-plots", a->no_plots, "Do not write PNG plots");
  sub.add_flag("--quiet", a->quiet, "No progress bar");
  return [a]() -> int {
    std::error_code ec;
    std::filesystem::create_directories(a->out, ec);
    VERGE_THROW_IF(ec, a->out << ": cannot create the output folder: " << ec.message());
    const Logger logger = StderrLogger(LogLevel::kWarning);
    if (a->paper) {
      bench::PaperOptions po;
      po.scene_path = a->scene.empty() ? DefaultScenePath() : a->scene;
      po.seed = a->seed;
      po.threads = a->threads;
      po.rendered = a->engine == "rendered";
      po.head_calibration = a->head_calibration;
      po.logger = logger;
      ProgressBar bar("bench --paper", !a->quiet);
      po.progress = bar.Callback();
      const bench::PaperResult r = bench::RunPaper(po);
      bar.Finish();
      std::printf("%s", bench::PaperReport(r).c_str());
      const std::vector<std::string> files = bench::WritePaperOutputs(r, a->out, !a->no_plots);
      for (const std::string& f : files) std::fprintf(stderr, "verge bench: wrote %s\n", f.c_str());
      return 0;
    }
    bench::BenchOptions o;
    o.sequence_path = a->sequence.empty() ? DefaultSequencePath() : a->sequence;
    o.scene_path = a->scene;
    o.methods = SplitList(a->methods);
    o.engine = a->engine;
    o.head_calibration = a->head_calibration;
    o.refine_calibration = a->refine_calibration;
    o.trials = a->trials;
    o.seed = a->seed;
    o.threads = a->threads;
    o.max_stops = a->stops;
    o.guess_translation_m = a->guess_m;
    o.guess_rotation_deg = a->guess_deg;
    o.max_misalignment_deg = a->misalignment_deg;
    o.logger = logger;
    ProgressBar bar("bench", !a->quiet);
    o.progress = bar.Callback();
    const bench::BenchResult r = bench::RunBench(o);
    bar.Finish();
    std::printf("%s", bench::SummaryTable(r).c_str());
    const std::string fixes_csv = a->out + "/fixes.csv";
    const std::string summary_csv = a->out + "/summary.csv";
    const std::string json = a->out + "/bench.json";
    bench::WriteFixesCsv(fixes_csv, r.fixes);
    bench::WriteSummaryCsv(summary_csv, r.summaries);
    WriteJsonFile(json, bench::ResultToJson(r));
    std::vector<std::string> files = {fixes_csv, summary_csv, json};
    if (!a->no_plots) {
      const std::string scene =
          a->scene.empty() ? localization::LoadSequence(o.sequence_path).scene_path : a->scene;
      for (const std::string& f : bench::WriteBenchPlots(r, a->out, scene)) files.push_back(f);
    }
    for (const std::string& f : files) std::fprintf(stderr, "verge bench: wrote %s\n", f.c_str());
    int false_accepts = 0;
    for (const auto& s : r.summaries) false_accepts += s.false_accepts;
    if (false_accepts > 0)
      std::fprintf(stderr, "verge bench: WARNING: %d FALSE ACCEPTS (OK fixes beyond the gates)\n",
                   false_accepts);
    return 0;
  };
}

}  // namespace verge::cli
