// The middleware-free logic of verge's localisation node: what a ROS 1 node (verge_node)
// and a ROS 2 node share. No ROS type appears here; the node converts messages to these
// structs and back.
//
// Frames (REP-105): the CAD frame is `map`, the robot body `base_link`, the odometry frame
// `odom`. A fix gives map_T_base_link; the node publishes it with its covariance and the
// correction map_T_odom = map_T_base_link * odom_T_base_link^-1, where odom_T_base_link is
// the odometry at the instant of the fix (the robot stands still while the head measures).
//
// Covariances: the fix's tangent covariance (verge's solvers) and the xyz_rpy covariance
// PoseWithCovariance carries (robot_localization, AMCL, RViz's /initialpose) are different
// matrices; verge/common/tangent.hpp defines both and converts between them.
// Thread safety: NodeLogic is safe to call from several threads (odometry callbacks while
// a fix runs); fixes are serialised.
#pragma once

#include <array>
#include <deque>
#include <memory>
#include <mutex>
#include <string>

#include "verge/common/geometry.hpp"
#include "verge/localization/localizer.hpp"

namespace verge::ros {

// Odometry drift model for the increment between two fixes (1 sigma), as
// localization::OdometryNoise: horizontal translation and yaw grow with the distance walked;
// roll, pitch and height have a fixed sigma per increment.
struct OdometryIncrementNoise {
  double translation_sigma_per_m = 0.03;
  double yaw_sigma_rad_per_m = 0.035;
  double tilt_sigma_rad = 0.0017;
  double height_sigma_m = 0.005;
  double min_sigma_translation_m = 1e-4;  // floor, so a zero increment stays invertible
  double min_sigma_rotation_rad = 1e-4;
  void Validate() const;  // throws verge::Error naming the field
};
// The covariance of an odometry increment previous_T_current in the layout
// localization::ComposeOdometry takes (dt in the previous frame, dtheta on the right).
Mat6 OdometryIncrementCovariance(const Pose3& previous_T_current,
                                 const OdometryIncrementNoise& noise);

// What a fix says, in one place: the status name, whether the pose is usable, the reason,
// and the junction counts. Every reading of localiser status values goes through here.
struct FixStatus {
  std::string status;  // "OK", "DEGRADED", "LOST", "REJECTED"
  bool usable = false;
  std::string reason;
  int junctions_used = 0;
  int junctions_rejected = 0;
  int junctions_tried = 0;
  double head_time_s = 0.0;
  double compute_time_s = 0.0;
};
FixStatus ReadFixStatus(const localization::LocalizationSummary& summary);
// One-line JSON of a fix status for the status topic: {"request":..,"status":..,"usable":..,
// "reason":..,"stamp":..,"junctions_used":..,...}.
std::string FixStatusJson(const std::string& request, double stamp_s, const FixStatus& status);

struct FixOutput {
  std::string request;   // "localize" or "acquire"
  double stamp_s = 0.0;  // time of the odometry the fix belongs to
  FixStatus status;
  Pose3 map_T_base = Pose3::Identity();
  Mat6 covariance_tangent = Mat6::Identity();
  Mat6 covariance_xyz_rpy = Mat6::Identity();  // for PoseWithCovariance
  bool has_map_T_odom = false;                 // a usable fix with odometry: publish map->odom
  Pose3 map_T_odom = Pose3::Identity();
  std::string status_json;
  localization::LocalizationSummary summary;
};

struct NodeLogicOptions {
  OdometryIncrementNoise odometry;
  // "acquire": a fix from the current estimate with this (wide) uncertainty, so the
  // localiser's coarse stage searches around it.
  double acquire_sigma_translation_m = 0.3;
  double acquire_sigma_rotation_rad = 0.1745;
  // Odometry older than this at a fix is stale (the fix is refused with a reason).
  double max_odometry_age_s = 1.0;
  void Validate() const;
};

class NodeLogic {
 public:
  // `localizer` must outlive the NodeLogic. Throws verge::Error on null or bad options.
  NodeLogic(localization::Localizer* localizer, NodeLogicOptions options = {});

  // Odometry: odom_T_base at stamp_s (seconds, any clock shared with the other calls).
  void OnOdometry(double stamp_s, const Pose3& odom_T_base);
  // /initialpose (RViz's 2D pose estimate): map_T_base with its PoseWithCovariance
  // covariance (xyz_rpy layout). Starts or resets the tracked estimate; map->odom follows
  // from it and the latest odometry.
  void OnInitialPose(double stamp_s, const Pose3& map_T_base, const Mat6& covariance_xyz_rpy);
  // "localise now": adds the odometry since the last fix or initial pose and fixes from the
  // tracked estimate. `now_s` judges the odometry's age.
  FixOutput LocalizeNow(double now_s);
  // "acquire": a fix from the tracked estimate (or the initial pose) with the wide
  // acquisition uncertainty; a usable result resets the tracked estimate.
  FixOutput Acquire(double now_s);

  // The latest map->odom correction (false before the first initial pose or usable fix).
  bool map_T_odom(Pose3* map_T_odom) const;
  bool has_odometry() const;

 private:
  FixOutput Fix(const std::string& request, double now_s, bool acquire);
  localization::Localizer* localizer_;
  NodeLogicOptions options_;
  mutable std::mutex odom_mutex_;  // guards the odometry and map_T_odom
  bool has_odom_ = false;
  double odom_stamp_s_ = 0.0;
  Pose3 odom_T_base_ = Pose3::Identity();
  bool has_map_T_odom_ = false;
  Pose3 map_T_odom_ = Pose3::Identity();
  std::mutex fix_mutex_;  // serialises fixes and estimate changes
  bool has_reference_ = false;
  Pose3 odom_T_base_reference_ = Pose3::Identity();  // odometry at the last estimate update
};

}  // namespace verge::ros
