// Normalised Hough transform over SUSAN edge pixels (paper section III, Fig. 5; Duda &
// Hart 1972 for the (rho, theta) parametrisation).
//
// A line is n . p = rho with n = (cos theta, sin theta), theta in [0, pi), p in image pixels
// (origin at the centre of the top-left pixel, x right, y down). Inside the transform rho
// is measured from the centre of the region of interest, so that |rho| <= half its diagonal.
//
// * Each edge pixel votes only for theta within `vote_half_width_rad` of its own normal
//   (not a full sinusoid): faster, and an edge cannot vote for lines across it.
// * The accumulator is normalised by the paper's mask: the votes a line (rho, theta) can
//   gather are bounded by its chord through the region, so the score is votes / max(chord,
//   min_chord_px). A short line near a corner of the window then competes fairly with a
//   long diagonal one.
// * As many peaks as the CAD model predicts lines are taken (num_lines), with non-maximum
//   suppression in (rho, theta); each is refined by total least squares (orthogonal
//   regression) on its inlier edge pixels.
#pragma once

#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/susan.hpp"

namespace verge::measurement {

struct HoughOptions {
  double theta_step_rad = DegToRad(0.5);  // rad (0.5 deg): accumulator resolution in theta
  double rho_step_px = 1.0;               // accumulator resolution in rho
  // An edge votes for theta within this of its normal: rad (4 deg).
  double vote_half_width_rad = DegToRad(4.0);
  // Normalisation by the chord length through the region (the paper's mask).
  bool normalise = true;
  // Floor of the chord length (px) so that the tiny chords at the corners do not explode;
  // a line needs at least this much length to score 1.
  double min_chord_px = 20.0;
  // Non-maximum suppression: a peak suppresses others within these distances.
  double nms_rho_px = 4.0;
  double nms_theta_rad = DegToRad(4.0);  // rad (4 deg)
  int min_votes = 10;                    // a peak with fewer votes is not a line
  double min_score = 0.15;  // normalised score (votes per px of chord) below which no line
  // Refinement: edge pixels within this distance (px) of the peak line, whose normal is
  // within `inlier_angle_rad` of it, are inliers; the TLS fit is iterated this many times.
  double inlier_distance_px = 1.5;
  double inlier_angle_rad = DegToRad(10.0);  // rad (10 deg)
  int refine_iterations = 3;
  // Inliers are kept only on the longest run along the line with gaps < max_gap_px, so that
  // collinear but separate edges do not merge into one segment.
  double max_gap_px = 6.0;
  void Validate() const;
};

struct HoughLine {
  double rho = 0.0;    // px, from the image origin: n . p = rho
  double theta = 0.0;  // rad in [0, pi), normal angle
  Vec2 normal() const { return {std::cos(theta), std::sin(theta)}; }
  Vec2 point = Vec2::Zero();       // centroid of the inliers (on the line)
  Vec2 direction = Vec2::UnitX();  // unit tangent, normal rotated by +90 deg
  Vec2 end_a = Vec2::Zero();       // extent of the inliers along the line
  Vec2 end_b = Vec2::Zero();
  int votes = 0;          // accumulator votes at the peak
  int support = 0;        // inlier edge pixels of the fit
  double score = 0.0;     // normalised accumulator value at the peak (votes / chord)
  double chord_px = 0.0;  // chord of the line through the region
  double rms_px = 0.0;    // RMS orthogonal residual of the inliers
  // 1-sigma of rho (px, at the inlier centroid) and of theta (rad) from the residuals.
  double sigma_rho_px = 0.0;
  double sigma_theta_rad = 0.0;
  double length() const { return (end_b - end_a).norm(); }
  // Signed distance (px) of p from the line.
  double Distance(const Vec2& p) const { return normal().dot(p) - rho; }
};

struct HoughSummary {
  int edges = 0;        // edge pixels voting
  int peaks_found = 0;  // lines returned
  int peaks_wanted = 0;
  std::string BriefReport() const;
};

// Lines among `edges` in `roi` (the region they came from; it fixes the chord lengths).
// Returns at most num_lines lines, best normalised score first. Throws verge::Error when
// num_lines < 0, the ROI is empty or the options are invalid.
std::vector<HoughLine> DetectLines(const std::vector<EdgePixel>& edges, const PixelRect& roi,
                                   int num_lines, const HoughOptions& options = {},
                                   HoughSummary* summary = nullptr);

// Length (px) of the chord of the line n . (p - c) = rho through the rectangle `roi`
// (c its centre, pixel edges at +-0.5): 0 when it misses. Exposed for tests and figures.
double ChordLength(const PixelRect& roi, double rho_from_center, double theta);

// Total-least-squares line through points: fills rho, theta, point, direction, ends,
// support, rms_px and sigmas. Needs >= 2 distinct points (returns false otherwise).
bool FitLineTls(const std::vector<Vec2>& points, HoughLine* line);

}  // namespace verge::measurement
