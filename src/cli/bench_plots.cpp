// The plots of `verge bench` (evaluation/walk_bench.hpp): error against distance, against
// misalignment, the error CDFs, the head time CDF with its motion bound, and a top view of the
// mockup with the trajectories and 2-sigma ellipses.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

#include "bench_report.hpp"
#include "cli_util.hpp"
#include "plot.hpp"
#include "top_view.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/scene_and_model.hpp"

namespace verge::cli::bench {

using evaluation::BenchResult;
using evaluation::FixRecord;

namespace {

PlotSeries Points(const std::string& name) {
  PlotSeries s;
  s.name = name;
  s.style = PlotSeries::Style::kPoints;
  return s;
}

// Mean of y in equal-width bins of x (bins with no sample skipped).
PlotSeries BinnedMean(const std::string& name, const std::vector<double>& x,
                      const std::vector<double>& y, double lo, double hi, int bins) {
  PlotSeries s;
  s.name = name;
  s.style = PlotSeries::Style::kLinePoints;
  for (int b = 0; b < bins; ++b) {
    const double a = lo + (hi - lo) * b / bins, c = lo + (hi - lo) * (b + 1) / bins;
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < x.size(); ++i)
      if (x[i] >= a && (x[i] < c || (b == bins - 1 && x[i] <= c))) sum += y[i], ++n;
    if (n) {
      s.x.push_back(0.5 * (a + c));
      s.y.push_back(sum / n);
    }
  }
  return s;
}

// The empirical CDF of `v` as a staircase.
PlotSeries Cdf(const std::string& name, std::vector<double> v, PlotSeries::Style style) {
  std::sort(v.begin(), v.end());
  PlotSeries s;
  s.name = name;
  s.style = style;
  for (size_t i = 0; i < v.size(); ++i) {
    s.x.push_back(v[i]);
    s.y.push_back(static_cast<double>(i) / v.size());
    s.x.push_back(v[i]);
    s.y.push_back(static_cast<double>(i + 1) / v.size());
  }
  return s;
}

}  // namespace

