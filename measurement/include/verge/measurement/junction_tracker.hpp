// Junction tracker (paper section III, Fig. 4): in a window around the junction the CAD
// model predicts, find the lines (SUSAN + normalised Hough, as many as the model predicts
// in the window), match them to the predicted line directions, and intersect the two best
// matching, most non-parallel ones (least squares over all matching lines when more match).
//
// Pure image API: plain types in, plain types out. Pixels as in susan.hpp (origin at the
// centre of the top-left pixel, x right, y down). Expected failures are statuses, never
// exceptions; only invalid options or an invalid image throw verge::Error.
// Thread safety: DetectJunction is re-entrant (no shared state).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/image.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/hough.hpp"
#include "verge/measurement/susan.hpp"

namespace verge::cad {
struct VisibleJunction;
}

namespace verge::measurement {

enum class JunctionStatus {
  kFound,
  kNoEdges,          // (almost) no SUSAN edges in the window
  kTooFewLines,      // fewer than two lines in the window, or fewer than two predicted
  kLinesDoNotMatch,  // lines found, but no two of them match two predicted directions
  kOutsideWindow,    // the matched lines meet outside the window
  kOutsideImage,     // the predicted junction (or its whole window) is outside the image
};
const char* JunctionStatusName(JunctionStatus status);

struct JunctionTrackerOptions {
  int window_half_size_px = 48;  // the window is (2 h + 1)^2 around the predicted pixel
  SusanOptions susan;
  // SUSAN's brightness threshold t from the window's noise (EstimateNoiseSigma): t =
  // clamp(noise_threshold_multiple * sigma_n, min_brightness_threshold,
  // susan.brightness_threshold), so that faint edges between faces lit alike are found in a
  // clean image and noise is not taken for edges in a noisy one (Smith & Brady: t sets the
  // smallest contrast found). 0 keeps susan.brightness_threshold everywhere.
  double noise_threshold_multiple = 5.0;
  double min_brightness_threshold = 6.0;
  HoughOptions hough;
  // A detected line matches a predicted direction when their undirected angle is below
  // this (covers a small camera rotation and the pose error of the prediction).
  double match_tolerance_rad = DegToRad(10.0);  // rad (10 deg)
  // The two intersected lines must make at least this angle.
  double min_intersection_angle_rad = DegToRad(20.0);  // rad (20 deg)
  // The junction must lie on (or within this gap of) the inlier extent of each line used.
  double max_end_gap_px = 6.0;
  // Directed branches: each line of the pair must run at least min_branch_support_px from
  // the junction along a side where the model has a branch, and at most
  // max(max_end_gap_px, opposite_extent_fraction * window_half_size_px) along a side where
  // it has none (so that a corner is not taken for its mirror image).
  double min_branch_support_px = 8.0;
  double opposite_extent_fraction = 0.25;
  // Lines beyond the pair join the least-squares intersection when they match a predicted
  // direction and pass within this distance of the pair's intersection.
  double extra_line_distance_px = 1.5;
  // Extra Hough peaks looked for beyond the predicted count (clutter, texture).
  int extra_lines = 2;
  int min_edges = 10;
  // Floor of the per-line orthogonal sigma (px): the fits' residuals underestimate the
  // error of clean synthetic edges (quantisation, model error).
  double min_line_sigma_px = 0.05;
  void Validate() const;
};

struct JunctionDetection {
  JunctionStatus status = JunctionStatus::kNoEdges;
  Vec2 pixel = Vec2::Zero();  // detected junction (sub-pixel); valid when kFound
  // 2x2 covariance of `pixel` (px^2), propagated from the line fits' rho/theta sigmas.
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  // In [0, 1]: min over the intersected lines of their normalised score (clipped to 1),
  // times the sine of their angle.
  double confidence = 0.0;
  std::vector<HoughLine> lines;          // every line found in the window
  std::vector<HoughLine> matched_lines;  // the lines intersected (the pair first)
  std::vector<int> matched_prediction;   // per matched line: index of the predicted line
  PixelRect window;                      // the window searched (clipped to the image)
  int edges = 0;                         // SUSAN edge pixels in the window
  double noise_sigma = 0.0;              // grey levels, estimated in the window
  double brightness_threshold = 0.0;     // SUSAN t used in the window
  std::string reason;                    // why not found, or a one-line description
  bool found() const { return status == JunctionStatus::kFound; }
  std::string BriefReport() const;
};

// What the model predicts of one junction in one image.
struct JunctionPrediction {
  Vec2 pixel = Vec2::Zero();
  // Directed branches (see DetectJunction below) and, optionally, the visible length (px)
  // of each: a branch predicted at least 2 min_branch_support_px long must be seen (the
  // detected line must run along it), which tells a junction from a neighbour on the same
  // line whose other branches look alike. Empty lengths: no such test.
  std::vector<Vec2> branch_directions_px;
  std::vector<double> branch_lengths_px;
  int lines_in_window = 0;
};
JunctionDetection DetectJunction(const Image& image, const JunctionPrediction& prediction,
                                 const JunctionTrackerOptions& options = {});

// Detects the junction predicted at `predicted_px` whose branches leave it along
// `branch_directions_px` (image vectors, directed: a line that ends at the junction gives one
// branch, a line through it two opposite ones; they count as one line, and the detected line
// must leave the junction on the branches' sides). `lines_in_window` is the number of distinct
// lines the model predicts in the window (the paper's Hough threshold); 0 means "the number of
// predicted directions". Throws verge::Error on a colour or empty image or invalid options.
JunctionDetection DetectJunction(const Image& image, const Vec2& predicted_px,
                                 const std::vector<Vec2>& branch_directions_px, int lines_in_window,
                                 const JunctionTrackerOptions& options = {});

// Convenience overload for a junction predicted by cad::Model::View: uses its pixel,
// directed branch directions and lines_in_window.
JunctionDetection DetectJunction(const Image& image, const cad::VisibleJunction& junction,
                                 const JunctionTrackerOptions& options = {});

}  // namespace verge::measurement
