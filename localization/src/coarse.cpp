#include "verge/localization/coarse.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/measurement/fixation_fit.hpp"

namespace verge::localization {

void CoarseOptions::Validate() const {
  VERGE_THROW_IF(junctions < 3, "CoarseOptions.junctions must be >= 3, got " << junctions);
  VERGE_THROW_IF(min_inliers < 3 || min_inliers > junctions,
                 "CoarseOptions.min_inliers must be in [3, junctions], got " << min_inliers);
  VERGE_THROW_IF(iterations < 1 || iterations > 1000000,
                 "CoarseOptions.iterations must be in [1, 1e6], got " << iterations);
  VERGE_THROW_IF(scan_poses < 1 || scan_poses > 4096,
                 "CoarseOptions.scan_poses must be in [1, 4096], got " << scan_poses);
  VERGE_THROW_IF(scan_junctions < min_inliers,
                 "CoarseOptions.scan_junctions must be >= min_inliers, got " << scan_junctions);
  VERGE_THROW_IF(!(inlier_base_m > 0) || !(inlier_per_m2 >= 0),
                 "CoarseOptions: inlier_base_m must be > 0 and inlier_per_m2 >= 0");
  VERGE_THROW_IF(!(line_sigmas > 0) || !std::isfinite(line_sigmas),
                 "CoarseOptions.line_sigmas must be > 0, got " << line_sigmas);
  VERGE_THROW_IF(!(sigma_translation_m > 0) || !(sigma_rotation_rad > 0),
                 "CoarseOptions: sigma_translation_m and sigma_rotation_rad must be > 0");
  VERGE_THROW_IF(max_hypotheses < 1 || max_hypotheses > 16,
                 "CoarseOptions.max_hypotheses must be in [1, 16], got " << max_hypotheses);
  VERGE_THROW_IF(min_explained_margin < 1,
                 "CoarseOptions.min_explained_margin must be >= 1, got " << min_explained_margin);
  VERGE_THROW_IF(probe_rounds < 0 || probes_per_round < 1,
                 "CoarseOptions: probe_rounds must be >= 0 and probes_per_round >= 1");
  VERGE_THROW_IF(
      !(min_explained_fraction >= 0 && min_explained_fraction <= 1),
      "CoarseOptions.min_explained_fraction must be in [0, 1], got " << min_explained_fraction);
  VERGE_THROW_IF(!(miss_alpha > 0 && miss_alpha < 1),
                 "CoarseOptions.miss_alpha must be in (0, 1), got " << miss_alpha);
}

bool TriangulateBearing(const measurement::HeadCalibration& calibration,
                        const measurement::BearingObservation& observation,
                        const Vec3& p_in_head_start, Vec3* p_in_head) {
  const measurement::HeadKinematics k(calibration.geometry);
  const measurement::JointVector q = k.TrueFromEncoder(observation.encoders);
  Vec3 p = p_in_head_start;
  // A fixation (the axes meet) is a better start than the guess.
  const measurement::FixationPoint f = k.Fixate(q);
  if (f.valid && (f.p_in_head - p).norm() < 0.5 * std::max(1.0, p.norm())) p = f.p_in_head;
  const measurement::FixationFit fit = measurement::FitFixationPoint(k, q, observation.xn, p);
  if (!fit.valid) return false;
  p = fit.p_in_head;
  if (!AllFinite(p) || p.norm() > 1e4) return false;
  *p_in_head = p;
  return true;
}

bool LinesAgree(const MapJunction& j, const CoarsePoint& point, const Mat3& world_R_robot,
                double tol_rad) {
  if (point.lines.empty() || j.branch_directions.empty()) return true;
  const double max_dot = std::sin(std::min(tol_rad, 0.5 * kPi));
  for (const CoarseLine& line : point.lines) {
    bool on_a_branch = false;
    for (const Vec3& b : j.branch_directions) {
      const Vec3 b_in_robot = world_R_robot.transpose() * b;
      on_a_branch = std::abs(line.normal_in_robot[0].dot(b_in_robot)) <= max_dot &&
                    std::abs(line.normal_in_robot[1].dot(b_in_robot)) <= max_dot;
      if (on_a_branch) break;
    }
    if (!on_a_branch) return false;
  }
  return true;
}

double LineTolerance(const CoarsePoint& point, double rotation_sigma_rad, const CoarseOptions& o) {
  return o.line_sigmas * std::hypot(point.line_sigma_rad, rotation_sigma_rad);
}

namespace {

struct Hypothesis {
  Pose3 pose = Pose3::Identity();
  int inliers = 0;
  double cost = std::numeric_limits<double>::infinity();  // sum of squared inlier distances
  double sigma_translation_m = 0.0;                       // CoarseHypothesis::covariance
  double sigma_rotation_rad = 0.0;
};

// A point's inlier tolerance (m): CoarseOptions::inlier_base_m + inlier_per_m2 * range^2.
double InlierTolerance(const CoarsePoint& point, const CoarseOptions& o) {
  return o.inlier_base_m + o.inlier_per_m2 * point.range_m * point.range_m;
}

// Nearest junction to the point under `pose` within `radius` (m), with `lines` one whose
// branches agree with the point's lines; false when none.
bool Nearest(const JunctionMap& map, const CoarsePoint& point, const Pose3& pose, double radius,
             const CoarseOptions& o, bool lines, Vec3* q) {
  const Vec3 p = pose * point.p_in_robot;
  const double line_tol = lines ? LineTolerance(point, o.sigma_rotation_rad, o) : 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (int id : map.Within(p, radius)) {
    const MapJunction* j = map.Find(id);
    if (!j) continue;
    const double d = (j->p_in_world - p).norm();
    if (d < best && (!lines || LinesAgree(*j, point, pose.linear(), line_tol))) {
      best = d;
      *q = j->p_in_world;
    }
  }
  return std::isfinite(best);
}

// Inliers of `pose`: points within their tolerance of a junction (with `lines`, of one
// whose branches agree with the point's lines).
Hypothesis Score(const JunctionMap& map, const std::vector<CoarsePoint>& points, const Pose3& pose,
                 const CoarseOptions& o, bool lines = false, std::vector<Vec3>* matches = nullptr) {
  Hypothesis h;
  h.pose = pose;
  h.cost = 0.0;
  if (matches) matches->assign(points.size(), Vec3::Constant(std::nan("")));
  for (size_t i = 0; i < points.size(); ++i) {
    Vec3 q = Vec3::Zero();
    if (Nearest(map, points[i], pose, InlierTolerance(points[i], o), o, lines, &q)) {
      ++h.inliers;
      h.cost += (q - pose * points[i].p_in_robot).squaredNorm();
      if (matches) (*matches)[i] = q;
    }
  }
  return h;
}

// Rigid transform (no scale) taking src to dst, Umeyama's method.
Pose3 Rigid(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst) {
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, false);
  Pose3 pose = Pose3::Identity();
  pose.linear() = T.topLeftCorner<3, 3>();
  pose.translation() = T.topRightCorner<3, 1>();
  return pose;
}

// Candidate junctions of each point under the guess: within 3 sigma of its position.
std::vector<std::vector<const MapJunction*>> CandidatesUnderGuess(
    const JunctionMap& map, const std::vector<CoarsePoint>& points, const Pose3& guess,
    const Mat6& guess_covariance, const CoarseOptions& o) {
  const Eigen::SelfAdjointEigenSolver<Mat3> et(guess_covariance.topLeftCorner<3, 3>());
  const Eigen::SelfAdjointEigenSolver<Mat3> er(guess_covariance.bottomRightCorner<3, 3>());
  const double st = std::sqrt(std::max(0.0, et.eigenvalues().maxCoeff()));
  const double sr = std::sqrt(std::max(0.0, er.eigenvalues().maxCoeff()));
  std::vector<std::vector<const MapJunction*>> candidates(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Vec3 w = guess * points[i].p_in_robot;
    const double radius = 3.0 * (st + sr * points[i].p_in_robot.norm()) + o.inlier_base_m;
    for (int id : map.Within(w, radius)) {
      if (const MapJunction* j = map.Find(id)) candidates[i].push_back(j);
    }
  }
  return candidates;
}

bool Better(const Hypothesis& a, const Hypothesis& b) {
  return a.inliers > b.inliers || (a.inliers == b.inliers && a.cost < b.cost);
}

// The search for pose hypotheses: the best hypotheses seen, pairwise distinct (raw poses);
// a close one replaces its neighbour when better. Larger than max_hypotheses so that
// refinement can merge some.
class HypothesisSearch {
 public:
  HypothesisSearch(const JunctionMap& map, const std::vector<CoarsePoint>& points,
                   const Pose3& guess, const Mat6& guess_covariance, const CoarseOptions& o)
      : map_(map),
        points_(points),
        guess_(guess),
        information_(guess_covariance.inverse()),
        gate_(ChiSquareQuantile(0.999, 6)),
        o_(o),
        pool_size_(static_cast<size_t>(4 * o.max_hypotheses + 8)) {}

