// Junction tracker (paper section III). See junction_tracker.hpp for the contract.
#include "verge/measurement/junction_tracker.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::measurement {
namespace {

constexpr double kDeg = kPi / 180.0;

// Undirected angle (rad, [0, pi/2]) between two directions.
double UndirectedAngle(const Vec2& a, const Vec2& b) {
  const double c = std::abs(a.normalized().dot(b.normalized()));
  return std::acos(std::min(1.0, c));
}

// How far (px) p lies beyond the inlier extent of the line (0 when within it).
double GapBeyondExtent(const HoughLine& line, const Vec2& p) {
  const double t = line.direction.dot(p - line.point);
  const double ta = line.direction.dot(line.end_a - line.point);
  const double tb = line.direction.dot(line.end_b - line.point);
  return std::max({0.0, std::min(ta, tb) - t, t - std::max(ta, tb)});
}

// How far (px) the line's inlier extent reaches beyond p along +u and along -u.
std::array<double, 2> ExtentFrom(const HoughLine& line, const Vec2& u, const Vec2& p) {
  const double ta = u.dot(line.end_a - p);
  const double tb = u.dot(line.end_b - p);
  return {std::max(0.0, std::max(ta, tb)), std::max(0.0, -std::min(ta, tb))};
}

// The line leaves p on the predicted sides: it reaches min_branch_support_px along at least
// one side with a branch, and at most the opposite-side tolerance along a side without.
// Long predicted branches (`required`) must each be seen that far.
bool BranchSidesAgree(const HoughLine& line, const Vec2& u, const std::array<bool, 2>& sides,
                      const std::array<bool, 2>& required, const Vec2& p,
                      const JunctionTrackerOptions& options) {
  const std::array<double, 2> ext = ExtentFrom(line, u, p);
  const double tol = std::max(options.max_end_gap_px,
                              options.opposite_extent_fraction * options.window_half_size_px);
  bool supported = false;
  for (int k = 0; k < 2; ++k) {
    if (sides[k]) {
      const bool seen = ext[k] >= options.min_branch_support_px;
      if (required[k] && !seen) return false;
      supported = supported || seen;
    } else if (ext[k] > tol) {
      return false;
    }
  }
  return supported;
}

// Intersection of two lines n . p = rho; false when (nearly) parallel.
bool Intersect(const HoughLine& a, const HoughLine& b, Vec2* p) {
  Eigen::Matrix2d A;
  A.row(0) = a.normal().transpose();
  A.row(1) = b.normal().transpose();
  const double det = A.determinant();
  if (std::abs(det) < 1e-9) return false;
  *p = A.inverse() * Vec2(a.rho, b.rho);
  return true;
}

// Weighted least-squares intersection: each line weighted by its orthogonal variance at
// the current estimate (rho sigma at the inlier centroid plus the theta sigma times the
// distance along the line). Returns the covariance of the point.
Eigen::Matrix2d LeastSquaresIntersection(const std::vector<HoughLine>& lines, double sigma_floor,
                                         Vec2* p) {
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int it = 0; it < 3; ++it) {
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
    Vec2 b = Vec2::Zero();
    for (const HoughLine& l : lines) {
      const double t = l.direction.dot(*p - l.point);
      const double sr = std::max(l.sigma_rho_px, sigma_floor);
      const double var = sr * sr + t * t * l.sigma_theta_rad * l.sigma_theta_rad;
      const Vec2 n = l.normal();
      A += n * n.transpose() / var;
      b += n * l.rho / var;
    }
    cov = A.inverse();
    *p = cov * b;
  }
  return cov;
}

}  // namespace

const char* JunctionStatusName(JunctionStatus status) {
  switch (status) {
    case JunctionStatus::kFound:
      return "found";
    case JunctionStatus::kNoEdges:
      return "no_edges";
    case JunctionStatus::kTooFewLines:
      return "too_few_lines";
    case JunctionStatus::kLinesDoNotMatch:
      return "lines_do_not_match";
    case JunctionStatus::kOutsideWindow:
      return "outside_window";
    case JunctionStatus::kOutsideImage:
      return "outside_image";
  }
  return "unknown";
}

