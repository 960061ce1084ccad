// verge measure [SCENE] [--distances A:B:STEP] [--misalignments A:B:STEP] [--trials N]
//               [--seed S] [--out DIR] [--json] [--rendered-distances LIST] [--full]
// Measures single junctions of the scene's CAD model by each method on the simulated head:
// the sweep preset of the single-junction study (evaluation/junction_study.hpp):
//   verging         closed loop (paper III) with M from the head model, calibrated head
//   verging-probe   closed loop with M from probing moves
//   verging-iib     closed loop, head calibrated by section II.B alone (no mount step)
//   verging-stale   closed loop with the head calibration made BEFORE the misalignment
//   photogrammetry  formula (1): calibrated intrinsics and baseline, pan/tilt zeros from the
//                   hard stops, cameras assumed parallel at vergence encoders zero
//   triangulation   the same shot, cv::stereoCalibrate (at that setting) + triangulation
// Two sweeps: over distances (scene as given) and over an extra yaw misalignment of the
// left camera at a fixed distance (the paper's Fig. 8). Synthetic observer (no images, the
// ideal detector with the scene's centring noise) for the sweeps; the rendered observer
// (images + junction tracker) at a few distances, end to end. This command parses, prints
// and plots.
// stdout: the table (or JSON); stderr: progress; DIR: measure.csv, plots (PNG).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "plot.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/junction_study.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::cli {

namespace {

using measurement::DepthSigmaLimit;
using Meas = evaluation::JunctionMeasurement;

std::vector<double> ParseRange(const std::string& text, const std::string& what) {
  std::vector<double> out;
  if (text.find(':') != std::string::npos) {
    std::string t = text;
    for (char& c : t) {
      if (c == ':') c = ' ';
    }
    std::istringstream in(t);
    double a, b, s;
    VERGE_THROW_IF(!(in >> a >> b >> s) || !std::isfinite(a) || !std::isfinite(b) || !(s > 0) ||
                       b < a || (b - a) / s > 1000,
                   what << ": expected START:STOP:STEP with STEP > 0, got '" << text << "'");
    for (double v = a; v <= b + 1e-9 * s; v += s) out.push_back(std::abs(v) < 1e-12 ? 0.0 : v);
  } else {
    std::string t = text;
    for (char& c : t) {
      if (c == ',') c = ' ';
    }
    std::istringstream in(t);
    double v;
    while (in >> v) {
      VERGE_THROW_IF(!std::isfinite(v), what << ": '" << text << "' has a non-finite number");
      out.push_back(v);
    }
    VERGE_THROW_IF(!in.eof(), what << ": cannot read '" << text << "' as numbers");
  }
  VERGE_THROW_IF(out.empty(), what << ": no values in '" << text << "'");
  return out;
}

// A CSV field's text with its double quotes doubled (RFC 4180).
std::string CsvQuoted(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '"') out += '"';
    out += c == '\n' ? ' ' : c;
  }
  return out;
}

struct Stat {
  int n = 0, ok = 0;
  double sum_abs = 0, sum_sq = 0, sum = 0, sum_3d = 0, sum_pct = 0, sum_it = 0, sum_t = 0,
         sum_limit = 0, sum_range = 0;
  void Add(const Meas& r) {
    ++n;
    if (!r.ok()) return;
    ++ok;
    sum += r.range_error_m;
    sum_abs += std::abs(r.range_error_m);
    sum_sq += r.range_error_m * r.range_error_m;
    sum_3d += r.error_m;
    sum_pct += 100.0 * r.error_m / r.distance_m;
    sum_it += r.iterations;
    sum_t += r.head_time_s;
    sum_limit += r.limit_m;
    sum_range += r.distance_m;
  }
  double Rms() const { return ok ? std::sqrt(sum_sq / ok) : NAN; }
  double Mean() const { return ok ? sum / ok : NAN; }
  double Std() const {
    return ok > 1 ? std::sqrt(std::max(0.0, (sum_sq - sum * sum / ok) / (ok - 1))) : NAN;
  }
  double Mean3d() const { return ok ? sum_3d / ok : NAN; }
  double Pct() const { return ok ? sum_pct / ok : NAN; }
  double Limit() const { return ok ? sum_limit / ok : NAN; }
};

std::vector<std::string> MethodNames() {
  std::vector<std::string> names;
  for (evaluation::JunctionMethod m : evaluation::SweepMethods())
    names.push_back(evaluation::JunctionMethodName(m));
  return names;
}

