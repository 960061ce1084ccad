#include "verge/localization/sequence.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"

namespace verge::localization {

void OdometryNoise::Validate() const {
  VERGE_THROW_IF(!(translation_sigma_per_m >= 0) || !(yaw_sigma_rad_per_m >= 0) ||
                     !(tilt_sigma_rad >= 0) || !(height_sigma_m >= 0),
                 "odometry noise sigmas must be >= 0");
}

void Sequence::Validate() const {
  const std::string where = source.empty() ? "sequence" : source;
  VERGE_THROW_IF(stops.empty(), where << ": no stops");
  VERGE_THROW_IF(head_calibration != "truth" && head_calibration != "nominal" &&
                     !std::filesystem::is_regular_file(head_calibration),
                 where << ": head_calibration must be truth, nominal or a calibrated head file "
                          "(verge calibrate --out), got '"
                       << head_calibration << "' (no such file)");
  VERGE_THROW_IF(!(initial_sigma_translation_m > 0) || !(initial_sigma_rotation_rad > 0),
                 where << ": initial_guess sigmas must be positive");
  VERGE_THROW_IF(max_junctions < 4, where << ": max_junctions must be >= 4");
  for (size_t i = 1; i < stops.size(); ++i)
    VERGE_THROW_IF(!(stops[i].timestamp_s > stops[i - 1].timestamp_s),
                   where << ": /stops/" << i << "/t must increase");
  odometry.Validate();
}

Sequence LoadSequence(const std::string& path) {
  const Json json = ReadJsonFile(path);
  JsonReader r(json, path);
  r.RejectUnknownKeys({"comment", "scene", "method", "head_calibration", "seed", "odometry",
                       "initial_guess", "max_junctions", "stops"});
  Sequence s;
  s.source = path;
  s.scene_path = ResolveRelativePath(r.String("scene"), path);
  const std::string method = r.String("method", MethodName(s.method));
  try {
    s.method = ParseMethod(method);
  } catch (const Error&) {
    throw Error(path, "method must be verging or photogrammetry, got '" + method + "'");
  }
  s.head_calibration = r.String("head_calibration", s.head_calibration);
  if (s.head_calibration != "truth" && s.head_calibration != "nominal") {
    s.head_calibration = ResolveRelativePath(s.head_calibration, path);
  }
  s.seed = static_cast<std::uint64_t>(r.Integer("seed", 1));
  s.max_junctions = r.Integer("max_junctions", s.max_junctions);
  if (r.Has("odometry")) {
    const JsonReader o = r.Object("odometry");
    o.RejectUnknownKeys(
        {"translation_sigma_per_m", "yaw_sigma_deg_per_m", "tilt_sigma_deg", "height_sigma_m"});
    s.odometry.translation_sigma_per_m =
        o.Number("translation_sigma_per_m", s.odometry.translation_sigma_per_m);
    s.odometry.yaw_sigma_rad_per_m =
        DegToRad(o.Number("yaw_sigma_deg_per_m", RadToDeg(s.odometry.yaw_sigma_rad_per_m)));
    s.odometry.tilt_sigma_rad =
        DegToRad(o.Number("tilt_sigma_deg", RadToDeg(s.odometry.tilt_sigma_rad)));
    s.odometry.height_sigma_m = o.Number("height_sigma_m", s.odometry.height_sigma_m);
  }
  if (r.Has("initial_guess")) {
    const JsonReader g = r.Object("initial_guess");
    g.RejectUnknownKeys(
        {"error_xyz", "error_rpy_deg", "sigma_translation_m", "sigma_rotation_deg"});
    const Vec3 xyz = g.Vector3("error_xyz", Vec3::Zero());
    const Vec3 rpy = g.Vector3("error_rpy_deg", Vec3::Zero());
    s.initial_guess_error << xyz, DegToRad(rpy.x()), DegToRad(rpy.y()), DegToRad(rpy.z());
    s.initial_sigma_translation_m = g.Number("sigma_translation_m", s.initial_sigma_translation_m);
    s.initial_sigma_rotation_rad =
        DegToRad(g.Number("sigma_rotation_deg", RadToDeg(s.initial_sigma_rotation_rad)));
  }
  const Json& stops = r.Array("stops");
  for (size_t i = 0; i < stops.size(); ++i) {
    const JsonReader st(stops[i], path, "/stops/" + std::to_string(i));
    st.RejectUnknownKeys({"t", "pose", "carried"});
    WalkStop w;
    w.timestamp_s = st.Number("t");
    w.world_T_robot = st.Pose("pose");
    w.carried = st.Bool("carried", false);
    s.stops.push_back(w);
  }
  s.Validate();
  return s;
}

std::string TumLine(double timestamp_s, const Pose3& pose) {
  const Eigen::Quaterniond q(pose.linear());
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%.6f %.6f %.6f %.6f %.9f %.9f %.9f %.9f", timestamp_s,
                pose.translation().x(), pose.translation().y(), pose.translation().z(), q.x(),
                q.y(), q.z(), q.w());
  return buf;
}

