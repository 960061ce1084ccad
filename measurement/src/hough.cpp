// Normalised Hough transform over edge pixels. See hough.hpp for the contract.
#include "verge/measurement/hough.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::measurement {
namespace {

struct Peak {
  int rho_bin = 0;
  int theta_bin = 0;
  int votes = 0;
  double score = 0.0;
  double chord = 0.0;
};

}  // namespace

void HoughOptions::Validate() const {
  VERGE_THROW_IF(!(theta_step_rad > 0.0 && theta_step_rad <= DegToRad(10.0)),
                 "HoughOptions.theta_step_rad must be in (0, 10 deg], got " << theta_step_rad);
  VERGE_THROW_IF(!(rho_step_px > 0.0 && rho_step_px <= 10.0),
                 "HoughOptions.rho_step_px must be in (0, 10], got " << rho_step_px);
  VERGE_THROW_IF(
      !(vote_half_width_rad >= 0.0 && vote_half_width_rad <= DegToRad(90.0)),
      "HoughOptions.vote_half_width_rad must be in [0, pi/2], got " << vote_half_width_rad);
  VERGE_THROW_IF(!(min_chord_px >= 1.0),
                 "HoughOptions.min_chord_px must be >= 1, got " << min_chord_px);
  VERGE_THROW_IF(!(nms_rho_px >= 0.0 && nms_theta_rad >= 0.0),
                 "HoughOptions.nms_rho_px and nms_theta_rad must be >= 0");
  VERGE_THROW_IF(min_votes < 2, "HoughOptions.min_votes must be >= 2, got " << min_votes);
  VERGE_THROW_IF(!(min_score >= 0.0), "HoughOptions.min_score must be >= 0, got " << min_score);
  VERGE_THROW_IF(!(inlier_distance_px > 0.0),
                 "HoughOptions.inlier_distance_px must be > 0, got " << inlier_distance_px);
  VERGE_THROW_IF(!(inlier_angle_rad > 0.0 && inlier_angle_rad <= DegToRad(90.0)),
                 "HoughOptions.inlier_angle_rad must be in (0, pi/2], got " << inlier_angle_rad);
  VERGE_THROW_IF(refine_iterations < 1 || refine_iterations > 20,
                 "HoughOptions.refine_iterations must be in [1, 20], got " << refine_iterations);
  VERGE_THROW_IF(!(max_gap_px > 0.0), "HoughOptions.max_gap_px must be > 0, got " << max_gap_px);
}

std::string HoughSummary::BriefReport() const {
  std::ostringstream os;
  os << "Hough: " << edges << " edge pixels, " << peaks_found << " of " << peaks_wanted << " lines";
  return os.str();
}

namespace {
// Liang-Barsky clip of the line {c + rho n + t d}, n = (nx, ny), against the box
// [-hw, hw] x [-hh, hh].
double Chord(double hw, double hh, double rho, double nx, double ny) {
  const double px = rho * nx, py = rho * ny;  // foot point, relative to the centre
  const double dx = -ny, dy = nx;
  double t0 = -1e18, t1 = 1e18;
  auto clip = [&](double p, double d, double lo, double hi) {
    if (std::abs(d) < 1e-12) {
      if (p < lo || p > hi) t1 = -1e18;
      return;
    }
    double a = (lo - p) / d, b = (hi - p) / d;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  };
  clip(px, dx, -hw, hw);
  clip(py, dy, -hh, hh);
  return t1 > t0 ? t1 - t0 : 0.0;
}
}  // namespace

double ChordLength(const PixelRect& roi, double rho, double theta) {
  return Chord(0.5 * roi.width, 0.5 * roi.height, rho, std::cos(theta), std::sin(theta));
}

