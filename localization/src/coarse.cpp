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
#include "verge/localization/localizer.hpp"
#include "verge/localization/pose_solver.hpp"

namespace verge::localization {

void CoarseOptions::Validate() const {
  VERGE_THROW_IF(junctions < 3, "CoarseOptions.junctions must be >= 3, got " << junctions);
  VERGE_THROW_IF(min_inliers < 3 || min_inliers > junctions,
                 "CoarseOptions.min_inliers must be in [3, junctions], got " << min_inliers);
  VERGE_THROW_IF(iterations < 1 || iterations > 1000000,
                 "CoarseOptions.iterations must be in [1, 1e6], got " << iterations);
  VERGE_THROW_IF(!(inlier_base_m > 0) || !(inlier_per_m2 >= 0),
                 "CoarseOptions: inlier_base_m must be > 0 and inlier_per_m2 >= 0");
  VERGE_THROW_IF(!(sigma_translation_m > 0) || !(sigma_rotation_rad > 0),
                 "CoarseOptions: sigma_translation_m and sigma_rotation_rad must be > 0");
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
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix<double, 4, 3> Jp;
    const Vec4 r = observation.xn - k.Residual(q, p, nullptr, &Jp);
    const Vec3 dp = (Jp.transpose() * Jp).ldlt().solve(Jp.transpose() * r);
    if (!AllFinite(dp)) return false;
    p += dp;
    if (dp.norm() < 1e-7) break;
  }
  if (!AllFinite(p) || p.norm() > 1e4) return false;
  *p_in_head = p;
  return true;
}