std::vector<std::string> WriteBenchPlots(const BenchResult& r, const std::string& dir,
                                         const std::string& scene_path) {
  std::vector<std::string> files;
  const std::vector<std::string> methods = evaluation::MethodNames(r.options.methods);

  // 1. Translation error against the mean distance of the junctions used.
  {
    Plot p;
    p.title = "Pose translation error vs mean junction distance (OK fixes)";
    p.xlabel = "mean distance of the junctions used (m)";
    p.ylabel = "translation error (mm, log)";
    p.log_y = true;
    for (const std::string& m : methods) {
      PlotSeries s = Points(m);
      for (const FixRecord& f : r.fixes)
        if (localization::MethodName(f.method) == m && f.ok() && f.translation_error_m > 0) {
          s.x.push_back(f.distance_mean_m);
          s.y.push_back(1e3 * f.translation_error_m);
        }
      if (!s.x.empty()) p.series.push_back(s);
    }
    if (!p.series.empty()) {
      files.push_back(dir + "/error_vs_distance.png");
      WritePlotPng(p, files.back());
    }
  }

  // 2. Error against the trial's largest camera misalignment (Fig. 8's question on whole
  // fixes: verging should stay flat, photogrammetry grow).
  {
    Plot p;
    p.title =
        "Pose error vs camera misalignment (paper Fig. 8: verging flat, photogrammetry grows)";
    p.xlabel = "largest |yaw|, |pitch|, |roll| of the two camera mounts in the trial (deg)";
    p.ylabel = "translation error (mm, log); lines: binned means";
    p.log_y = true;
    const double hi = std::max(0.1, RadToDecimalDeg(r.options.max_misalignment_rad));
    for (const std::string& m : methods) {
      PlotSeries s = Points(m);
      for (const FixRecord& f : r.fixes)
        if (localization::MethodName(f.method) == m && f.ok() && f.translation_error_m > 0) {
          s.x.push_back(f.conditions.max_misalignment_deg());
          s.y.push_back(1e3 * f.translation_error_m);
        }
      if (s.x.empty()) continue;
      PlotSeries mean = BinnedMean(m + " (mean)", s.x, s.y, 0.0, hi, 6);
      p.series.push_back(s);
      p.series.push_back(mean);
    }
    if (!p.series.empty()) {
      files.push_back(dir + "/error_vs_misalignment.png");
      WritePlotPng(p, files.back());
    }
  }

  // 3. CDFs of the translation and rotation errors.
  for (int which = 0; which < 2; ++which) {
    Plot p;
    p.title = which == 0 ? "CDF of the translation error (OK fixes)"
                         : "CDF of the rotation error (OK fixes)";
    p.xlabel = which == 0 ? "translation error (mm)" : "rotation error (deg)";
    p.ylabel = "fraction of fixes";
    p.y_min = 0;
    p.y_max = 1;
    for (const std::string& m : methods) {
      std::vector<double> v;
      for (const FixRecord& f : r.fixes)
        if (localization::MethodName(f.method) == m && f.ok())
          v.push_back(which == 0 ? 1e3 * f.translation_error_m : f.rotation_error_deg);
      if (v.empty()) continue;
      p.series.push_back(Cdf(m, v, PlotSeries::Style::kLine));
    }
    if (!p.series.empty()) {
      files.push_back(dir + (which == 0 ? "/cdf_translation.png" : "/cdf_rotation.png"));
      WritePlotPng(p, files.back());
    }
  }

  // 4. CDF of the head time per fix (every fix), with the motion bound of the same visits
  // (the joints' minimal trapezoidal times plus a frame a junction): how far the head is
  // from what its motors allow.
  {
    Plot p;
    p.title = "CDF of the head time per fix (solid) and of its motion bound (dashed)";
    p.xlabel = "head time of a fix (s)";
    p.ylabel = "fraction of fixes";
    p.y_min = 0;
    p.y_max = 1;
    const std::array<int, 3> palette[] = {{200, 60, 20}, {30, 120, 220}, {40, 160, 40}};
    for (size_t mi = 0; mi < methods.size(); ++mi) {
      std::vector<double> head, bound;
      for (const FixRecord& f : r.fixes)
        if (localization::MethodName(f.method) == methods[mi])
          head.push_back(f.head_time_s), bound.push_back(f.motion_bound_s);
      if (head.empty()) continue;
      p.series.push_back(Cdf(methods[mi], head, PlotSeries::Style::kLine));
      p.series.push_back(Cdf("", bound, PlotSeries::Style::kDashed));
      p.series[p.series.size() - 2].color = p.series.back().color = palette[mi % 3];
    }
    if (!p.series.empty()) {
      files.push_back(dir + "/cdf_head_time.png");
      WritePlotPng(p, files.back());
    }
  }

  // 5. Top view: the model's feature lines on the floor plane, trial 0's true and estimated
  // trajectories, 2-sigma ellipses of the x-y covariance (magnified to be visible).
  {
    const evaluation::SceneAndModel loaded = evaluation::LoadSceneAndModel(scene_path);
    const cad::Model& model = *loaded.model;
    const int trial = r.fixes.empty() ? 0 : r.fixes.front().trial;
    TopViewTrack truth;
    truth.name = "truth (trial " + std::to_string(trial) + ")";
    bool truth_done = false;
    const std::array<int, 3> palette[] = {{200, 60, 20}, {30, 120, 220}, {40, 160, 40}};
    std::vector<TopViewTrack> tracks;
    for (size_t mi = 0; mi < methods.size(); ++mi) {
      TopViewTrack est;
      est.name = methods[mi] + " estimate";
      est.color = palette[mi % 3];
      for (const FixRecord& f : r.fixes) {
        if (f.trial != trial || localization::MethodName(f.method) != methods[mi]) continue;
        if (!truth_done) truth.xy.push_back(f.truth.translation().head<2>());
        if (!f.usable()) continue;
        est.xy.push_back(f.estimate.translation().head<2>());
        est.covariance_xy.push_back(f.covariance.topLeftCorner<2, 2>());
      }
      if (!truth.xy.empty()) truth_done = true;
      tracks.push_back(est);
    }
    tracks.push_back(truth);
    const Plot p =
        TopViewPlot(model, tracks, "Top view: CAD feature lines, true and estimated walk");
    files.push_back(dir + "/top_view.png");
    WritePlotPng(p, files.back());
  }
  return files;
}

}  // namespace verge::cli::bench
