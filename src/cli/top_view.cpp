#include "top_view.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "cli_util.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/units.hpp"

namespace verge::cli {

Plot TopViewPlot(const cad::Model& model, const std::vector<TopViewTrack>& tracks,
                 const std::string& title) {
  Plot p;
  p.width = 1000;
  p.height = 800;
  p.xlabel = "x (m, CAD frame)";
  p.ylabel = "y (m)";
  for (const cad::FeatureLine& l : model.lines()) {
    if ((l.b - l.a).head<2>().norm() < 1e-3) continue;  // vertical lines project to points
    PlotSeries s;
    s.style = PlotSeries::Style::kLine;
    s.color = {190, 190, 190};
    s.thickness = 1;
    s.x = {l.a.x(), l.b.x()};
    s.y = {l.a.y(), l.b.y()};
    p.series.push_back(s);
  }
  // Magnification: the largest 2-sigma semi-axis about 3 % of the model's span.
  const Eigen::Vector3d lo = model.bbox_min(), hi = model.bbox_max();
  const double span = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  double max_axis = 0;
  for (const TopViewTrack& t : tracks)
    for (const Eigen::Matrix2d& c : t.covariance_xy) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(c);
      max_axis = std::max(max_axis, 2 * std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff())));
    }
  double magnify = 1;
  if (max_axis > 0 && std::isfinite(max_axis)) {
    magnify = std::max(1.0, std::pow(10.0, std::floor(std::log10(0.03 * span / max_axis))));
  }
  for (const TopViewTrack& t : tracks) {
    for (size_t i = 0; i < t.covariance_xy.size() && i < t.xy.size(); ++i) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(t.covariance_xy[i]);
      PlotSeries e;
      e.style = PlotSeries::Style::kLine;
      e.color = t.color;
      e.thickness = 1;
      for (int k = 0; k <= 48; ++k) {
        const double a = 2 * kPi * k / 48;
        const Eigen::Vector2d u(std::cos(a), std::sin(a));
        const Eigen::Vector2d d =
            eig.eigenvectors() *
            (2 * magnify * eig.eigenvalues().cwiseMax(0).cwiseSqrt().cwiseProduct(u));
        e.x.push_back(t.xy[i].x() + d.x());
        e.y.push_back(t.xy[i].y() + d.y());
      }
      p.series.push_back(e);
    }
    if (t.xy.empty()) continue;
    PlotSeries s;
    s.name = t.name;
    s.color = t.color;
    for (const Eigen::Vector2d& q : t.xy) {
      s.x.push_back(q.x());
      s.y.push_back(q.y());
    }
    p.series.push_back(s);
  }
  p.title = Format("%s, 2-sigma x-y ellipses x%g", title.c_str(), magnify);
  SetEqualAxes(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 1.05 * (hi.x() - lo.x()),
               1.05 * (hi.y() - lo.y()), &p);
  return p;
}

void SetEqualAxes(double center_x, double center_y, double width_x, double width_y, Plot* plot) {
  // Equal scales on both axes: widen the shorter range to the plot's aspect ratio.
  double wx = std::max(width_x, 1e-3), wy = std::max(width_y, 1e-3);
  const double aspect = static_cast<double>(plot->width) / plot->height;
  if (wx / wy > aspect)
    wy = wx / aspect;
  else
    wx = wy * aspect;
  plot->x_min = center_x - 0.5 * wx;
  plot->x_max = center_x + 0.5 * wx;
  plot->y_min = center_y - 0.5 * wy;
  plot->y_max = center_y + 0.5 * wy;
}

}  // namespace verge::cli