struct MeasureArgs {
  std::string scene;
  std::string distances = "0.7:4:0.3";
  std::string misalignments = "-1.5:1.5:0.5";
  std::string rendered_distances = "1,2,3";
  double misalignment_distance = 2.0;
  int trials = 4;
  int rendered_trials = 1;
  std::uint64_t seed = 1;
  std::string out;
  bool json = false;
  bool quiet = false;
  bool full = false;
};

// The sweeps' values, parsed and checked (--full widens them).
struct MeasurePlan {
  std::vector<double> distances, misalignments, rendered;
};

using StatMap = std::map<std::tuple<std::string, std::string, std::string, double>, Stat>;

void AddMeasureOptions(CLI::App& sub, MeasureArgs* args) {
  sub.add_option("scene", args->scene, "Scene file (JSON); default: the bundled mockup scene");
  sub.add_option("--distances", args->distances,
                 "Distances (m) of the synthetic distance sweep: START:STOP:STEP or a list");
  sub.add_option(
      "--misalignments", args->misalignments,
      "Extra left-camera yaw (deg) of the misalignment sweep: START:STOP:STEP or a list");
  sub.add_option("--misalignment-distance", args->misalignment_distance,
                 "Distance (m) of the misalignment sweep")
      ->check(CLI::Range(0.5, 10.0));
  sub.add_option("--rendered-distances", args->rendered_distances,
                 "Distances (m) measured end to end on rendered images ('' or 'none': skip)");
  sub.add_option("--trials", args->trials, "Junctions per distance / misalignment (synthetic)")
      ->check(CLI::Range(1, 10000));
  sub.add_option("--rendered-trials", args->rendered_trials, "Junctions per rendered distance")
      ->check(CLI::Range(0, 1000));
  sub.add_option("--seed", args->seed, "Seed of the placements and noise");
  sub.add_option("--out", args->out, "Folder for measure.csv and the plots");
  AddJsonFlag(sub, &args->json, "the table");
  AddQuietFlag(sub, &args->quiet);
  sub.add_flag("--full", args->full,
               "Full run: 25 synthetic trials, rendered distances 0.7:4:0.3 with 3 trials");
}

MeasurePlan ParsePlan(MeasureArgs* args) {
  if (args->full) {
    args->trials = std::max(args->trials, 25);
    args->rendered_distances = "0.7:4:0.3";
    args->rendered_trials = std::max(args->rendered_trials, 3);
  }
  MeasurePlan plan;
  plan.distances = ParseRange(args->distances, "--distances");
  plan.misalignments = ParseRange(args->misalignments, "--misalignments");
  std::vector<double>& rendered = plan.rendered;
  if (!args->rendered_distances.empty() && args->rendered_distances != "none") {
    rendered = ParseRange(args->rendered_distances, "--rendered-distances");
  }
  for (double d : plan.distances)
    VERGE_THROW_IF(d < 0.45, "--distances: " << d << " m is too close");
  for (double d : rendered)
    VERGE_THROW_IF(d < 0.45, "--rendered-distances: " << d << " m is too close");
  for (double m : plan.misalignments) {
    VERGE_THROW_IF(std::abs(m) > 10, "--misalignments: " << m << " deg is beyond +-10 deg");
  }
  return plan;
}

// The sweep preset of the single-junction study (evaluation/junction_study.hpp), with a
// progress bar.
evaluation::SweepResult RunSweeps(const MeasureArgs* args, const std::string& scene_path,
                                  const MeasurePlan& plan, const Logger& log) {
  evaluation::SweepOptions o;
  o.scene_path = scene_path;
  o.seed = args->seed;
  o.distances_m = plan.distances;
  for (double m : plan.misalignments) o.misalignments_rad.push_back(DegToRad(m));
  o.misalignment_distance_m = args->misalignment_distance;
  o.rendered_distances_m = plan.rendered;
  o.trials = args->trials;
  o.rendered_trials = args->rendered_trials;
  o.logger = log;
  auto bar = std::make_shared<ProgressBar>("verge measure", !args->quiet);
  o.progress = [bar](size_t done, size_t total, const std::string&) { bar->Update(done, total); };
  evaluation::SweepResult r = evaluation::RunSweep(o);
  bar->Finish();
  return r;
}

StatMap Aggregate(const std::vector<Meas>& rows) {
  StatMap stats;
  for (const Meas& r : rows) {
    const double key = r.experiment == evaluation::StudyExperiment::kMisalignment
                           ? r.misalignment_deg
                           : r.nominal_distance_m;
    stats[{evaluation::StudyExperimentName(r.experiment), simulation::ObserverName(r.observer),
           evaluation::JunctionMethodName(r.method), key}]
        .Add(r);
  }
  return stats;
}

