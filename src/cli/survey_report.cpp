#include "survey_report.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "cli_util.hpp"
#include "plot.hpp"
#include "top_view.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::cli {
namespace {

using localization::SurveyPart;
using localization::SurveySummary;

Vec6 Sigmas(const SurveyPart& p) { return p.covariance.diagonal().cwiseMax(0.0).cwiseSqrt(); }

const simulation::PartDeviation* TruthOf(const std::vector<simulation::PartDeviation>& truth,
                                         int part) {
  for (const simulation::PartDeviation& d : truth)
    if (d.part == part) return &d;
  return nullptr;
}

std::vector<double> Mm(const Vec3& v) { return {v.x() * 1e3, v.y() * 1e3, v.z() * 1e3}; }
std::vector<double> Deg(const Vec3& v) {
  return {RadToDeg(v.x()), RadToDeg(v.y()), RadToDeg(v.z())};
}

void WriteCsv(const std::string& path, const SurveySummary& survey,
              const std::vector<simulation::PartDeviation>& truth) {
  std::ofstream f(path);
  VERGE_THROW_IF(!f, "cannot write " << path);
  f << "part,fixes,junctions,not_found,displaced_fixes,shift_x_mm,shift_y_mm,shift_z_mm,"
       "sigma_x_mm,sigma_y_mm,sigma_z_mm,rot_x_deg,rot_y_deg,rot_z_deg,sigma_rx_deg,"
       "sigma_ry_deg,sigma_rz_deg,shift_norm_mm,chi2,dof,flagged,unseen";
  if (!truth.empty())
    f << ",truth_shift_x_mm,truth_shift_y_mm,truth_shift_z_mm,truth_rot_x_deg,truth_rot_y_deg,"
         "truth_rot_z_deg,truth_missing";
  f << "\n";
  for (const SurveyPart& p : survey.parts) {
    const Vec6 s = Sigmas(p);
    f << Format("%d,%d,%d,%d,%d", p.part, p.fixes, p.junctions, p.not_found, p.displaced_fixes);
    for (int i = 0; i < 3; ++i) f << Format(",%.4f", p.shift_m[i] * 1e3);
    for (int i = 0; i < 3; ++i) f << Format(",%.4f", s[i] * 1e3);
    for (int i = 0; i < 3; ++i) f << Format(",%.5f", RadToDeg(p.rotation_rad[i]));
    for (int i = 0; i < 3; ++i) f << Format(",%.5f", RadToDeg(s[3 + i]));
    f << Format(",%.4f,%.4f,%d,%d,%d", p.shift_m.norm() * 1e3, p.chi2, p.dof, p.flagged ? 1 : 0,
                p.unseen ? 1 : 0);
    if (!truth.empty()) {
      const simulation::PartDeviation* d = TruthOf(truth, p.part);
      const simulation::PartDeviation none;
      const simulation::PartDeviation& t = d ? *d : none;
      for (int i = 0; i < 3; ++i) f << Format(",%.4f", t.shift_m[i] * 1e3);
      for (int i = 0; i < 3; ++i) f << Format(",%.5f", RadToDeg(t.rotation_rad[i]));
      f << Format(",%d", t.missing ? 1 : 0);
    }
    f << "\n";
  }
  VERGE_THROW_IF(!f, "error writing " << path);
}

// The part each feature line lies on: the one part all its junctions share, or -1.
std::vector<int> LineParts(const cad::Model& model) {
  std::vector<int> out(model.lines().size(), -1);
  for (size_t i = 0; i < model.lines().size(); ++i) {
    const cad::FeatureLine& l = model.lines()[i];
    std::set<int> common;
    bool first = true;
    for (int jid : l.junction_ids) {
      if (jid < 0 || jid >= static_cast<int>(model.junctions().size())) continue;
      const std::vector<int>& parts = model.junctions()[static_cast<size_t>(jid)].parts;
      std::set<int> these(parts.begin(), parts.end());
      if (first) {
        common = these;
        first = false;
      } else {
        std::set<int> both;
        for (int p : common)
          if (these.count(p)) both.insert(p);
        common = both;
      }
    }
    if (common.size() == 1) out[i] = *common.begin();
  }
  return out;
}

// The shift classes of the views, in tolerance sigmas (per axis) of the shift's magnitude.
struct ShiftClass {
  std::string name;
  std::array<int, 3> color;  // BGR
};

// One view of the CAD lines: axes (a, b) of the model frame.
Plot PartView(const cad::Model& model, const SurveySummary& survey,
              const localization::ModelTolerance& tolerance, int a, int b,
              const std::string& title) {
  const char* axis_name[3] = {"x", "y", "z"};
  Plot p;
  p.width = 1000;
  p.height = 800;
  p.xlabel = Format("%s (m, CAD frame)", axis_name[a]);
  p.ylabel = Format("%s (m)", axis_name[b]);
  const double t_mm = tolerance.part_shift_sigma_m * 1e3;
  const std::vector<ShiftClass> classes = {
      {"not measured", {200, 200, 200}},
      {Format("shift < %.3g mm (2 sigma)", 2 * t_mm), {60, 170, 40}},
      {Format("%.3g-%.3g mm", 2 * t_mm, 4 * t_mm), {0, 150, 240}},
      {Format(">= %.3g mm (4 sigma)", 4 * t_mm), {30, 30, 220}},
      {"unseen (looked for, never found)", {200, 40, 200}}};
  std::map<int, const SurveyPart*> by_id;
  for (const SurveyPart& sp : survey.parts) by_id[sp.part] = &sp;
  const auto class_of = [&](int part) -> int {
    const auto it = by_id.find(part);
    if (it == by_id.end()) return 0;
    if (it->second->unseen) return 4;
    const double n = it->second->shift_m.norm() * 1e3;
    return n < 2 * t_mm ? 1 : (n < 4 * t_mm ? 2 : 3);
  };
  const std::vector<int> line_parts = LineParts(model);
  std::vector<bool> named(classes.size(), false);
  // Unmeasured first, so that measured parts draw on top.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 0; i < model.lines().size(); ++i) {
      const cad::FeatureLine& l = model.lines()[i];
      const Eigen::Vector2d pa(l.a[a], l.a[b]), pb(l.b[a], l.b[b]);
      if ((pb - pa).norm() < 1e-3) continue;  // seen end-on
      const int c = line_parts[i] >= 0 ? class_of(line_parts[i]) : 0;
      if ((c == 0) != (pass == 0)) continue;
      PlotSeries s;
      s.style = PlotSeries::Style::kLine;
      s.color = classes[static_cast<size_t>(c)].color;
      const auto it = by_id.find(line_parts[i]);
      s.thickness = c == 0 ? 1 : (it != by_id.end() && it->second->flagged ? 4 : 2);
      if (!named[static_cast<size_t>(c)]) {
        s.name = classes[static_cast<size_t>(c)].name;
        named[static_cast<size_t>(c)] = true;
      }
      s.x = {pa.x(), pb.x()};
      s.y = {pa.y(), pb.y()};
      p.series.push_back(s);
    }
  }
  // The shifts as arrows from the part centroids, magnified by a power of ten so that the
  // largest is about 8 % of the model's span.
  const Vec3 lo = model.bbox_min(), hi = model.bbox_max();
  const double span = std::max(hi[a] - lo[a], hi[b] - lo[b]);
  double largest = 0.0;
  for (const SurveyPart& sp : survey.parts)
    if (!sp.unseen) largest = std::max(largest, std::hypot(sp.shift_m[a], sp.shift_m[b]));
  double magnify = 1.0;
  if (largest > 0) magnify = std::pow(10.0, std::floor(std::log10(0.08 * span / largest)));
  bool arrow_named = false;
  for (const SurveyPart& sp : survey.parts) {
    if (sp.unseen || sp.part < 0 || sp.part >= static_cast<int>(model.parts().size())) continue;
    const Vec3 c = model.parts()[static_cast<size_t>(sp.part)].centroid;
    PlotSeries s;
    s.style = PlotSeries::Style::kLine;
    s.color = {20, 20, 20};
    s.thickness = 2;
    if (!arrow_named) {
      s.name = Format("shift x%g, from the part centroid; thick lines: flagged", magnify);
      arrow_named = true;
    }
    s.x = {c[a], c[a] + magnify * sp.shift_m[a]};
    s.y = {c[b], c[b] + magnify * sp.shift_m[b]};
    p.series.push_back(s);
  }
  p.title = title;
  // Room above the drawing for the legend.
  SetEqualAxes(0.5 * (lo[a] + hi[a]), 0.5 * (lo[b] + hi[b]), 1.15 * (hi[a] - lo[a]),
               1.3 * (hi[b] - lo[b]), &p);
  return p;
}

}  // namespace

