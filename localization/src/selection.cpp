#include "verge/localization/selection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "verge/common/error.hpp"
#include "verge/localization/noise_model.hpp"
#include "verge/localization/pose_solver.hpp"

namespace verge::localization {

using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;

void SelectionOptions::Validate() const {
  VERGE_THROW_IF(!(min_distance_m > 0) || !(max_distance_m > min_distance_m),
                 "SelectionOptions: need 0 < min_distance_m < max_distance_m, got "
                     << min_distance_m << ", " << max_distance_m);
  VERGE_THROW_IF(!(joint_margin_rad >= 0), "SelectionOptions.joint_margin_rad must be >= 0");
  VERGE_THROW_IF(!(min_branch_angle_rad >= 0 && min_branch_angle_rad < 1.5708),
                 "SelectionOptions.min_branch_angle_rad must be in [0, pi/2)");
  VERGE_THROW_IF(!(centring_sigma_px > 0), "SelectionOptions.centring_sigma_px must be > 0");
  VERGE_THROW_IF(!(min_branch_px >= 0), "SelectionOptions.min_branch_px must be >= 0");
  VERGE_THROW_IF(window_half_size_px < 4,
                 "SelectionOptions.window_half_size_px must be >= 4, got " << window_half_size_px);
}

namespace {

// True when at least two branches of `j` are seen from world_T_cam as image lines at least
// min_branch_px long inside the tracker window (pinhole with focal_px) whose undirected
// image directions differ by at least min_branch_angle_rad. A junction without branch
// information passes.
bool BranchesDetectable(const MapJunction& j, const Pose3& world_T_cam, double focal_px,
                        const SelectionOptions& options) {
  if (j.branch_directions.empty()) return true;
  const Pose3 cam_T_world = world_T_cam.inverse();
  const Vec3 c = cam_T_world * j.p_in_world;
  if (c.z() <= 0) return false;
  const Vec2 c_px = focal_px * Vec2(c.x() / c.z(), c.y() / c.z());
  // The window reaches this far from the junction (m, in a fronto-parallel plane): a longer
  // branch only counts with the piece inside it.
  const double reach_m = 1.5 * options.window_half_size_px / focal_px * c.z();
  std::vector<Vec2> dirs;
  for (size_t b = 0; b < j.branch_directions.size(); ++b) {
    double length = reach_m;
    if (b < j.branch_lengths_m.size()) length = std::min(length, j.branch_lengths_m[b]);
    const Vec3 e = cam_T_world * (j.p_in_world + length * j.branch_directions[b]);
    if (e.z() <= 1e-6) continue;
    Vec2 d = focal_px * Vec2(e.x() / e.z(), e.y() / e.z()) - c_px;
    // Inside the window only.
    const double n_inf = d.cwiseAbs().maxCoeff();
    if (n_inf > options.window_half_size_px) d *= options.window_half_size_px / n_inf;
    if (d.norm() < options.min_branch_px) continue;
    dirs.push_back(d.normalized());
  }
  for (size_t a = 0; a < dirs.size(); ++a)
    for (size_t b = a + 1; b < dirs.size(); ++b) {
      const double cosang = std::min(1.0, std::abs(dirs[a].dot(dirs[b])));
      if (std::acos(cosang) >= options.min_branch_angle_rad) return true;
    }
  return false;
}

double LogDet(const Mat6& m) {
  Eigen::LLT<Mat6> llt(m);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  return 2.0 * llt.matrixLLT().diagonal().array().log().sum();
}

}  // namespace

std::vector<Candidate> PredictCandidates(const JunctionMap& map,
                                         const measurement::HeadCalibration& calibration,
                                         const measurement::HeadSpec& spec,
                                         const Pose3& world_T_robot,
                                         const SelectionOptions& options,
                                         const std::set<int>& exclude) {
  options.Validate();
  const HeadKinematics kinematics(calibration.geometry);
  const Pose3 world_T_head = world_T_robot * calibration.robot_T_head;
  const Pose3 head_T_world = world_T_head.inverse();
  const double centring_sigma = options.centring_sigma_px / calibration.left.fx;
  const Vec3 tilt_axis(0, 0, calibration.geometry.tilt_axis_height_m);
  // The pan of a fixation is the point's azimuth about the pan axis (InverseFixate's start)
  // up to what the cameras' mount yaws and offsets add, a few degrees at the most: a point
  // whose azimuth is beyond the pan range by more than kPanReach cannot be fixated inside it,
  // and the inverse kinematics (most of this loop's cost) is not run for it.
  constexpr double kPanReach = 0.3;  // rad
  const double pan_zero = calibration.geometry.joint_zero[measurement::kPan];
  const double pan_lo = spec.min_rad[measurement::kPan] - pan_zero - kPanReach;
  const double pan_hi = spec.max_rad[measurement::kPan] - pan_zero + kPanReach;
  std::vector<Candidate> out;
  for (const MapJunction& j : map.junctions()) {
    if (exclude.count(j.id)) continue;
    const Vec3 p_in_head = head_T_world * j.p_in_world;
    const double distance = (p_in_head - tilt_axis).norm();
    if (distance < options.min_distance_m || distance > options.max_distance_m) continue;
    const double azimuth = std::atan2(p_in_head.y(), p_in_head.x());
    if (azimuth < pan_lo || azimuth > pan_hi) continue;
    const auto q = kinematics.InverseFixate(p_in_head);
    if (!q) continue;
    const JointVector encoders = kinematics.EncoderFromTrue(*q);
    bool in_range = true;
    for (int i = 0; i < 4; ++i)
      in_range = in_range && encoders[i] >= spec.min_rad[i] + options.joint_margin_rad &&
                 encoders[i] <= spec.max_rad[i] - options.joint_margin_rad;
    if (!in_range) continue;
    if (options.min_isolation_px > 0) {
      const double radius = options.min_isolation_px / calibration.left.fx * distance;
      bool isolated = true;
      // Only neighbours the head can see count: a plate modelled with a thickness has a
      // twin corner on its far face, hidden behind the plate, that the tracker never sees.
      const Vec3 eye = world_T_head * tilt_axis;
      for (int other : map.Within(j.p_in_world, radius)) {
        if (other == j.id) continue;
        const MapJunction* o = map.Find(other);
        if (o && (!options.check_visibility || map.IsVisible(eye, o->p_in_world))) {
          isolated = false;
        }
      }
      if (!isolated) continue;
    }
    bool ok = true;
    for (Side side : {Side::kLeft, Side::kRight}) {
      const Pose3 world_T_cam = world_T_head * kinematics.HeadTCamera(*q, side);
      if (options.check_visibility && !map.IsVisible(world_T_cam.translation(), j.p_in_world)) {
        ok = false;
        break;
      }
      const double focal = side == Side::kLeft ? calibration.left.fx : calibration.right.fx;
      if (!BranchesDetectable(j, world_T_cam, focal, options)) {
        ok = false;
        break;
      }
    }
    if (!ok) continue;
    Candidate c;
    c.junction_id = j.id;
    c.p_in_world = j.p_in_world;
    c.p_in_head = p_in_head;
    c.encoders = encoders;
    c.distance_m = distance;
    measurement::BearingObservation obs;
    obs.junction_id = j.id;
    obs.encoders = encoders;
    obs.xn = Vec4::Zero();
    obs.covariance =
        BearingCovariance(kinematics, *q, p_in_head, spec.resolution_rad, centring_sigma);
    Eigen::Matrix<double, Eigen::Dynamic, 6> H;
    WhitenedResidual(PoseMeasurement::Bearing(j.p_in_world, obs), calibration, world_T_robot, &H);
    if (!AllFinite(H)) continue;
    c.information = H.transpose() * H;
    out.push_back(c);
  }
  return out;
}

namespace {

// Greedy choice on log det of the pose information: repeatedly the unused candidate with the
// largest gain over seconds(i, last chosen or -1), up to `count`; ties keep the first index.
template <typename Seconds>
std::vector<int> GreedyLogDet(const std::vector<Candidate>& candidates,
                              const Mat6& prior_information, int count, const Seconds& seconds) {
  // A tiny ridge (sigma 1 km / 1000 rad) keeps log det finite before the chosen set has
  // full rank; D-optimality is invariant to the units, so the ridge only breaks ties early.
  Mat6 info = 0.5 * (prior_information + prior_information.transpose()) + 1e-6 * Mat6::Identity();
  std::vector<int> chosen;
  std::vector<bool> used(candidates.size(), false);
  double current = LogDet(info);
  while (static_cast<int>(chosen.size()) < count) {
    const int last = chosen.empty() ? -1 : chosen.back();
    int best = -1;
    double best_rate = 0.0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      if (used[i]) continue;
      const double gain = LogDet(info + candidates[i].information) - current;
      const double rate = gain / seconds(i, last);
      if (best < 0 || rate > best_rate) {
        best = static_cast<int>(i);
        best_rate = rate;
      }
    }
    if (best < 0) break;
    used[best] = true;
    chosen.push_back(best);
    info += candidates[best].information;
    current = LogDet(info);
  }
  return chosen;
}

}  // namespace