void JunctionTrackerOptions::Validate() const {
  VERGE_THROW_IF(window_half_size_px < 4 || window_half_size_px > 1000,
                 "JunctionTrackerOptions.window_half_size_px must be in [4, 1000], got "
                     << window_half_size_px);
  susan.Validate();
  hough.Validate();
  VERGE_THROW_IF(!(match_tolerance_rad > 0 && match_tolerance_rad < DegToRad(45.0)),
                 "JunctionTrackerOptions.match_tolerance_rad must be in (0, pi/4), got "
                     << match_tolerance_rad);
  VERGE_THROW_IF(!(min_intersection_angle_rad > 0 && min_intersection_angle_rad <= DegToRad(90.0)),
                 "JunctionTrackerOptions.min_intersection_angle_rad must be in (0, pi/2], got "
                     << min_intersection_angle_rad);
  VERGE_THROW_IF(!(max_end_gap_px >= 0), "JunctionTrackerOptions.max_end_gap_px must be >= 0");
  VERGE_THROW_IF(!(extra_line_distance_px >= 0),
                 "JunctionTrackerOptions.extra_line_distance_px must be >= 0");
  VERGE_THROW_IF(extra_lines < 0 || extra_lines > 50,
                 "JunctionTrackerOptions.extra_lines must be in [0, 50], got " << extra_lines);
  VERGE_THROW_IF(!(noise_threshold_multiple >= 0 && noise_threshold_multiple <= 100),
                 "JunctionTrackerOptions.noise_threshold_multiple must be in [0, 100], got "
                     << noise_threshold_multiple);
  VERGE_THROW_IF(!(min_brightness_threshold >= 1 && min_brightness_threshold <= 128),
                 "JunctionTrackerOptions.min_brightness_threshold must be in [1, 128], got "
                     << min_brightness_threshold);
  VERGE_THROW_IF(!(min_branch_support_px >= 0),
                 "JunctionTrackerOptions.min_branch_support_px must be >= 0");
  VERGE_THROW_IF(!(opposite_extent_fraction >= 0),
                 "JunctionTrackerOptions.opposite_extent_fraction must be >= 0");
  VERGE_THROW_IF(min_edges < 2, "JunctionTrackerOptions.min_edges must be >= 2");
  VERGE_THROW_IF(!(min_line_sigma_px > 0), "JunctionTrackerOptions.min_line_sigma_px must be > 0");
}

std::string JunctionDetection::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << JunctionStatusName(status);
  if (found()) {
    os << " at (" << pixel.x() << ", " << pixel.y() << ") px, sigma "
       << std::sqrt(std::max(0.0, covariance.trace())) << " px, confidence " << confidence << ", "
       << matched_lines.size() << " lines";
  } else if (!reason.empty()) {
    os << ": " << reason;
  }
  return os.str();
}

JunctionDetection DetectJunction(const Image& image, const Vec2& predicted_px,
                                 const std::vector<Vec2>& branch_directions_px, int lines_in_window,
                                 const JunctionTrackerOptions& options) {
  JunctionPrediction prediction;
  prediction.pixel = predicted_px;
  prediction.branch_directions_px = branch_directions_px;
  prediction.lines_in_window = lines_in_window;
  return DetectJunction(image, prediction, options);
}