Json SurveyToJson(const SurveySummary& survey,
                  const std::vector<simulation::PartDeviation>& truth) {
  Json parts = Json::array();
  for (const SurveyPart& p : survey.parts) {
    const Vec6 s = Sigmas(p);
    Json j = {{"part", p.part},
              {"fixes", p.fixes},
              {"junctions", p.junctions},
              {"not_found", p.not_found},
              {"displaced_fixes", p.displaced_fixes},
              {"shift_mm", Mm(p.shift_m)},
              {"shift_sigma_mm", Mm(s.head<3>())},
              {"rotation_deg", Deg(p.rotation_rad)},
              {"rotation_sigma_deg", Deg(s.tail<3>())},
              {"chi2", p.chi2},
              {"dof", p.dof},
              {"flagged", p.flagged},
              {"unseen", p.unseen}};
    if (const simulation::PartDeviation* d = TruthOf(truth, p.part))
      j["truth"] = {{"shift_mm", Mm(d->shift_m)},
                    {"rotation_deg", Deg(d->rotation_rad)},
                    {"missing", d->missing}};
    parts.push_back(j);
  }
  return {{"fixes", survey.fixes},
          {"flagged", survey.flagged()},
          {"unseen", survey.unseen()},
          {"parts", parts}};
}

void WriteSurveyReport(const std::string& dir, const cad::Model& model, const SurveySummary& survey,
                       const localization::ModelTolerance& tolerance,
                       const std::vector<simulation::PartDeviation>& truth) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  VERGE_THROW_IF(ec, dir << ": cannot create the survey folder: " << ec.message());
  const std::filesystem::path d(dir);
  WriteCsv((d / "survey.csv").string(), survey, truth);
  {
    const std::string path = (d / "survey.json").string();
    std::ofstream f(path);
    VERGE_THROW_IF(!f, "cannot write " << path);
    f << SurveyToJson(survey, truth).dump(2) << "\n";
    VERGE_THROW_IF(!f, "error writing " << path);
  }
  const std::string counts = Format("%zu parts measured or unseen over %d fixes, %d flagged",
                                    survey.parts.size(), survey.fixes, survey.flagged());
  WritePlotPng(PartView(model, survey, tolerance, 0, 1, "verge survey, top view: " + counts),
               (d / "survey_top.png").string());
  WritePlotPng(PartView(model, survey, tolerance, 1, 2, "verge survey, side view: " + counts),
               (d / "survey_side.png").string());
}

}  // namespace verge::cli