bool FitLineTls(const std::vector<Vec2>& points, HoughLine* line) {
  if (points.size() < 2) return false;
  Vec2 mean = Vec2::Zero();
  for (const Vec2& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const Vec2& p : points) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  if (!(es.eigenvalues()(1) > 1e-12)) return false;  // all points coincide
  Vec2 n = es.eigenvectors().col(0);                 // smallest eigenvalue: the normal
  double theta = std::atan2(n.y(), n.x());
  if (theta < 0) theta += kPi;
  if (theta >= kPi) theta -= kPi;
  n = Vec2(std::cos(theta), std::sin(theta));
  const Vec2 d(-n.y(), n.x());
  line->theta = theta;
  line->rho = n.dot(mean);
  line->point = mean;
  line->direction = d;
  double tmin = 1e18, tmax = -1e18, ss = 0, tt = 0;
  for (const Vec2& p : points) {
    const double t = d.dot(p - mean);
    const double r = n.dot(p - mean);
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
    ss += r * r;
    tt += t * t;
  }
  const double count = static_cast<double>(points.size());
  line->end_a = mean + tmin * d;
  line->end_b = mean + tmax * d;
  line->support = static_cast<int>(points.size());
  line->rms_px = std::sqrt(ss / count);
  // Residual sigma with the two fitted parameters removed (when possible).
  const double sigma = points.size() > 2 ? std::sqrt(ss / (count - 2.0)) : line->rms_px;
  line->sigma_rho_px = sigma / std::sqrt(count);
  line->sigma_theta_rad = tt > 0 ? sigma / std::sqrt(tt) : 0.0;
  return true;
}

namespace {

// The (theta, rho) accumulator's layout: theta in [0, pi) in n_theta bins, rho (px, from
// the region's centre c) in n_rho bins of rho_step around rho_half.
struct HoughGrid {
  Vec2 c;
  int n_theta = 0;
  double theta_step = 0;
  int rho_half = 0;
  int n_rho = 0;
  std::vector<double> cos_t, sin_t;