  // Whether two poses are distinct (beyond 3 coarse sigmas in translation or rotation).
  bool FarApart(const Pose3& a, const Pose3& b) const {
    const Vec6 d = TangentBetween(a, b);
    return d.head<3>().norm() > 3.0 * o_.sigma_translation_m ||
           d.tail<3>().norm() > 3.0 * o_.sigma_rotation_rad;
  }
  // Squared Mahalanobis distance of a pose from the guess (infinite when not finite).
  double PriorD2(const Pose3& pose) const {
    const Vec6 d = TangentBetween(guess_, pose);
    return AllFinite(d) ? d.dot(information_ * d) : std::numeric_limits<double>::infinity();
  }
  bool InsideGuess(const Pose3& pose) const {
    const Vec6 d = TangentBetween(guess_, pose);
    return AllFinite(d) && !(d.dot(information_ * d) > gate_);
  }
  // Triples of measured points in a seeded random order; for each, every candidate of its
  // first point, and the candidates of the other two at the same mutual distances (a rigid
  // motion keeps them), so that a correct association is not left to chance.
  void SearchTriples(const std::vector<std::vector<const MapJunction*>>& candidates);
  // Whether the iteration budget ended the search (some triple was not enumerated whole).
  bool BudgetSpent() const { return evaluated_ >= o_.iterations; }
  // Every association of one triple of the best hypothesis's inliers (the most spread
  // one), past the iteration budget: the budget can end inside a triple's enumeration, after
  // one copy of a symmetric structure and before its twin, which explains the points as
  // well; enumerated whole, a triple yields every pose that places it, the twin included.
  // Run when the budget was spent (otherwise every triple was enumerated whole).
  void SearchBestTripleWhole(const std::vector<std::vector<const MapJunction*>>& candidates);
  // Each pooled hypothesis refined on its inliers with their nearest junctions (iterated once
  // more, as the refined pose may gain inliers) and re-scored.
  std::vector<Hypothesis> Refined() const;

