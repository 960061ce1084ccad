// The report, CSV, JSON and plots of `verge bench --paper` (evaluation/junction_study.hpp).
#include <cmath>
#include <fstream>
#include <sstream>

#include "bench_report.hpp"
#include "cli_util.hpp"
#include "plot.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"

namespace verge::cli::bench {

using evaluation::ClaimFor;
using evaluation::LimitPercent;
using evaluation::MeanErrorPercent;
using evaluation::PaperBin;
using evaluation::PaperClaim;
using evaluation::PaperMeasurement;
using evaluation::PaperResult;

namespace {

using evaluation::JunctionMethod;
using evaluation::JunctionMethodName;
using evaluation::StudyExperiment;

const JunctionMethod kMethods[] = {JunctionMethod::kVerging, JunctionMethod::kPhotogrammetry,
                                   JunctionMethod::kTriangulation};

std::string Pct(double v) {
  return std::isfinite(v) ? Format("%8.3f", v) : std::string("       -");
}

}  // namespace

std::string PaperReport(const PaperResult& r) {
  std::ostringstream os;
  int failures = 0, total = 0;
  for (const PaperMeasurement& m : r.measurements) total++, failures += !m.ok();
  os << Format("verge bench --paper: %zu single-junction measurements (%d failed), %s, %.1f s\n\n",
               r.measurements.size(), failures,
               r.options.rendered ? "rendered images + CAD junction tracker"
                                  : "synthetic detector (truth + centring noise)",
               r.wall_time_s);
  os << "Fig. 8: mean error (% of distance) against the yaw misalignment of the LEFT camera\n"
        "(paper: verging insensitive to it, photogrammetry error grows with it)\n";
  os << Format("%10s %15s %15s %15s\n", "yaw_deg", "verging%", "photogramm.%", "triangul.%");
  const double lo = r.bins.front().lo_m, hi = r.bins.back().hi_m;
  for (size_t i = 0; i < r.options.misalignments_rad.size(); ++i) {
    os << Format("%10.2f", RadToDecimalDeg(r.options.misalignments_rad[i]));
    for (const JunctionMethod m : kMethods)
      os << "        "
         << Pct(MeanErrorPercent(r, StudyExperiment::kFig8, m, static_cast<int>(i), lo, hi));
    os << "\n";
  }
  os << "\nSection IV table: error in % of distance, the scene's imperfections, "
     << r.options.table_repeats << " calibrated rigs\n";
  os << Format("%8s %5s %9s %9s %9s %9s %9s %9s\n", "range", "n", "verging", "paper", "photogr.",
               "paper", "triang.", "limit");
  for (const PaperBin& b : r.bins) {
    int n = 0;
    const double v = MeanErrorPercent(r, StudyExperiment::kTable, JunctionMethod::kVerging, -1,
                                      b.lo_m, b.hi_m, &n);
    const double p = MeanErrorPercent(r, StudyExperiment::kTable, JunctionMethod::kPhotogrammetry,
                                      -1, b.lo_m, b.hi_m);
    const double t = MeanErrorPercent(r, StudyExperiment::kTable, JunctionMethod::kTriangulation,
                                      -1, b.lo_m, b.hi_m);
    const PaperClaim c = ClaimFor(b.label);
    os << Format("%8s %5d %s %s %s %s %s %s\n", b.label.c_str(), n, Pct(v).c_str(),
                 Pct(c.verging_percent).c_str(), Pct(p).c_str(),
                 Pct(c.photogrammetry_percent).c_str(), Pct(t).c_str(),
                 Pct(LimitPercent(r, 0.5 * (b.lo_m + b.hi_m))).c_str());
  }
  os << "limit: the 1-sigma depth limit (encoder quantisation + centring noise) at the "
        "bin centre, % of distance\n";
  return os.str();
}

Json PaperJson(const PaperResult& r) {
  Json j;
  j["fig8"] = Json::array();
  const double lo = r.bins.front().lo_m, hi = r.bins.back().hi_m;
  for (size_t i = 0; i < r.options.misalignments_rad.size(); ++i) {
    Json row{{"left_yaw_deg", RadToDecimalDeg(r.options.misalignments_rad[i])}};
    for (const JunctionMethod m : kMethods) {
      const double v = MeanErrorPercent(r, StudyExperiment::kFig8, m, static_cast<int>(i), lo, hi);
      row[std::string(JunctionMethodName(m)) + "_percent"] =
          std::isfinite(v) ? Json(v) : Json(nullptr);
    }
    j["fig8"].push_back(row);
  }
  j["table"] = Json::array();
  for (const PaperBin& b : r.bins) {
    Json row{{"range", b.label}, {"lo_m", b.lo_m}, {"hi_m", b.hi_m}};
    for (const JunctionMethod m : kMethods) {
      int n = 0;
      const double v = MeanErrorPercent(r, StudyExperiment::kTable, m, -1, b.lo_m, b.hi_m, &n);
      row[std::string(JunctionMethodName(m)) + "_percent"] =
          std::isfinite(v) ? Json(v) : Json(nullptr);
      row[std::string(JunctionMethodName(m)) + "_n"] = n;
    }
    const PaperClaim c = ClaimFor(b.label);
    row["paper_verging_percent"] =
        std::isfinite(c.verging_percent) ? Json(c.verging_percent) : Json(nullptr);
    row["paper_photogrammetry_percent"] =
        std::isfinite(c.photogrammetry_percent) ? Json(c.photogrammetry_percent) : Json(nullptr);
    row["limit_percent"] = LimitPercent(r, 0.5 * (b.lo_m + b.hi_m));
    j["table"].push_back(row);
  }
  j["seed"] = r.options.seed;
  j["rendered"] = r.options.rendered;
  j["wall_time_s"] = r.wall_time_s;
  return j;
}

std::vector<std::string> WritePaperOutputs(const PaperResult& r, const std::string& dir,
                                           bool plots) {
  std::vector<std::string> files;
  const std::string csv = dir + "/paper_measurements.csv";
  {
    std::ofstream out(csv);
    VERGE_THROW_IF(!out, csv << ": cannot open for writing");
    out << "experiment,setting,misalignment_deg,method,junction_id,distance_m,status,error_m,"
           "range_error_m,error_percent,head_time_s\n";
    for (const PaperMeasurement& m : r.measurements)
      out << StudyExperimentName(m.experiment) << "," << m.setting << "," << m.misalignment_deg
          << "," << JunctionMethodName(m.method) << "," << m.junction_id << "," << m.distance_m
          << "," << JunctionStatusName(m.status) << "," << m.error_m << "," << m.range_error_m
          << "," << (m.ok() ? m.error_percent() : 0.0) << "," << m.head_time_s << "\n";
    VERGE_THROW_IF(!out, csv << ": write failed");
  }
  files.push_back(csv);
  const std::string json = dir + "/paper.json";
  WriteJsonFile(json, PaperJson(r));
  files.push_back(json);
  if (!plots) return files;
  const double lo = r.bins.front().lo_m, hi = r.bins.back().hi_m;

  // Fig. 8 beside ours.
  Plot fig8;
  fig8.title = "Fig. 8 (ours): error vs left-camera yaw; paper: verging flat, photogrammetry grows";
  fig8.xlabel = "initial misalignment of the left camera (deg)";
  fig8.ylabel = "mean error (% of distance, log)";
  fig8.log_y = true;
  for (const JunctionMethod m : kMethods) {
    PlotSeries s;
    s.name = JunctionMethodName(m);
    for (size_t i = 0; i < r.options.misalignments_rad.size(); ++i) {
      const double v = MeanErrorPercent(r, StudyExperiment::kFig8, m, static_cast<int>(i), lo, hi);
      if (!std::isfinite(v) || v <= 0) continue;
      s.x.push_back(RadToDecimalDeg(r.options.misalignments_rad[i]));
      s.y.push_back(v);
    }
    if (!s.x.empty()) fig8.series.push_back(s);
  }
  if (!fig8.series.empty()) {
    const std::string png = dir + "/paper_fig8.png";
    WritePlotPng(fig8, png);
    files.push_back(png);
  }

  // Section IV table: error % vs distance, the paper's figures and the physical limit.
  Plot table;
  table.title = "Error vs distance (scene imperfections) beside the paper's section IV figures";
  table.xlabel = "distance (m)";
  table.ylabel = "error (% of distance, log)";
  table.log_y = true;
  for (const JunctionMethod m : kMethods) {
    PlotSeries s;
    s.name = std::string(JunctionMethodName(m)) + " (ours)";
    s.style = PlotSeries::Style::kPoints;
    for (const PaperMeasurement& pm : r.measurements)
      if (pm.experiment == StudyExperiment::kTable && pm.method == m && pm.ok() &&
          pm.error_percent() > 0) {
        s.x.push_back(pm.distance_m);
        s.y.push_back(pm.error_percent());
      }
    if (!s.x.empty()) table.series.push_back(s);
  }
  PlotSeries pv{"paper: verging", {1.0, 3.0, 4.0}, {10.0, 5.0, 5.0}, {}};
  pv.style = PlotSeries::Style::kDashed;
  PlotSeries pp{"paper: photogrammetry", {1.0, 4.0}, {20.0, 20.0}, {}};
  pp.style = PlotSeries::Style::kDashed;
  PlotSeries limit;
  limit.name = "physical limit (1 sigma depth)";
  limit.style = PlotSeries::Style::kLine;
  for (double d = 0.7; d <= 4.5; d += 0.1) {
    limit.x.push_back(d);
    limit.y.push_back(LimitPercent(r, d));
  }
  table.series.push_back(pv);
  table.series.push_back(pp);
  table.series.push_back(limit);
  const std::string png = dir + "/paper_table.png";
  WritePlotPng(table, png);
  files.push_back(png);
  return files;
}

}  // namespace verge::cli::bench
