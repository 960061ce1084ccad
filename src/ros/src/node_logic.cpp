#include "verge/ros/node_logic.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/navigation.hpp"

namespace verge::ros {

namespace {
void RequireNonNegative(double value, const char* field) {
  if (!std::isfinite(value) || value < 0.0) {
    throw Error(std::string("node options: ") + field + " must be finite and >= 0");
  }
}
}  // namespace

void OdometryIncrementNoise::Validate() const {
  RequireNonNegative(translation_sigma_per_m, "odometry.translation_sigma_per_m");
  RequireNonNegative(yaw_sigma_rad_per_m, "odometry.yaw_sigma_rad_per_m");
  RequireNonNegative(tilt_sigma_rad, "odometry.tilt_sigma_rad");
  RequireNonNegative(height_sigma_m, "odometry.height_sigma_m");
  if (!(min_sigma_translation_m > 0.0) || !(min_sigma_rotation_rad > 0.0)) {
    throw Error("node options: odometry.min_sigma_* must be > 0");
  }
}

Mat6 OdometryIncrementCovariance(const Pose3& previous_T_current,
                                 const OdometryIncrementNoise& noise) {
  const double d = previous_T_current.translation().head<2>().norm();
  const double s_xy = std::max(noise.min_sigma_translation_m, noise.translation_sigma_per_m * d);
  const double s_z = std::max(noise.min_sigma_translation_m, noise.height_sigma_m);
  const double s_tilt = std::max(noise.min_sigma_rotation_rad, noise.tilt_sigma_rad);
  const double s_yaw = std::max(noise.min_sigma_rotation_rad, noise.yaw_sigma_rad_per_m * d);
  Vec6 sigma;
  sigma << s_xy, s_xy, s_z, s_tilt, s_tilt, s_yaw;
  return sigma.cwiseAbs2().asDiagonal();
}

FixStatus ReadFixStatus(const localization::LocalizationSummary& summary) {
  FixStatus s;
  s.status = localization::LocalizationStatusName(summary.status);
  s.usable = summary.usable();
  s.reason = summary.reason;
  s.junctions_used = static_cast<int>(summary.junctions_used.size());
  s.junctions_rejected = static_cast<int>(summary.junctions_rejected.size());
  s.junctions_tried = static_cast<int>(summary.junctions.size());
  s.head_time_s = summary.head_time_s;
  s.compute_time_s = summary.compute_time_s;
  return s;
}

std::string FixStatusJson(const std::string& request, double stamp_s, const FixStatus& status) {
  Json j;
  j["request"] = request;
  j["stamp"] = stamp_s;
  j["status"] = status.status;
  j["usable"] = status.usable;
  j["reason"] = status.reason;
  j["junctions_used"] = status.junctions_used;
  j["junctions_rejected"] = status.junctions_rejected;
  j["junctions_tried"] = status.junctions_tried;
  j["head_time_s"] = status.head_time_s;
  j["compute_time_s"] = status.compute_time_s;
  return j.dump();
}

void NodeLogicOptions::Validate() const {
  odometry.Validate();
  if (!(acquire_sigma_translation_m > 0.0) || !(acquire_sigma_rotation_rad > 0.0)) {
    throw Error("node options: acquire sigmas must be > 0");
  }
  if (!(max_odometry_age_s > 0.0)) throw Error("node options: max_odometry_age_s must be > 0");
}

NodeLogic::NodeLogic(localization::Localizer* localizer, NodeLogicOptions options)
    : localizer_(localizer), options_(std::move(options)) {
  if (localizer_ == nullptr) throw Error("NodeLogic: null localizer");
  options_.Validate();
}

void NodeLogic::OnOdometry(double stamp_s, const Pose3& odom_T_base) {
  std::lock_guard<std::mutex> lock(odom_mutex_);
  has_odom_ = true;
  odom_stamp_s_ = stamp_s;
  odom_T_base_ = odom_T_base;
}

bool NodeLogic::has_odometry() const {
  std::lock_guard<std::mutex> lock(odom_mutex_);
  return has_odom_;
}

bool NodeLogic::map_T_odom(Pose3* map_T_odom) const {
  std::lock_guard<std::mutex> lock(odom_mutex_);
  if (has_map_T_odom_ && map_T_odom != nullptr) *map_T_odom = map_T_odom_;
  return has_map_T_odom_;
}

void NodeLogic::OnInitialPose(double stamp_s, const Pose3& map_T_base,
                              const Mat6& covariance_xyz_rpy) {
  std::lock_guard<std::mutex> fix_lock(fix_mutex_);
  const Mat6 tangent = TangentCovarianceFromXyzRpy(map_T_base, covariance_xyz_rpy);
  localizer_->SetEstimate(map_T_base, tangent);
  std::lock_guard<std::mutex> lock(odom_mutex_);
  if (has_odom_) {
    has_reference_ = true;
    odom_T_base_reference_ = odom_T_base_;
    has_map_T_odom_ = true;
    map_T_odom_ = MapFromOdom(map_T_base, odom_T_base_);
  } else {
    // Without odometry yet the initial pose stands for the first odometry that arrives.
    has_reference_ = false;
  }
  (void)stamp_s;
}

FixOutput NodeLogic::LocalizeNow(double now_s) { return Fix("localize", now_s, false); }
FixOutput NodeLogic::Acquire(double now_s) { return Fix("acquire", now_s, true); }

FixOutput NodeLogic::Fix(const std::string& request, double now_s, bool acquire) {
  std::lock_guard<std::mutex> fix_lock(fix_mutex_);
  FixOutput out;
  out.request = request;
  bool has_odom = false;
  Pose3 odom_T_base = Pose3::Identity();
  {
    std::lock_guard<std::mutex> lock(odom_mutex_);
    has_odom = has_odom_;
    odom_T_base = odom_T_base_;
    out.stamp_s = has_odom_ ? odom_stamp_s_ : now_s;
  }
  localization::LocalizationSummary summary;
  if (!has_odom) {
    summary.status = localization::LocalizationStatus::kLost;
    summary.reason = "no odometry received yet (nav_msgs/Odometry)";
  } else if (now_s - out.stamp_s > options_.max_odometry_age_s) {
    summary.status = localization::LocalizationStatus::kLost;
    summary.reason = "odometry is stale (" + std::to_string(now_s - out.stamp_s) + " s old)";
  } else if (!localizer_->has_estimate()) {
    summary.status = localization::LocalizationStatus::kLost;
    summary.reason = "no estimate: publish /initialpose first";
  } else {
    if (has_reference_) {
      const Pose3 previous_T_current = odom_T_base_reference_.inverse() * odom_T_base;
      localizer_->AddOdometry(previous_T_current,
                              OdometryIncrementCovariance(previous_T_current, options_.odometry));
    }
    has_reference_ = true;
    odom_T_base_reference_ = odom_T_base;
    if (acquire) {
      const Pose3 guess = localizer_->estimate();
      summary = localizer_->Localize(
          guess, localization::DiagonalCovariance(options_.acquire_sigma_translation_m,
                                                  options_.acquire_sigma_rotation_rad));
    } else {
      summary = localizer_->LocalizeTracked();
    }
  }
  out.status = ReadFixStatus(summary);
  if (acquire && out.status.usable) {
    localizer_->SetEstimate(summary.world_T_robot, summary.covariance);
  }
  out.map_T_base = summary.world_T_robot;
  out.covariance_tangent = summary.covariance;
  if (out.status.usable) {
    out.covariance_xyz_rpy = summary.covariance_xyzrpy;
    out.has_map_T_odom = true;
    out.map_T_odom = MapFromOdom(out.map_T_base, odom_T_base);
    std::lock_guard<std::mutex> lock(odom_mutex_);
    has_map_T_odom_ = true;
    map_T_odom_ = out.map_T_odom;
  }
  out.status_json = FixStatusJson(request, out.stamp_s, out.status);
  out.summary = std::move(summary);
  return out;
}

}  // namespace verge::ros