 private:
  void Consider(const Pose3& pose);
  void SearchTriple(const std::array<int, 3>& t,
                    const std::vector<std::vector<const MapJunction*>>& candidates);
  bool Done() const { return !whole_ && evaluated_ >= o_.iterations; }

  const JunctionMap& map_;
  const std::vector<CoarsePoint>& points_;
  const Pose3 guess_;
  const Mat6 information_;
  const double gate_;
  const CoarseOptions& o_;
  const size_t pool_size_;
  std::vector<Hypothesis> pool_;
  int evaluated_ = 0;
  bool whole_ = false;  // SearchBestTripleWhole: no budget
};

void HypothesisSearch::Consider(const Pose3& pose) {
  const Vec6 d = TangentBetween(guess_, pose);
  if (!AllFinite(d) || d.dot(information_ * d) > gate_) return;
  ++evaluated_;
  const Hypothesis h = Score(map_, points_, pose, o_);
  if (h.inliers < o_.min_inliers) return;
  for (Hypothesis& p : pool_) {
    if (!FarApart(p.pose, h.pose)) {
      if (Better(h, p)) p = h;
      return;
    }
  }
  if (pool_.size() < pool_size_) {
    pool_.push_back(h);
  } else {
    auto worst = std::min_element(pool_.begin(), pool_.end(),
                                  [&](const auto& a, const auto& b) { return Better(b, a); });
    if (Better(h, *worst)) *worst = h;
  }
}

void HypothesisSearch::SearchTriple(
    const std::array<int, 3>& t, const std::vector<std::vector<const MapJunction*>>& candidates) {
  const Vec3 s0 = points_[t[0]].p_in_robot, s1 = points_[t[1]].p_in_robot,
             s2 = points_[t[2]].p_in_robot;
  const Vec3 a = s1 - s0, b = s2 - s0;
  if (a.norm() < 0.1 || b.norm() < 0.1 || a.cross(b).norm() < 0.01) return;  // degenerate
  auto tol = [&](int i, int j) {
    const double ri = points_[i].range_m, rj = points_[j].range_m;
    return 2.0 * o_.inlier_base_m + o_.inlier_per_m2 * (ri * ri + rj * rj);
  };
  const double d01 = a.norm(), d02 = b.norm(), d12 = (s2 - s1).norm();
  // With check_lines, the three points' lines are tested under the triple's pose first, at
  // the rotation error its points allow (their distance tolerance over the shortest side),
  // so that the iteration budget goes to associations the lines do not refute.
  const double triple_rotation_rad =
      std::max({tol(t[0], t[1]), tol(t[0], t[2]), tol(t[1], t[2])}) / std::min({d01, d02, d12});
  for (const MapJunction* j0 : candidates[t[0]]) {
    const Vec3& q0 = j0->p_in_world;
    for (const MapJunction* j1 : candidates[t[1]]) {
      const Vec3& q1 = j1->p_in_world;
      if (std::abs((q1 - q0).norm() - d01) > tol(t[0], t[1])) continue;
      for (const MapJunction* j2 : candidates[t[2]]) {
        const Vec3& q2 = j2->p_in_world;
        if (std::abs((q2 - q0).norm() - d02) > tol(t[0], t[2]) ||
            std::abs((q2 - q1).norm() - d12) > tol(t[1], t[2])) {
          continue;
        }
        Eigen::Matrix3Xd src(3, 3), dst(3, 3);
        src << s0, s1, s2;
        dst << q0, q1, q2;
        const Pose3 pose = Rigid(src, dst);
        if (o_.check_lines) {
          const MapJunction* js[3] = {j0, j1, j2};
          bool agree = true;
          for (int k = 0; k < 3 && agree; ++k) {
            const CoarsePoint& p = points_[t[k]];
            agree = LinesAgree(*js[k], p, pose.linear(), LineTolerance(p, triple_rotation_rad, o_));
          }
          if (!agree) continue;
        }
        Consider(pose);
        if (Done()) return;
      }
    }
  }
}

void HypothesisSearch::SearchTriples(
    const std::vector<std::vector<const MapJunction*>>& candidates) {
  Rng rng(o_.seed);
  const int n = static_cast<int>(points_.size());
  std::vector<std::array<int, 3>> triples;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      for (int c = b + 1; c < n; ++c) triples.push_back({a, b, c});
  std::shuffle(triples.begin(), triples.end(), rng);
  for (const auto& t : triples) {
    if (Done()) break;
    SearchTriple(t, candidates);
  }
}

void HypothesisSearch::SearchBestTripleWhole(
    const std::vector<std::vector<const MapJunction*>>& candidates) {
  if (pool_.empty()) return;
  const Hypothesis best =
      *std::max_element(pool_.begin(), pool_.end(),
                        [](const Hypothesis& a, const Hypothesis& b) { return Better(b, a); });
  std::vector<Vec3> matches;
  Score(map_, points_, best.pose, o_, false, &matches);
  std::vector<int> in;
  for (int i = 0; i < static_cast<int>(matches.size()); ++i)
    if (AllFinite(matches[static_cast<size_t>(i)])) in.push_back(i);
  std::array<int, 3> t = {-1, -1, -1};
  double best_area = 0.0;
  for (size_t a = 0; a < in.size(); ++a)
    for (size_t b = a + 1; b < in.size(); ++b)
      for (size_t c = b + 1; c < in.size(); ++c) {
        const Vec3& s0 = points_[in[a]].p_in_robot;
        const double area =
            (points_[in[b]].p_in_robot - s0).cross(points_[in[c]].p_in_robot - s0).norm();
        if (area > best_area) {
          best_area = area;
          t = {in[a], in[b], in[c]};
        }
      }
  if (t[0] < 0) return;
  whole_ = true;
  SearchTriple(t, candidates);
  whole_ = false;
}

std::vector<Hypothesis> HypothesisSearch::Refined() const {
  const int n = static_cast<int>(points_.size());
  // Refits `h` on its inliers' junctions and re-scores it, twice (the refined pose may gain
  // inliers); a refit that loses inliers or leaves the guess is not taken.
  auto refine = [&](Hypothesis h, bool lines) {
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<Vec3> matches;
      Score(map_, points_, h.pose, o_, lines, &matches);
      Eigen::Matrix3Xd src(3, n), dst(3, n);
      int c = 0;
      for (int i = 0; i < n; ++i) {
        if (!AllFinite(matches[i])) continue;
        src.col(c) = points_[i].p_in_robot;
        dst.col(c) = matches[i];
        ++c;
      }
      if (c < 3) break;
      const Pose3 pose = Rigid(src.leftCols(c), dst.leftCols(c));
      if (!InsideGuess(pose)) break;
      const Hypothesis r = Score(map_, points_, pose, o_, lines);
      if (r.inliers < h.inliers) break;
      h = r;
    }
    return h;
  };
  std::vector<Hypothesis> refined;
  for (const Hypothesis& h0 : pool_) {
    Hypothesis h = refine(h0, false);
    // The line test on the refined pose, at the coarse rotation sigma (tighter than a raw
    // triple's), and the pose refitted on the points that pass it.
    if (o_.check_lines) {
      h = refine(Score(map_, points_, h.pose, o_, true), true);
      if (h.inliers < o_.min_inliers) continue;
    }
    refined.push_back(h);
  }
  return refined;
}

