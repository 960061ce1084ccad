// Top view of a CAD model with robot trajectories: the model's non-vertical feature lines
// projected on the floor plane (x-y of the CAD frame), one polyline per track, and the
// 2-sigma ellipses of each point's x-y covariance, magnified by a power of ten so that the
// largest is about 3 % of the model (the factor is in the title). Equal axis scales.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "plot.hpp"

namespace verge::cad {
class Model;
}

namespace verge::cli {

struct TopViewTrack {
  std::string name;
  std::array<int, 3> color{0, 0, 0};  // BGR
  std::vector<Eigen::Vector2d> xy;    // metres, CAD frame
  // Empty, or one x-y covariance (m^2) per point: drawn as its 2-sigma ellipse.
  std::vector<Eigen::Matrix2d> covariance_xy;
};

// The plot (write it with WritePlotPng). `title` is followed by the magnification.
Plot TopViewPlot(const cad::Model& model, const std::vector<TopViewTrack>& tracks,
                 const std::string& title);

// Axis ranges of equal scale (metres per pixel the same on both axes) around the centre,
// at least the widths given (the shorter one widened to the plot's aspect ratio).
void SetEqualAxes(double center_x, double center_y, double width_x, double width_y, Plot* plot);

}  // namespace verge::cli