// The tables on stdout (or the JSON with --json); returns the JSON of measure.json.
Json ReportMeasure(const MeasureArgs* args, const std::string& scene_path,
                   const evaluation::SweepResult& result, const StatMap& stats) {
  const double b = result.baseline_m;
  const std::vector<Meas>& rows = result.measurements;
  Json out_json = Json::array();
  auto paper = [](const std::string& method, double d) -> std::string {
    if (method.rfind("verging", 0) == 0) {
      if (d >= 2.5) return "~5 %";
      if (d <= 1.5) return "~10 %";
      return "";
    }
    if (method == "photogrammetry") return "~20 %";
    return "";
  };
  if (!args->json) {
    std::printf(
        "verge measure: %s; baseline %.3f m; centring noise %.2f px; vergence "
        "resolution %.3f deg\n",
        scene_path.c_str(), b, result.centring_px, RadToDeg(result.vergence_resolution_rad));
    std::printf(
        "range error = |p - c| - |p_true - c| (c: cyclopean point), 3-D error = "
        "|p - p_true|; limit = depth sigma of docs/method.md\n");
  }
  std::string last_block;
  for (const auto& [key, st] : stats) {
    const auto& [sweep, observer, method, value] = key;
    const double dist = sweep == "misalignment" ? args->misalignment_distance : value;
    const double limit = DepthSigmaLimit(dist, b, result.vergence_resolution_rad,
                                         result.centring_px, result.focal_px);
    Json j;
    j["sweep"] = sweep;
    j["observer"] = observer;
    j["method"] = method;
    j[sweep == "misalignment" ? "misalignment_deg" : "distance_m"] = value;
    j["n"] = st.n;
    j["ok"] = st.ok;
    j["range_rms_mm"] = 1e3 * st.Rms();
    j["range_mean_mm"] = 1e3 * st.Mean();
    j["range_std_mm"] = 1e3 * st.Std();
    j["err3d_mean_mm"] = 1e3 * st.Mean3d();
    j["err3d_percent"] = st.Pct();
    j["limit_mm"] = 1e3 * limit;
    j["rms_over_limit"] = st.Rms() / limit;
    j["iterations"] = st.ok ? st.sum_it / st.ok : NAN;
    j["head_time_s"] = st.ok ? st.sum_t / st.ok : NAN;
    out_json.push_back(j);
    if (args->json) continue;
    const std::string block = sweep + "/" + observer;
    if (block != last_block) {
      std::printf(
          "\n[%s sweep, %s observer%s]\n", sweep.c_str(), observer.c_str(),
          sweep == "misalignment"
              ? Format(", %.2f m, extra left-camera yaw", args->misalignment_distance).c_str()
              : "");
      std::printf("%-14s %7s %5s %10s %10s %10s %10s %8s %9s %7s %6s %7s %8s\n", "method",
                  sweep == "misalignment" ? "mis deg" : "dist m", "ok", "rng rms mm", "rng mean",
                  "rng std", "3d mean mm", "3d %", "limit mm", "x limit", "iter", "time s",
                  "paper");
      last_block = block;
    }
    std::printf(
        "%-14s %7.2f %2d/%-2d %10.2f %10.2f %10.2f %10.2f %8.2f %9.2f %7.2f %6.1f %7.2f "
        "%8s\n",
        method.c_str(), value, st.ok, st.n, 1e3 * st.Rms(), 1e3 * st.Mean(), 1e3 * st.Std(),
        1e3 * st.Mean3d(), st.Pct(), 1e3 * limit, st.Rms() / limit, st.ok ? st.sum_it / st.ok : NAN,
        st.ok ? st.sum_t / st.ok : NAN, paper(method, dist).c_str());
  }
  // Pooled over the distance sweep: the RMS of (range error / limit) and the mean 3-D
  // error in percent, per observer and method (the "within 1.5 times the limit").
  // n, ok, sum (range error / limit)^2, sum 3-D %, sum (3-D error / limit)^2
  std::map<std::pair<std::string, std::string>, std::array<double, 5>> pooled;
  for (const Meas& r : rows) {
    if (r.experiment != evaluation::StudyExperiment::kDistance) continue;
    auto& a =
        pooled[{simulation::ObserverName(r.observer), evaluation::JunctionMethodName(r.method)}];
    a[0] += 1;
    if (!r.ok()) continue;
    a[1] += 1;
    a[2] += std::pow(r.range_error_m / r.limit_m, 2);
    a[3] += 100.0 * r.error_m / r.distance_m;
    a[4] += std::pow(r.error_m / r.limit_m, 2);
  }
  Json pooled_json = Json::array();
  if (!args->json && !pooled.empty()) {
    std::printf("\n[distance sweep pooled: RMS of range error / limit over every fixation]\n");
    std::printf("%-10s %-14s %9s %14s %14s %10s\n", "observer", "method", "ok", "range / limit",
                "3-D / limit", "3d mean %");
  }
  for (const auto& [key, a] : pooled) {
    const double ratio = a[1] > 0 ? std::sqrt(a[2] / a[1]) : NAN;
    const double pct = a[1] > 0 ? a[3] / a[1] : NAN;
    const double ratio3d = a[1] > 0 ? std::sqrt(a[4] / a[1]) : NAN;
    pooled_json.push_back({{"observer", key.first},
                           {"method", key.second},
                           {"n", static_cast<int>(a[0])},
                           {"ok", static_cast<int>(a[1])},
                           {"range_rms_over_limit", ratio},
                           {"err3d_rms_over_limit", ratio3d},
                           {"err3d_percent", pct}});
    if (!args->json) {
      std::printf("%-10s %-14s %4d/%-4d %14.2f %14.2f %10.2f\n", key.first.c_str(),
                  key.second.c_str(), static_cast<int>(a[1]), static_cast<int>(a[0]), ratio,
                  ratio3d, pct);
    }
  }
  Json all;
  all["cells"] = out_json;
  all["pooled"] = pooled_json;
  if (args->json) std::printf("%s\n", all.dump(2).c_str());

  return all;
}