  HoughGrid(const PixelRect& roi, const HoughOptions& opt)
      : c(roi.x + 0.5 * (roi.width - 1), roi.y + 0.5 * (roi.height - 1)) {
    const double half_diag = 0.5 * std::hypot(roi.width, roi.height) + 2.0;
    n_theta = std::max(1, static_cast<int>(std::lround(kPi / opt.theta_step_rad)));
    theta_step = kPi / n_theta;
    rho_half = static_cast<int>(std::ceil(half_diag / opt.rho_step_px));
    n_rho = 2 * rho_half + 1;
    cos_t.resize(n_theta);
    sin_t.resize(n_theta);
    for (int k = 0; k < n_theta; ++k) {
      cos_t[k] = std::cos(k * theta_step);
      sin_t[k] = std::sin(k * theta_step);
    }
  }
  size_t Index(int k, int r) const { return static_cast<size_t>(k) * n_rho + r; }
};

// Votes of every edge pixel for the lines through it within vote_half_width_rad of its
// normal.
std::vector<int> Vote(const std::vector<EdgePixel>& edges, const HoughGrid& g,
                      const HoughOptions& opt) {
  std::vector<int> acc(static_cast<size_t>(g.n_theta) * g.n_rho, 0);
  const int vote_half = static_cast<int>(std::lround(opt.vote_half_width_rad / g.theta_step));
  const double inv_rho_step = 1.0 / opt.rho_step_px;
  for (const EdgePixel& e : edges) {
    const Vec2 q = e.position - g.c;
    double phi = std::atan2(e.normal.y(), e.normal.x());
    if (phi < 0) phi += kPi;  // undirected
    const int k0 = static_cast<int>(std::lround(phi / g.theta_step));
    for (int dk = -vote_half; dk <= vote_half; ++dk) {
      int k = k0 + dk;
      double sign = 1.0;
      if (k < 0) {
        k += g.n_theta;
        sign = -1.0;  // theta + pi is the same line with -rho
      } else if (k >= g.n_theta) {
        k -= g.n_theta;
        sign = -1.0;
      }
      const double rho = sign * (q.x() * g.cos_t[k] + q.y() * g.sin_t[k]);
      // rho / step + rho_half + 0.5 > 0 here, so truncation rounds (lround is a libm call).
      const int r = static_cast<int>(rho * inv_rho_step + g.rho_half + 0.5);
      if (r >= 0 && r < g.n_rho) ++acc[g.Index(k, r)];
    }
  }
  return acc;
}

// Local maxima of the normalised score (votes over the chord length inside the region),
// best first. Bins with fewer than min_votes are not scored: chord lengths only where
// needed, not the whole mask.
std::vector<Peak> FindPeaks(const std::vector<int>& acc, const HoughGrid& g, const PixelRect& roi,
                            const HoughOptions& opt) {
  const int n_theta = g.n_theta, n_rho = g.n_rho;
  std::vector<float> score(acc.size(), -1.0f);
  for (int k = 0; k < n_theta; ++k) {
    for (int r = 0; r < n_rho; ++r) {
      const size_t i = g.Index(k, r);
      if (acc[i] < opt.min_votes) continue;
      const double chord = Chord(0.5 * roi.width, 0.5 * roi.height,
                                 (r - g.rho_half) * opt.rho_step_px, g.cos_t[k], g.sin_t[k]);
      score[i] =
          static_cast<float>(opt.normalise ? acc[i] / std::max(chord, opt.min_chord_px) : acc[i]);
    }
  }
  auto score_at = [&](int k, int r) -> float {
    if (k < 0) {
      k += n_theta;
      r = n_rho - 1 - r;
    } else if (k >= n_theta) {
      k -= n_theta;
      r = n_rho - 1 - r;
    }
    if (r < 0 || r >= n_rho) return -1.0f;
    return score[g.Index(k, r)];
  };
  std::vector<Peak> peaks;
  for (int k = 0; k < n_theta; ++k) {
    for (int r = 0; r < n_rho; ++r) {
      const float s = score[g.Index(k, r)];
      if (s < 0) continue;
      bool is_max = true;
      for (int dk = -1; dk <= 1 && is_max; ++dk) {
        for (int dr = -1; dr <= 1; ++dr) {
          if (dk == 0 && dr == 0) continue;
          const float s2 = score_at(k + dk, r + dr);
          // Ties broken by bin order so that a plateau keeps one peak.
          if (s2 > s || (s2 == s && (dk < 0 || (dk == 0 && dr < 0)))) {
            is_max = false;
            break;
          }
        }
      }
      if (!is_max) continue;
      if (opt.normalise && s < opt.min_score) continue;
      const int v = acc[g.Index(k, r)];
      peaks.push_back(
          {r, k, v, s, ChordLength(roi, (r - g.rho_half) * opt.rho_step_px, k * g.theta_step)});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) {
    return a.score > b.score || (a.score == b.score && a.votes > b.votes);
  });
  return peaks;
}

// True when (rho_c, theta) lies within the non-maximum suppression window of an accepted
// peak (or of its equivalent (-rho, theta -+ pi)).
bool Suppressed(const std::vector<std::pair<double, double>>& accepted, double rho_c, double theta,
                const HoughOptions& opt) {
  for (const auto& [ar, at] : accepted) {
    double dt = std::abs(theta - at);
    double dr = std::abs(rho_c - ar);
    if (dt > kPi / 2) {
      dt = kPi - dt;
      dr = std::abs(rho_c + ar);
    }
    if (dt <= opt.nms_theta_rad && dr <= opt.nms_rho_px) return true;
  }
  return false;
}

// Refines a peak's line on its inliers (image frame): the longest run of edge pixels near
// the line, with normals along its normal and gaps below max_gap_px, fitted by total least
// squares, refine_iterations times. False when no fit succeeds. `along` and `pts` are
// scratch buffers.
bool RefineLine(const std::vector<EdgePixel>& edges, const HoughOptions& opt, HoughLine* line,
                std::vector<std::pair<double, int>>* along, std::vector<Vec2>* pts) {
  const double cos_inlier = std::cos(opt.inlier_angle_rad);
  bool ok = false;
  for (int it = 0; it < opt.refine_iterations; ++it) {
    const Vec2 n = line->normal();
    const Vec2 d(-n.y(), n.x());
    along->clear();
    for (int i = 0; i < static_cast<int>(edges.size()); ++i) {
      const EdgePixel& e = edges[i];
      if (std::abs(n.dot(e.position) - line->rho) > opt.inlier_distance_px) continue;
      if (std::abs(n.dot(e.normal)) < cos_inlier) continue;
      along->emplace_back(d.dot(e.position), i);
    }
    if (along->size() < 2) break;
    std::sort(along->begin(), along->end());
    size_t best_begin = 0, best_end = 1, begin = 0;
    for (size_t j = 1; j <= along->size(); ++j) {
      if (j == along->size() || (*along)[j].first - (*along)[j - 1].first > opt.max_gap_px) {
        if (j - begin > best_end - best_begin) {
          best_begin = begin;
          best_end = j;
        }
        begin = j;
      }
    }
    pts->clear();
    for (size_t j = best_begin; j < best_end; ++j)
      pts->push_back(edges[(*along)[j].second].position);
    HoughLine fit = *line;
    if (!FitLineTls(*pts, &fit)) break;
    *line = fit;
    ok = true;
  }
  return ok;
}

// Two peaks can refine onto the same edge pixels: true when `line` repeats one of `lines`.
bool Duplicate(const std::vector<HoughLine>& lines, const HoughLine& line,
               const HoughOptions& opt) {
  for (const HoughLine& other : lines) {
    const double angle = std::acos(std::min(1.0, std::abs(other.direction.dot(line.direction))));
    if (angle <= opt.nms_theta_rad && std::abs(other.Distance(line.point)) <= opt.nms_rho_px &&
        std::abs(line.Distance(other.point)) <= opt.nms_rho_px) {
      return true;
    }
  }
  return false;
}

}  // namespace