namespace {

// The distinct predicted line directions (opposite branches of a line are one line), and
// on which side of the junction each has a branch: +1 along direction[j], -1 against it;
// long predicted branches (>= 2 min_branch_support_px) must be seen.
struct PredictedLines {
  std::vector<Vec2> direction;
  std::vector<std::array<bool, 2>> sides;     // {plus, minus}
  std::vector<std::array<bool, 2>> required;  // {plus, minus}
};

PredictedLines MergeBranches(const JunctionPrediction& prediction,
                             const JunctionTrackerOptions& options) {
  PredictedLines out;
  std::vector<Vec2>& predicted = out.direction;
  std::vector<std::array<bool, 2>>& sides = out.sides;
  std::vector<std::array<bool, 2>>& required = out.required;
  const std::vector<Vec2>& branch_directions_px = prediction.branch_directions_px;
  for (size_t b = 0; b < branch_directions_px.size(); ++b) {
    const Vec2& d = branch_directions_px[b];
    if (!AllFinite(d) || d.norm() < 1e-9) continue;
    const bool must = b < prediction.branch_lengths_px.size() &&
                      prediction.branch_lengths_px[b] >= 2.0 * options.min_branch_support_px;
    const Vec2 u = d.normalized();
    int found = -1;
    for (size_t j = 0; j < predicted.size(); ++j) {
      if (UndirectedAngle(predicted[j], u) < 2.0 * kDeg) found = static_cast<int>(j);
    }
    if (found < 0) {
      predicted.push_back(u);
      sides.push_back({true, false});
      required.push_back({must, false});
    } else {
      const int k = predicted[found].dot(u) > 0 ? 0 : 1;
      sides[found][k] = true;
      required[found][k] = required[found][k] || must;
    }
  }
  return out;
}

// The best pair of detected lines matching two predicted directions: near the prediction,
// small angle errors, strong lines, meeting inside the window at their ends and leaving
// the junction on the predicted sides. best_a < 0 when no pair qualifies (the flags say
// why).
struct PairMatch {
  int best_a = -1, best_b = -1, best_ja = -1, best_jb = -1;
  Vec2 best_x = Vec2::Zero();
  bool any_match = false, any_outside = false, any_wrong_side = false;
};

PairMatch BestPair(const JunctionDetection& det, const PredictedLines& p,
                   const std::vector<std::vector<double>>& err, const Vec2& predicted_px,
                   const JunctionTrackerOptions& options) {
  PairMatch m;
  const std::vector<Vec2>& predicted = p.direction;
  const double tol = options.match_tolerance_rad;
  const int nl = static_cast<int>(det.lines.size());
  const int np = static_cast<int>(predicted.size());
  const double half = options.window_half_size_px;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int a = 0; a < nl; ++a) {
    for (int b = a + 1; b < nl; ++b) {
      const double angle = UndirectedAngle(det.lines[a].direction, det.lines[b].direction);
      if (angle < options.min_intersection_angle_rad) continue;
      for (int ja = 0; ja < np; ++ja) {
        if (err[a][ja] < 0) continue;
        for (int jb = 0; jb < np; ++jb) {
          if (jb == ja || err[b][jb] < 0) continue;
          m.any_match = true;
          Vec2 x;
          if (!Intersect(det.lines[a], det.lines[b], &x)) continue;
          if (!det.window.Contains(x)) {
            m.any_outside = true;
            continue;
          }
          if (GapBeyondExtent(det.lines[a], x) > options.max_end_gap_px ||
              GapBeyondExtent(det.lines[b], x) > options.max_end_gap_px) {
            continue;
          }
          // The lines must leave x on the sides the model predicts: an L corner and its
          // mirror image (the top and bottom corners of a plate's end) have the same two
          // undirected lines.
          if (!BranchSidesAgree(det.lines[a], predicted[ja], p.sides[ja], p.required[ja], x,
                                options) ||
              !BranchSidesAgree(det.lines[b], predicted[jb], p.sides[jb], p.required[jb], x,
                                options)) {
            m.any_wrong_side = true;
            continue;
          }
          // Near the prediction, small angle errors, strong lines (heuristic, unitless).
          const double strength = std::min({1.0, det.lines[a].score, det.lines[b].score});
          const double cost = (x - predicted_px).norm() / half +
                              0.5 * (err[a][ja] + err[b][jb]) / tol - 0.5 * strength;
          if (cost < best_cost) {
            best_cost = cost;
            m.best_a = a;
            m.best_b = b;
            m.best_ja = ja;
            m.best_jb = jb;
            m.best_x = x;
          }
        }
      }
    }
  }
  return m;
}

// The matched pair plus further lines along the other predicted directions through the
// same point.
void CollectMatchedLines(const PairMatch& m, const std::vector<std::vector<double>>& err, int np,
                         const JunctionTrackerOptions& options, JunctionDetection* det) {
  const int nl = static_cast<int>(det->lines.size());
  det->matched_lines = {det->lines[m.best_a], det->lines[m.best_b]};
  det->matched_prediction = {m.best_ja, m.best_jb};
  for (int j = 0; j < np; ++j) {
    if (j == m.best_ja || j == m.best_jb) continue;
    int pick = -1;
    double pick_d = options.extra_line_distance_px;
    for (int i = 0; i < nl; ++i) {
      if (i == m.best_a || i == m.best_b || err[i][j] < 0) continue;
      const double d = std::abs(det->lines[i].Distance(m.best_x));
      if (d <= pick_d && GapBeyondExtent(det->lines[i], m.best_x) <= options.max_end_gap_px) {
        pick = i;
        pick_d = d;
      }
    }
    if (pick >= 0) {
      det->matched_lines.push_back(det->lines[pick]);
      det->matched_prediction.push_back(j);
    }
  }
}

}  // namespace