namespace {

struct Hypothesis {
  Pose3 pose = Pose3::Identity();
  int inliers = 0;
  double cost = std::numeric_limits<double>::infinity();  // sum of squared inlier distances
};

// Nearest junction to p within `radius` (m); false when none.
bool Nearest(const JunctionMap& map, const Vec3& p, double radius, Vec3* q) {
  double best = std::numeric_limits<double>::infinity();
  for (int id : map.Within(p, radius)) {
    const MapJunction* j = map.Find(id);
    if (!j) continue;
    const double d = (j->p_in_world - p).norm();
    if (d < best) {
      best = d;
      *q = j->p_in_world;
    }
  }
  return std::isfinite(best);
}

Hypothesis Score(const JunctionMap& map, const std::vector<CoarsePoint>& points, const Pose3& pose,
                 const CoarseOptions& o, std::vector<Vec3>* matches = nullptr) {
  Hypothesis h;
  h.pose = pose;
  h.cost = 0.0;
  if (matches) matches->assign(points.size(), Vec3::Constant(std::nan("")));
  for (size_t i = 0; i < points.size(); ++i) {
    const double tol = o.inlier_base_m + o.inlier_per_m2 * points[i].range_m * points[i].range_m;
    Vec3 q = Vec3::Zero();
    const Vec3 w = pose * points[i].p_in_robot;
    if (Nearest(map, w, tol, &q)) {
      ++h.inliers;
      h.cost += (q - w).squaredNorm();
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

}  // namespace

CoarseResult AlignPoints(const JunctionMap& map, const std::vector<CoarsePoint>& points,
                         const Pose3& guess, const Mat6& guess_covariance, const CoarseOptions& o) {
  o.Validate();
  CoarseResult out;
  out.points = static_cast<int>(points.size());
  if (static_cast<int>(points.size()) < o.min_inliers) {
    out.message = "coarse: only " + std::to_string(points.size()) + " junction(s) measured";
    return out;
  }
  const Mat6 information = guess_covariance.inverse();
  const double gate = ChiSquareQuantile(0.999, 6);
  // Candidate junctions of each point under the guess: within 3 sigma of its position.
  const Eigen::SelfAdjointEigenSolver<Mat3> et(guess_covariance.topLeftCorner<3, 3>());
  const Eigen::SelfAdjointEigenSolver<Mat3> er(guess_covariance.bottomRightCorner<3, 3>());
  const double st = std::sqrt(std::max(0.0, et.eigenvalues().maxCoeff()));
  const double sr = std::sqrt(std::max(0.0, er.eigenvalues().maxCoeff()));
  std::vector<std::vector<Vec3>> candidates(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Vec3 w = guess * points[i].p_in_robot;
    const double radius = 3.0 * (st + sr * points[i].p_in_robot.norm()) + o.inlier_base_m;
    for (int id : map.Within(w, radius)) {
      if (const MapJunction* j = map.Find(id)) candidates[i].push_back(j->p_in_world);
    }
  }
  Rng rng(o.seed);
  const int n = static_cast<int>(points.size());
  Hypothesis best;
  best.inliers = -1;
  Hypothesis runner_up;  // best hypothesis far from `best`
  runner_up.inliers = -1;
  auto far_apart = [&](const Pose3& a, const Pose3& b) {
    const Vec6 d = TangentBetween(a, b);
    return d.head<3>().norm() > 3.0 * o.sigma_translation_m ||
           d.tail<3>().norm() > 3.0 * o.sigma_rotation_rad;
  };
  // Triples of measured points in a seeded random order; for each, every candidate of its
  // first point, and the candidates of the other two at the same mutual distances (a rigid
  // motion keeps them), so that a correct association is not left to chance.
  std::vector<std::array<int, 3>> triples;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      for (int c = b + 1; c < n; ++c) triples.push_back({a, b, c});
  std::shuffle(triples.begin(), triples.end(), rng);
  int evaluated = 0;
  auto consider = [&](const Pose3& pose) {
    const Vec6 d = TangentBetween(guess, pose);
    if (!AllFinite(d) || d.dot(information * d) > gate) return;
    ++evaluated;
    const Hypothesis h = Score(map, points, pose, o);
    const bool better =
        h.inliers > best.inliers || (h.inliers == best.inliers && h.cost < best.cost);
    if (better) {
      if (best.inliers >= 0 && far_apart(best.pose, h.pose)) runner_up = best;
      best = h;
    } else if ((h.inliers > runner_up.inliers ||
                (h.inliers == runner_up.inliers && h.cost < runner_up.cost)) &&
               far_apart(best.pose, h.pose)) {
      runner_up = h;
    }
  };
  for (const auto& t : triples) {
    if (evaluated >= o.iterations) break;
    const Vec3 s0 = points[t[0]].p_in_robot, s1 = points[t[1]].p_in_robot,
               s2 = points[t[2]].p_in_robot;
    const Vec3 a = s1 - s0, b = s2 - s0;
    if (a.norm() < 0.1 || b.norm() < 0.1 || a.cross(b).norm() < 0.01) continue;  // degenerate
    auto tol = [&](int i, int j) {
      const double ri = points[i].range_m, rj = points[j].range_m;
      return 2.0 * o.inlier_base_m + o.inlier_per_m2 * (ri * ri + rj * rj);
    };
    const double d01 = a.norm(), d02 = b.norm(), d12 = (s2 - s1).norm();
    for (const Vec3& q0 : candidates[t[0]]) {
      for (const Vec3& q1 : candidates[t[1]]) {
        if (std::abs((q1 - q0).norm() - d01) > tol(t[0], t[1])) continue;
        for (const Vec3& q2 : candidates[t[2]]) {
          if (std::abs((q2 - q0).norm() - d02) > tol(t[0], t[2]) ||
              std::abs((q2 - q1).norm() - d12) > tol(t[1], t[2])) {
            continue;
          }
          Eigen::Matrix3Xd src(3, 3), dst(3, 3);
          src << s0, s1, s2;
          dst << q0, q1, q2;
          consider(Rigid(src, dst));
          if (evaluated >= o.iterations) break;
        }
        if (evaluated >= o.iterations) break;
      }
      if (evaluated >= o.iterations) break;
    }
  }
  out.inliers = std::max(0, best.inliers);
  out.runner_up_inliers = std::max(0, runner_up.inliers);
  std::ostringstream msg;
  if (best.inliers < o.min_inliers) {
    msg << "coarse: no pose puts " << o.min_inliers << " of " << n
        << " measured points on CAD junctions (best " << out.inliers << ")";
    out.message = msg.str();
    return out;
  }
  if (runner_up.inliers >= best.inliers) {
    msg << "coarse: ambiguous, two distinct poses put " << best.inliers << " of " << n
        << " points on junctions (a periodic structure)";
    out.message = msg.str();
    return out;
  }
  // Refine on the inliers with their nearest junctions.
  std::vector<Vec3> matches;
  Score(map, points, best.pose, o, &matches);
  Eigen::Matrix3Xd src(3, best.inliers), dst(3, best.inliers);
  int c = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (!AllFinite(matches[i])) continue;
    src.col(c) = points[i].p_in_robot;
    dst.col(c) = matches[i];
    ++c;
  }
  out.world_T_robot = c >= 3 ? Rigid(src, dst) : best.pose;
  out.covariance = DiagonalCovariance(o.sigma_translation_m, o.sigma_rotation_rad);
  out.ok = true;
  msg << "coarse: " << best.inliers << " of " << n << " points on CAD junctions (runner-up "
      << out.runner_up_inliers << ")";
  out.message = msg.str();
  return out;
}

}  // namespace verge::localization