// The result from the pairwise-distinct hypotheses, best first.
CoarseResult Summarize(const std::vector<Hypothesis>& kept, int n, const CoarseOptions& o) {
  CoarseResult out;
  out.points = n;
  for (const Hypothesis& h : kept) {
    const bool capped = static_cast<int>(out.hypotheses.size()) >= o.max_hypotheses;
    if (capped && h.inliers < kept[0].inliers) break;
    CoarseHypothesis ch;
    ch.world_T_robot = h.pose;
    ch.inliers = h.inliers;
    ch.rms_m = h.inliers > 0 ? std::sqrt(h.cost / h.inliers) : 0.0;
    ch.covariance = DiagonalCovariance(std::max(o.sigma_translation_m, h.sigma_translation_m),
                                       std::max(o.sigma_rotation_rad, h.sigma_rotation_rad));
    (capped ? out.tied : out.hypotheses).push_back(ch);
  }
  out.inliers = kept.empty() ? 0 : kept[0].inliers;
  out.runner_up_inliers = kept.size() > 1 ? kept[1].inliers : 0;
  std::ostringstream msg;
  if (kept.empty()) {
    msg << "coarse: no pose puts " << o.min_inliers << " of " << n
        << " measured points on CAD junctions";
    out.message = msg.str();
    return out;
  }
  out.world_T_robot = kept[0].pose;
  out.covariance = DiagonalCovariance(o.sigma_translation_m, o.sigma_rotation_rad);
  if (kept.size() > 1 && kept[1].inliers >= kept[0].inliers) {
    out.ambiguous = true;
    msg << "coarse: ambiguous, " << kept.size() << " distinct poses, the best two put "
        << kept[0].inliers << " of " << n << " points on junctions (a periodic structure)";
    out.message = msg.str();
    return out;
  }
  out.ok = true;
  msg << "coarse: " << out.inliers << " of " << n << " points on CAD junctions (runner-up "
      << out.runner_up_inliers << ")";
  out.message = msg.str();
  return out;
}

}  // namespace