JunctionDetection DetectJunction(const Image& image, const JunctionPrediction& prediction,
                                 const JunctionTrackerOptions& options) {
  const Vec2& predicted_px = prediction.pixel;
  const int lines_in_window = prediction.lines_in_window;
  options.Validate();
  VERGE_THROW_IF(image.empty(), "DetectJunction: empty image");
  VERGE_THROW_IF(image.channels != 1,
                 "DetectJunction: needs a grey image, got " << image.channels << " channels");
  JunctionDetection det;
  const PixelRect full = PixelRect::Full(image);
  if (!AllFinite(predicted_px) || !full.Contains(predicted_px)) {
    det.status = JunctionStatus::kOutsideImage;
    det.reason = "predicted pixel is outside the image";
    return det;
  }
  det.window = PixelRect::Around(predicted_px, options.window_half_size_px).Intersect(full);

  const PredictedLines p = MergeBranches(prediction, options);
  const std::vector<Vec2>& predicted = p.direction;
  if (predicted.size() < 2) {
    det.status = JunctionStatus::kTooFewLines;
    det.reason = "fewer than two predicted line directions";
    return det;
  }

  SusanOptions susan_options = options.susan;
  det.noise_sigma = EstimateNoiseSigma(image, det.window);
  if (options.noise_threshold_multiple > 0) {
    susan_options.brightness_threshold =
        std::clamp(options.noise_threshold_multiple * det.noise_sigma,
                   std::min(options.min_brightness_threshold, options.susan.brightness_threshold),
                   options.susan.brightness_threshold);
  }
  det.brightness_threshold = susan_options.brightness_threshold;
  SusanDetector susan(susan_options);
  const std::vector<EdgePixel> edges = susan.Detect(image, det.window);
  det.edges = static_cast<int>(edges.size());
  if (det.edges < options.min_edges) {
    det.status = JunctionStatus::kNoEdges;
    det.reason = std::to_string(det.edges) + " edge pixels in the window";
    return det;
  }
  const int wanted =
      std::max(lines_in_window, static_cast<int>(predicted.size())) + options.extra_lines;
  det.lines = DetectLines(edges, det.window, wanted, options.hough);
  if (det.lines.size() < 2) {
    det.status = JunctionStatus::kTooFewLines;
    det.reason = std::to_string(det.lines.size()) + " line(s) found in the window";
    return det;
  }

  // Candidate matches: (line, predicted direction, angle error).
  const double tol = options.match_tolerance_rad;
  const int nl = static_cast<int>(det.lines.size());
  const int np = static_cast<int>(predicted.size());
  std::vector<std::vector<double>> err(nl, std::vector<double>(np, -1.0));
  for (int i = 0; i < nl; ++i) {
    for (int j = 0; j < np; ++j) {
      const double e = UndirectedAngle(det.lines[i].direction, predicted[j]);
      if (e <= tol) err[i][j] = e;
    }
  }
  const PairMatch m = BestPair(det, p, err, predicted_px, options);
  if (m.best_a < 0) {
    if (m.any_outside) {
      det.status = JunctionStatus::kOutsideWindow;
      det.reason = "the matching lines meet outside the window";
    } else {
      det.status = JunctionStatus::kLinesDoNotMatch;
      det.reason = m.any_wrong_side
                       ? "the matching lines meet, but leave the junction on other sides than "
                         "the model's branches (a different corner)"
                   : m.any_match ? "the lines matching the predicted directions do not meet at "
                                   "their ends"
                                 : "no two detected lines match two predicted directions";
    }
    return det;
  }
  CollectMatchedLines(m, err, np, options, &det);
  Vec2 x = m.best_x;
  det.covariance = LeastSquaresIntersection(det.matched_lines, options.min_line_sigma_px, &x);
  if (!det.window.Contains(x)) {
    det.status = JunctionStatus::kOutsideWindow;
    det.reason = "the least-squares junction is outside the window";
    return det;
  }
  det.pixel = x;
  det.status = JunctionStatus::kFound;
  const double angle =
      UndirectedAngle(det.matched_lines[0].direction, det.matched_lines[1].direction);
  det.confidence =
      std::min({1.0, det.matched_lines[0].score, det.matched_lines[1].score}) * std::sin(angle);
  std::ostringstream os;
  os << det.matched_lines.size() << " lines of " << det.lines.size() << " intersected";
  det.reason = os.str();
  return det;
}

JunctionDetection DetectJunction(const Image& image, const cad::VisibleJunction& junction,
                                 const JunctionTrackerOptions& options) {
  // Every branch, directed: the core merges the two branches of a line into one line and
  // keeps on which sides of the junction it has branches.
  JunctionPrediction prediction;
  prediction.pixel = junction.pixel;
  prediction.branch_directions_px = junction.branch_directions_px;
  prediction.branch_lengths_px = junction.branch_lengths_px;
  prediction.lines_in_window = junction.lines_in_window;
  return DetectJunction(image, prediction, options);
}

}  // namespace verge::measurement
