#include "coarse_stage.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "verge/common/random.hpp"
#include "verge/common/tangent.hpp"

namespace verge::localization::internal {

bool CoarseStageNeeded(const LocalizerContext& context, const Pose3& guess,
                       const Mat6& guess_covariance, const LocalizationSummary& fine,
                       std::vector<Candidate>* candidates) {
  const LocalizerOptions& o = context.options;
  *candidates =
      PredictCandidates(*context.map, context.calibration, context.spec, guess, o.selection, {});
  if (static_cast<int>(candidates->size()) < o.coarse.min_inliers) return !fine.usable();
  std::vector<double> radii;
  for (const Candidate& c : *candidates) {
    radii.push_back(context.PredictedRadiusPx(c, guess, guess_covariance));
  }
  if (radii.empty()) return false;
  std::nth_element(radii.begin(), radii.begin() + static_cast<long>(radii.size() / 2), radii.end());
  return !(radii[radii.size() / 2] <= o.search_window.max_half_size_px && fine.usable());
}

void ScanTargets(const LocalizerContext& context, const Pose3& guess, const Mat6& guess_covariance,
                 int count, std::vector<Candidate>* aimed, std::vector<Pose3>* from) {
  const LocalizerOptions& o = context.options;
  aimed->clear();
  from->clear();
  Eigen::LLT<Mat6> llt(0.5 * (guess_covariance + guess_covariance.transpose()));
  const Mat6 L = llt.info() == Eigen::Success ? Mat6(llt.matrixL()) : Mat6::Zero();
  // A direction is one when within a coarse window of it (what one fixation searches).
  const double cell_rad = o.search_window.coarse_half_size_px / context.calibration.left.fx;
  const double cos_cell = std::cos(cell_rad);
  struct Direction {
    Vec3 unit;
    int votes;
    Candidate candidate;
    Pose3 world_T_robot;
  };
  std::vector<Direction> directions;
  Rng rng(DeriveSeed(o.coarse.seed, 31));
  for (int k = 0; k < o.coarse.scan_poses; ++k) {
    Vec6 z;
    for (int i = 0; i < 6; ++i) z[i] = StandardNormal(rng);
    const Pose3 pose = k == 0 ? guess : PoseFromTangent(guess, L * z);
    for (const Candidate& c : PredictCandidates(*context.map, context.calibration, context.spec,
                                                pose, o.selection, {})) {
      const Vec3 unit = c.p_in_head.normalized();
      bool merged = false;
      for (Direction& d : directions) {
        if (d.unit.dot(unit) >= cos_cell) {
          ++d.votes;
          merged = true;
          break;
        }
      }
      if (!merged) directions.push_back({unit, 1, c, pose});
    }
  }
  std::stable_sort(directions.begin(), directions.end(),
                   [](const Direction& a, const Direction& b) { return a.votes > b.votes; });
  for (const Direction& d : directions) {
    if (static_cast<int>(aimed->size()) >= count) break;
    aimed->push_back(d.candidate);
    from->push_back(d.world_T_robot);
  }
}

CoarseStageResult RunCoarseStage(const LocalizerContext& context, const Pose3& guess,
                                 const Mat6& guess_covariance,
                                 const std::vector<Candidate>& candidates,
                                 std::vector<PooledObservation>* pooled) {
  const LocalizerContext& s = context;
  const LocalizerOptions& o = s.options;
  const auto t_start = Clock::now();
  Clock::duration measuring{0};
  std::vector<CoarsePoint> points;
  auto add_point = [&](const PooledObservation& ob) {
    const CoarsePoint point = s.PointOf(ob);
    for (const CoarsePoint& q : points)
      if ((q.p_in_robot - point.p_in_robot).norm() < 0.02) return;
    points.push_back(point);
  };
  for (const PooledObservation& ob : *pooled) add_point(ob);
  CoarseStageResult out;
  int done = 0;
  // Verges on aimed[i] for i in `order`, pointed at from from[i], with windows of
  // window_px, until `wanted` of them were measured.
  auto measure = [&](const std::vector<Candidate>& aimed, const std::vector<Pose3>& from,
                     const std::vector<int>& order, double window_px, int wanted) {
    int measured = 0;
    const size_t total = static_cast<size_t>(done) + order.size();  // for the progress
    for (int idx : order) {
      if (measured >= wanted) break;
      const Candidate& c = aimed[idx];
      const Pose3 world_T_head = from[idx] * s.calibration.robot_T_head;
      const double motion_bound_s = s.MotionBound(c);
      const auto t0 = Clock::now();
      const JunctionMeasurement m =
          s.Read(s.measurer->Measure(c.junction_id, c.p_in_world, world_T_head, window_px));
      measuring += Clock::now() - t0;
      out.head_time_s += m.head_time_s;
      JunctionReport rep = ReportOf(c, m, JunctionStage::kCoarse);
      rep.motion_bound_s = m.head_time_s > 0 ? motion_bound_s : 0.0;
      if (o.progress) o.progress(static_cast<size_t>(++done), total, "localize (coarse)");
      if (m.status == MeasureStatus::kOk) {
        Vec3 p_in_head = Vec3::Zero();
        if (s.HeadPoint(m, c.p_in_head, &p_in_head)) {
          ++measured;
          pooled->push_back({s.ToPose(c, m), p_in_head, m.lines, m.line_sigma_rad});
          add_point(pooled->back());
        }
      }
      out.reports.push_back(rep);
    }
  };
  // The candidates of the guess, D-optimal under the prior, in the coarse windows.
  if (static_cast<int>(candidates.size()) >= o.coarse.min_inliers) {
    Eigen::MatrixXd prior_sqrt;
    SqrtInformation(guess_covariance, &prior_sqrt);
    const std::vector<int> chosen =
        SelectDOptimal(candidates, prior_sqrt.transpose() * prior_sqrt,
                       std::min(2 * o.coarse.junctions, o.max_attempts));
    measure(candidates, std::vector<Pose3>(candidates.size(), guess),
            OrderVisits(candidates, chosen, s.measurer->CurrentEncoders(), s.spec),
            o.search_window.coarse_half_size_px, o.coarse.junctions);
  }
  // Fewer points than the stage measures (the guess predicts too few junctions, or its
  // windows held too few: the guess is far from the robot): scan where the prior's poses
  // put junctions, each direction pointed at from its own pose, in windows of the whole
  // frame (nothing predicts where in it the junction is). A handful of points found near a
  // guess that far off can be placed on CAD junctions by too many poses of a wide prior
  // (a periodic structure's copies, a half-turn twin) for the search to tell them apart.
  if (static_cast<int>(points.size()) < o.coarse.junctions) {
    std::vector<Candidate> aimed;
    std::vector<Pose3> from;
    ScanTargets(s, guess, guess_covariance, 2 * o.coarse.scan_junctions, &aimed, &from);
    std::vector<int> chosen(aimed.size());
    std::iota(chosen.begin(), chosen.end(), 0);
    o.logger.Debug("localize: " + std::to_string(points.size()) +
                   " point(s) from the guess's windows: scanning " + std::to_string(aimed.size()) +
                   " direction(s) the prior's poses predict junctions in");
    measure(aimed, from, OrderVisits(aimed, chosen, s.measurer->CurrentEncoders(), s.spec),
            0.5 * std::max(s.calibration.left.width, s.calibration.left.height),
            o.coarse.scan_junctions);
  }
  out.coarse = AlignPoints(*s.map, points, guess, guess_covariance, o.coarse);
  o.logger.Info("localize: " + out.coarse.message);
  out.compute_time_s = Seconds(Clock::now() - t_start - measuring);
  return out;
}

}  // namespace verge::localization::internal