CoarseResult AlignPoints(const JunctionMap& map, const std::vector<CoarsePoint>& points,
                         const Pose3& guess, const Mat6& guess_covariance, const CoarseOptions& o) {
  o.Validate();
  if (static_cast<int>(points.size()) < o.min_inliers) {
    CoarseResult out;
    out.points = static_cast<int>(points.size());
    out.message = "coarse: only " + std::to_string(points.size()) + " junction(s) measured";
    return out;
  }
  HypothesisSearch search(map, points, guess, guess_covariance, o);
  const auto candidates = CandidatesUnderGuess(map, points, guess, guess_covariance, o);
  search.SearchTriples(candidates);
  if (search.BudgetSpent()) search.SearchBestTripleWhole(candidates);
  std::vector<Hypothesis> refined = search.Refined();
  // Best first: most inliers; among as many inliers (a periodic structure: the RMS does not
  // tell the copies apart), the most likely under the guess (smallest Mahalanobis distance),
  // so that the max_hypotheses kept are the copies the guess's uncertainty favours, the
  // true one among them when it lies inside that uncertainty.
  std::stable_sort(refined.begin(), refined.end(), [&](const Hypothesis& a, const Hypothesis& b) {
    if (a.inliers != b.inliers) return a.inliers > b.inliers;
    return search.PriorD2(a.pose) < search.PriorD2(b.pose);
  });
  std::vector<Hypothesis> kept;
  for (const Hypothesis& h : refined) {
    bool distinct = true;
    for (const Hypothesis& k : kept) distinct = distinct && search.FarApart(k.pose, h.pose);
    if (distinct) kept.push_back(h);
  }
  if (o.check_lines) {
    for (Hypothesis& h : kept) {
      std::vector<Vec3> matches;
      Score(map, points, h.pose, o, true, &matches);
      Vec3 centroid = Vec3::Zero();
      int n = 0;
      for (size_t i = 0; i < points.size(); ++i) {
        if (!AllFinite(matches[i])) continue;
        centroid += points[i].p_in_robot;
        ++n;
        h.sigma_translation_m = std::max(h.sigma_translation_m, InlierTolerance(points[i], o));
      }
      if (n == 0) continue;
      centroid /= n;
      double spread2 = 0.0;
      for (size_t i = 0; i < points.size(); ++i)
        if (AllFinite(matches[i])) spread2 += (points[i].p_in_robot - centroid).squaredNorm() / n;
      if (spread2 > 0) h.sigma_rotation_rad = h.sigma_translation_m / std::sqrt(spread2);
    }
  }
  return Summarize(kept, static_cast<int>(points.size()), o);
}

}  // namespace verge::localization