// measure.csv, measure.json and the plots into --out.
void WriteMeasureOutputs(const MeasureArgs* args, const evaluation::SweepResult& result,
                         const StatMap& stats, const Json& all) {
  const double b = result.baseline_m;
  const std::vector<Meas>& rows = result.measurements;
  if (!args->out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(args->out, ec);
    VERGE_THROW_IF(ec, args->out << ": cannot create the output folder (" << ec.message() << ")");
    {
      std::ofstream csv(args->out + "/measure.csv");
      VERGE_THROW_IF(!csv, args->out << "/measure.csv: cannot write");
      csv << "sweep,observer,method,distance_m,range_m,misalignment_deg,trial,status,ok,"
             "iterations,frames,head_time_s,err3d_m,range_err_m,sigma_m,limit_m,message\n";
      for (const Meas& r : rows) {
        csv << evaluation::StudyExperimentName(r.experiment) << ','
            << simulation::ObserverName(r.observer) << ','
            << evaluation::JunctionMethodName(r.method) << ',' << r.nominal_distance_m << ','
            << r.distance_m << ',' << r.misalignment_deg << ',' << r.trial << ','
            << evaluation::JunctionStatusName(r.status) << ',' << (r.ok() ? 1 : 0) << ','
            << r.iterations << ',' << r.frames << ',' << r.head_time_s << ','
            << (r.ok() ? r.error_m : NAN) << ',' << (r.ok() ? r.range_error_m : NAN) << ','
            << (r.ok() ? r.sigma_m : NAN) << ',' << r.limit_m << ",\"" << CsvQuoted(r.message)
            << "\"\n";
      }
    }
    WriteJsonFile(args->out + "/measure.json", all);
    // Plot 1: range RMS error vs distance, per method, with the limit.
    for (const std::string observer : {"synthetic", "rendered"}) {
      Plot p;
      p.title = std::string("Range error vs distance (") + observer + " observer)";
      p.xlabel = "distance (m)";
      p.ylabel = "RMS range error (mm, log)";
      p.log_y = true;
      for (const std::string& m : MethodNames()) {
        PlotSeries s;
        s.name = m;
        for (const auto& [key, st] : stats) {
          if (std::get<0>(key) != "distance" || std::get<1>(key) != observer ||
              std::get<2>(key) != m || st.ok == 0) {
            continue;
          }
          s.x.push_back(std::get<3>(key));
          s.y.push_back(1e3 * std::max(st.Rms(), 1e-5));
        }
        if (!s.x.empty()) p.series.push_back(s);
      }
      if (p.series.empty()) continue;
      PlotSeries lim, lim15;
      lim.name = "physical limit (docs/method.md)";
      lim15.name = "1.5 x limit";
      lim.style = PlotSeries::Style::kLine;
      lim15.style = PlotSeries::Style::kDashed;
      lim.color = lim15.color = {0, 0, 0};
      for (double d = 0.5; d <= 4.21; d += 0.1) {
        const double l = DepthSigmaLimit(d, b, result.vergence_resolution_rad, result.centring_px,
                                         result.focal_px);
        lim.x.push_back(d), lim.y.push_back(1e3 * l);
        lim15.x.push_back(d), lim15.y.push_back(1.5e3 * l);
      }
      p.series.push_back(lim);
      p.series.push_back(lim15);
      WritePlotPng(p, args->out + "/error_vs_distance_" + observer + ".png");
    }
    // Plot 2: signed mean range error vs misalignment (Fig. 8 style).
    {
      Plot p;
      p.title = Format("Range error vs left-camera yaw misalignment at %.1f m (synthetic)",
                       args->misalignment_distance);
      p.xlabel = "extra left-camera yaw (deg)";
      p.ylabel = "mean range error (mm), bars: std";
      for (const std::string& m : MethodNames()) {
        PlotSeries s;
        s.name = m;
        for (const auto& [key, st] : stats) {
          if (std::get<0>(key) != "misalignment" || std::get<2>(key) != m || st.ok == 0) continue;
          s.x.push_back(std::get<3>(key));
          s.y.push_back(1e3 * st.Mean());
          s.y_error.push_back(std::isfinite(st.Std()) ? 1e3 * st.Std() : 0.0);
        }
        if (!s.x.empty()) p.series.push_back(s);
      }
      if (!p.series.empty()) WritePlotPng(p, args->out + "/error_vs_misalignment.png");
    }
    // Plot 3: 3-D error in percent of the distance, with the paper's figures.
    {
      Plot p;
      p.title = "3-D error in % of the distance, with the paper's experimental figures";
      p.xlabel = "distance (m)";
      p.ylabel = "mean 3-D error (% of distance, log)";
      p.log_y = true;
      for (const std::string observer : {"synthetic", "rendered"}) {
        for (const std::string& m : MethodNames()) {
          PlotSeries s;
          s.name = m + " (" + observer + ")";
          s.style = observer == std::string("rendered") ? PlotSeries::Style::kPoints
                                                        : PlotSeries::Style::kLinePoints;
          for (const auto& [key, st] : stats) {
            if (std::get<0>(key) != "distance" || std::get<1>(key) != observer ||
                std::get<2>(key) != m || st.ok == 0) {
              continue;
            }
            s.x.push_back(std::get<3>(key));
            s.y.push_back(std::max(st.Pct(), 1e-4));
          }
          if (!s.x.empty()) p.series.push_back(s);
        }
      }
      PlotSeries pv, pp;
      pv.name = "paper: verging (10 % at 1 m, 5 % at >= 3 m)";
      pv.x = {1.0, 3.0, 4.0};
      pv.y = {10.0, 5.0, 5.0};
      pv.style = PlotSeries::Style::kDashed;
      pv.color = {0, 0, 0};
      pp.name = "paper: photogrammetry (~20 %)";
      pp.x = {1.0, 4.0};
      pp.y = {20.0, 20.0};
      pp.style = PlotSeries::Style::kDashed;
      pp.color = {120, 120, 120};
      p.series.push_back(pv);
      p.series.push_back(pp);
      WritePlotPng(p, args->out + "/percent_vs_distance.png");
    }
    if (!args->quiet)
      std::fprintf(stderr, "verge measure: wrote %s/{measure.csv,measure.json,*.png}\n",
                   args->out.c_str());
  }
}

}  // namespace

CommandJob SetupMeasure(CLI::App& sub) {
  auto args = std::make_shared<MeasureArgs>();
  AddMeasureOptions(sub, args.get());
  return [args]() -> int {
    const MeasurePlan plan = ParsePlan(args.get());
    const std::string scene_path = args->scene.empty() ? DefaultScenePath() : args->scene;
    const Logger log = StderrLogger(args->quiet ? LogLevel::kWarning : LogLevel::kInfo);
    const evaluation::SweepResult result = RunSweeps(args.get(), scene_path, plan, log);
    const StatMap stats = Aggregate(result.measurements);
    const Json all = ReportMeasure(args.get(), scene_path, result, stats);
    WriteMeasureOutputs(args.get(), result, stats, all);
    return 0;
  };
}

}  // namespace verge::cli