std::string WalkSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << stops.size() << " stops: " << ok << " OK, " << degraded << " DEGRADED, " << lost
     << " LOST, " << rejected << " REJECTED; RMS " << rms_translation_m * 1e3 << " mm, "
     << RadToDeg(rms_rotation_rad) * 1e3 << " mdeg; RMS/predicted "
     << (predicted_translation_m > 0 ? rms_translation_m / predicted_translation_m : 0.0)
     << " (t), " << (predicted_rotation_rad > 0 ? rms_rotation_rad / predicted_rotation_rad : 0.0)
     << " (r); mean NEES " << mean_nees << " (6 expected); head " << head_time_s
     << " s (motion bound " << motion_bound_s << " s), compute " << compute_time_s << " s";
  return os.str();
}

WalkSummary RunWalk(const Sequence& sequence, Localizer& localizer,
                    const std::function<void(const Pose3&)>& set_robot_pose,
                    const ProgressCallback& progress, const Logger& logger) {
  sequence.Validate();
  Rng rng(DeriveSeed(sequence.seed, 1001));
  WalkSummary out;
  double sum_t2 = 0, sum_r2 = 0, sum_pt2 = 0, sum_pr2 = 0, sum_nees = 0;
  int usable = 0;
  for (size_t k = 0; k < sequence.stops.size(); ++k) {
    const WalkStop& stop = sequence.stops[k];
    StopResult res;
    res.truth = stop;
    if (k == 0) {
      localizer.SetEstimate(PoseFromTangent(stop.world_T_robot, sequence.initial_guess_error),
                            DiagonalCovariance(sequence.initial_sigma_translation_m,
                                               sequence.initial_sigma_rotation_rad));
    } else {
      // Odometry: the true motion in the robot frame, with drift proportional to the
      // distance walked, applied on the right (in the frame of the new stop).
      // A carried robot's odometry saw nothing: no motion, the noise of standing still.
      const Pose3 delta = stop.carried
                              ? Pose3::Identity()
                              : sequence.stops[k - 1].world_T_robot.inverse() * stop.world_T_robot;
      const double d = delta.translation().head<2>().norm();
      const OdometryNoise& o = sequence.odometry;
      Vec6 sig;
      sig << o.translation_sigma_per_m * d, o.translation_sigma_per_m * d, o.height_sigma_m,
          o.tilt_sigma_rad, o.tilt_sigma_rad, o.yaw_sigma_rad_per_m * d;
      for (int i = 0; i < 6; ++i) sig[i] = std::max(sig[i], 1e-6);
      Vec6 n;
      for (int i = 0; i < 6; ++i) n[i] = sig[i] * StandardNormal(rng);
      Pose3 noisy = delta;
      noisy.translation() += n.head<3>();
      noisy.linear() = delta.linear() * ExpSO3(n.tail<3>());
      const Mat6 Q = sig.array().square().matrix().asDiagonal();
      localizer.AddOdometry(noisy, Q);
    }
    // The localiser's tracked estimate: the first guess, or the last usable fix (dead
    // reckoning past the others) composed with the odometry.
    res.guess = localizer.estimate();
    res.guess_covariance = localizer.estimate_covariance();
    if (set_robot_pose) set_robot_pose(stop.world_T_robot);
    res.fix = localizer.LocalizeTracked();
    res.error = PoseDifference(res.fix.world_T_robot, stop.world_T_robot);
    res.error_tangent = TangentBetween(stop.world_T_robot, res.fix.world_T_robot);
    out.head_time_s += res.fix.head_time_s;
    out.motion_bound_s += res.fix.motion_bound_s;
    out.compute_time_s += res.fix.compute_time_s;
    switch (res.fix.status) {
      case LocalizationStatus::kOk:
        ++out.ok;
        break;
      case LocalizationStatus::kDegraded:
        ++out.degraded;
        break;
      case LocalizationStatus::kLost:
        ++out.lost;
        break;
      case LocalizationStatus::kRejected:
        ++out.rejected;
        break;
    }
    if (res.fix.usable()) {
      const Mat6& P = res.fix.covariance;
      res.nees = res.error_tangent.dot(P.ldlt().solve(res.error_tangent));
      sum_t2 += res.error.translation_m * res.error.translation_m;
      sum_r2 += res.error.rotation_rad * res.error.rotation_rad;
      sum_pt2 += P.topLeftCorner<3, 3>().trace();
      sum_pr2 += P.bottomRightCorner<3, 3>().trace();
      sum_nees += res.nees;
      ++usable;
    }
    logger.Info("stop " + std::to_string(k) + ": " + res.fix.BriefReport());
    out.stops.push_back(std::move(res));
    if (progress) progress(k + 1, sequence.stops.size(), "walk");
  }
  if (usable > 0) {
    out.rms_translation_m = std::sqrt(sum_t2 / usable);
    out.rms_rotation_rad = std::sqrt(sum_r2 / usable);
    out.predicted_translation_m = std::sqrt(sum_pt2 / usable);
    out.predicted_rotation_rad = std::sqrt(sum_pr2 / usable);
    out.mean_nees = sum_nees / usable;
  }
  return out;
}

}  // namespace verge::localization