std::vector<int> SelectDOptimal(const std::vector<Candidate>& candidates,
                                const Mat6& prior_information, int count) {
  return GreedyLogDet(candidates, prior_information, count, [](size_t, int) { return 1.0; });
}

std::vector<int> SelectPerSecond(const std::vector<Candidate>& candidates,
                                 const Mat6& prior_information, int count,
                                 const JointVector& start_encoders,
                                 const measurement::HeadSpec& spec, double seconds_per_visit) {
  VERGE_THROW_IF(!(seconds_per_visit > 0),
                 "SelectPerSecond: seconds_per_visit must be > 0, got " << seconds_per_visit);
  return GreedyLogDet(candidates, prior_information, count, [&](size_t i, int last) {
    const JointVector& at = last < 0 ? start_encoders : candidates[last].encoders;
    return spec.MotionTime(at, candidates[i].encoders) + seconds_per_visit;
  });
}

double TourTime(const std::vector<Candidate>& candidates, const std::vector<int>& order,
                const JointVector& start_encoders, const measurement::HeadSpec& spec) {
  double t = 0.0;
  JointVector at = start_encoders;
  for (int i : order) {
    t += spec.MotionTime(at, candidates[i].encoders);
    at = candidates[i].encoders;
  }
  return t;
}

std::vector<int> OrderVisits(const std::vector<Candidate>& candidates, std::vector<int> chosen,
                             const JointVector& start_encoders, const measurement::HeadSpec& spec) {
  // Nearest neighbour in motion time.
  std::vector<int> order;
  JointVector at = start_encoders;
  while (!chosen.empty()) {
    size_t best = 0;
    double best_t = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < chosen.size(); ++k) {
      const double t = spec.MotionTime(at, candidates[chosen[k]].encoders);
      if (t < best_t) {
        best_t = t;
        best = k;
      }
    }
    order.push_back(chosen[best]);
    at = candidates[chosen[best]].encoders;
    chosen.erase(chosen.begin() + static_cast<long>(best));
  }
  // 2-opt on the open path: reverse segments while the tour gets shorter.
  bool improved = true;
  double best_time = TourTime(candidates, order, start_encoders, spec);
  for (int pass = 0; improved && pass < 20; ++pass) {
    improved = false;
    for (size_t a = 0; a + 1 < order.size(); ++a)
      for (size_t b = a + 1; b < order.size(); ++b) {
        std::vector<int> trial = order;
        std::reverse(trial.begin() + static_cast<long>(a),
                     trial.begin() + static_cast<long>(b) + 1);
        const double t = TourTime(candidates, trial, start_encoders, spec);
        if (t < best_time - 1e-9) {
          best_time = t;
          order = std::move(trial);
          improved = true;
        }
      }
  }
  return order;
}

}  // namespace verge::localization