std::vector<HoughLine> DetectLines(const std::vector<EdgePixel>& edges, const PixelRect& roi,
                                   int num_lines, const HoughOptions& opt, HoughSummary* summary) {
  opt.Validate();
  VERGE_THROW_IF(num_lines < 0, "DetectLines: num_lines must be >= 0, got " << num_lines);
  VERGE_THROW_IF(roi.empty(), "DetectLines: empty region of interest");
  std::vector<HoughLine> lines;
  if (summary) *summary = HoughSummary{static_cast<int>(edges.size()), 0, num_lines};
  if (num_lines == 0 || edges.empty()) return lines;

  const HoughGrid g(roi, opt);
  const std::vector<Peak> peaks = FindPeaks(Vote(edges, g, opt), g, roi, opt);
  std::vector<std::pair<double, double>> accepted;  // (rho from centre, theta) of peaks
  std::vector<Vec2> pts;
  std::vector<std::pair<double, int>> along;
  // Peaks refined at most: beyond the real lines the peaks are clutter, each costing a
  // pass over the edges; this bounds the time when fewer lines exist than were asked for.
  const int max_attempts = 4 * num_lines + 8;
  int attempts = 0;
  for (const Peak& pk : peaks) {
    if (static_cast<int>(lines.size()) >= num_lines || attempts >= max_attempts) break;
    const double rho_c = (pk.rho_bin - g.rho_half) * opt.rho_step_px;
    const double theta = pk.theta_bin * g.theta_step;
    if (Suppressed(accepted, rho_c, theta, opt)) continue;
    accepted.emplace_back(rho_c, theta);
    ++attempts;
    HoughLine line;
    line.theta = theta;
    line.rho = rho_c + Vec2(std::cos(theta), std::sin(theta)).dot(g.c);
    line.votes = pk.votes;
    line.score = pk.score;
    line.chord_px = pk.chord;
    if (!RefineLine(edges, opt, &line, &along, &pts) || line.support < opt.min_votes / 2) continue;
    if (Duplicate(lines, line, opt)) continue;
    lines.push_back(line);
  }
  if (summary) summary->peaks_found = static_cast<int>(lines.size());
  return lines;
}

}  // namespace verge::measurement
