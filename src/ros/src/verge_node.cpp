// verge_node: the localiser in a ROS 1 navigation stack (docs/ros.md).
//   publishes  ~pose   geometry_msgs/PoseWithCovarianceStamped (frame map, xyz_rpy covariance)
//              ~status std_msgs/String (one JSON object per fix: status, usable, reason, ...)
//              TF map -> odom (REP-105), re-sent at ~tf_rate_hz
//   subscribes odom (nav_msgs/Odometry), /initialpose (geometry_msgs/PoseWithCovarianceStamped)
//              and the head's topics (RosHeadDriver)
//   services   ~localize, ~acquire (std_srvs/Trigger; success = usable fix, message = status JSON)
//   parameters ~robot (robot file, or a scene file read as one: model, head spec, nominal
//              head, docs/formats.md), ~model (CAD file, overrides the robot file's),
//              ~head_calibration (nominal | a head.json from `verge calibrate`),
//              ~method (verging | photogrammetry), ~max_junctions, ~max_attempts,
//              ~plan (d-optimal | per-second: LocalizerOptions::plan),
//              ~lost_sigma_translation_m, ~lost_sigma_rotation_rad, ~lost_sigma_tilt_rad,
//              ~recover_in_place (recovery),
//              ~check_lines (CoarseOptions::check_lines), frames, odometry noise,
//              ~head/* (RosHeadDriver).
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <std_msgs/String.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/transform_broadcaster.h>

#include <memory>
#include <string>

#include "ros_params.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/navigation.hpp"
#include "verge/localization/head_measurers.hpp"
#include "verge/localization/robot_config.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/ros/node_logic.hpp"
#include "verge/ros/ros_head_driver.hpp"

namespace {

using namespace verge;  // NOLINT
using verge::ros::NodeLogic;

class VergeNode {
 public:
  VergeNode(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh) : nh_(nh), pnh_(pnh) {
    std::string robot_path, model_path, head_calibration, method;
    if (!pnh.getParam("robot", robot_path)) throw Error("verge_node: parameter ~robot is required");
    pnh.param<std::string>("model", model_path, "");
    pnh.param<std::string>("head_calibration", head_calibration, "nominal");
    pnh.param<std::string>("method", method, "verging");
    if (head_calibration == "truth") {
      throw Error(
          "verge_node: ~head_calibration: \"truth\" is the simulator's; give nominal or "
          "a head.json (verge calibrate, or verge_sim_node's ~true_head_calibration)");
    }
    pnh.param<std::string>("map_frame", map_frame_, "map");
    pnh.param<std::string>("odom_frame", odom_frame_, "odom");
    pnh.param<std::string>("base_frame", base_frame_, "base_link");
    pnh.param("tf_rate_hz", tf_rate_hz_, 20.0);
    pnh.param("transform_tolerance_s", transform_tolerance_s_, 0.1);
    int max_junctions = 12, max_attempts = 36;
    pnh.param("max_junctions", max_junctions, max_junctions);
    pnh.param("max_attempts", max_attempts, max_attempts);
    std::string plan;
    pnh.param<std::string>("plan", plan, "d-optimal");
    double lost_sigma_translation_m = 0.0, lost_sigma_rotation_rad = 0.0;
    pnh.param("lost_sigma_translation_m", lost_sigma_translation_m, lost_sigma_translation_m);
    pnh.param("lost_sigma_rotation_rad", lost_sigma_rotation_rad, lost_sigma_rotation_rad);
    localization::LocalizerOptions recovery_defaults;
    double lost_sigma_tilt_rad = recovery_defaults.lost_sigma_tilt_rad;
    pnh.param("lost_sigma_tilt_rad", lost_sigma_tilt_rad, lost_sigma_tilt_rad);
    bool recover_in_place = recovery_defaults.recover_in_place;
    pnh.param("recover_in_place", recover_in_place, recover_in_place);
    bool check_lines = false;
    pnh.param("check_lines", check_lines, check_lines);
    verge::ros::NodeLogicOptions lo;
    pnh.param("odometry/translation_sigma_per_m", lo.odometry.translation_sigma_per_m,
              lo.odometry.translation_sigma_per_m);
    pnh.param("odometry/yaw_sigma_rad_per_m", lo.odometry.yaw_sigma_rad_per_m,
              lo.odometry.yaw_sigma_rad_per_m);
    pnh.param("odometry/tilt_sigma_rad", lo.odometry.tilt_sigma_rad, lo.odometry.tilt_sigma_rad);
    pnh.param("odometry/height_sigma_m", lo.odometry.height_sigma_m, lo.odometry.height_sigma_m);
    pnh.param("acquire_sigma_translation_m", lo.acquire_sigma_translation_m,
              lo.acquire_sigma_translation_m);
    pnh.param("acquire_sigma_rotation_rad", lo.acquire_sigma_rotation_rad,
              lo.acquire_sigma_rotation_rad);
    pnh.param("max_odometry_age_s", lo.max_odometry_age_s, lo.max_odometry_age_s);

    const localization::RobotConfig robot = localization::LoadRobotConfig(robot_path);
    if (model_path.empty()) model_path = robot.model_path;
    cad::ImportOptions import;
    import.unit = robot.unit;
    ROS_INFO("verge_node: loading %s", model_path.c_str());
    model_ = std::make_shared<const cad::Model>(cad::Model::Load(model_path, import));
    const measurement::HeadCalibration believed =
        head_calibration == "nominal" ? robot.nominal
                                      : measurement::ReadHeadCalibration(head_calibration);
    head_ = std::make_unique<verge::ros::RosHeadDriver>(nh_, robot.spec,
                                                        verge::ros::ReadHeadDriverOptions(pnh));
    localization::LocalizerOptions options;
    options.max_junctions = max_junctions;
    options.max_attempts = max_attempts;
    options.plan = localization::ParseVisitPlan(plan);
    options.lost_sigma_translation_m = lost_sigma_translation_m;
    options.lost_sigma_rotation_rad = lost_sigma_rotation_rad;
    options.lost_sigma_tilt_rad = lost_sigma_tilt_rad;
    options.recover_in_place = recover_in_place;
    options.coarse.check_lines = check_lines;
    options.selection.centring_sigma_px = robot.centring_noise_px;
    options.logger.sink = [](LogLevel level, const std::string& m) {
      if (level >= LogLevel::kWarning) ROS_WARN("verge: %s", m.c_str());
    };
    localization::HeadMeasurerOptions mo;
    mo.centring_sigma_px = robot.centring_noise_px;
    localizer_ = localization::MakeLocalizer(model_, *head_, believed, options,
                                             localization::ParseMethod(method), mo);
    logic_ = std::make_unique<NodeLogic>(localizer_.get(), lo);

    pose_pub_ = pnh.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10, true);
    status_pub_ = pnh.advertise<std_msgs::String>("status", 10, true);
    odom_sub_ = nh.subscribe("odom", 50, &VergeNode::OnOdometry, this);
    initial_sub_ = nh.subscribe("initialpose", 5, &VergeNode::OnInitialPose, this);
    localize_srv_ = pnh.advertiseService("localize", &VergeNode::OnLocalize, this);
    acquire_srv_ = pnh.advertiseService("acquire", &VergeNode::OnAcquire, this);
    tf_timer_ = nh.createTimer(::ros::Duration(1.0 / tf_rate_hz_), &VergeNode::OnTfTimer, this);
    ROS_INFO("verge_node: %zu junctions; waiting for the head", model_->junctions().size());
    if (!head_->WaitForHead(10.0)) ROS_WARN("verge_node: no joint states from the head yet");
  }

 private:
  void OnOdometry(const nav_msgs::Odometry::ConstPtr& msg) {
    logic_->OnOdometry(msg->header.stamp.toSec(), verge::ros::PoseFromMsg(msg->pose.pose));
  }

  void OnInitialPose(const geometry_msgs::PoseWithCovarianceStamped::ConstPtr& msg) {
    if (!msg->header.frame_id.empty() && msg->header.frame_id != map_frame_) {
      ROS_WARN("verge_node: /initialpose in frame '%s', expected '%s': ignored",
               msg->header.frame_id.c_str(), map_frame_.c_str());
      return;
    }
    std::array<double, 36> cov{};
    std::copy(msg->pose.covariance.begin(), msg->pose.covariance.end(), cov.begin());
    try {
      logic_->OnInitialPose(msg->header.stamp.toSec(), verge::ros::PoseFromMsg(msg->pose.pose),
                            verge::FromPoseWithCovarianceArray(cov));
      ROS_INFO("verge_node: initial pose set");
    } catch (const std::exception& e) {
      ROS_WARN("verge_node: /initialpose refused: %s", e.what());
    }
  }

  bool OnLocalize(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    Publish(logic_->LocalizeNow(::ros::Time::now().toSec()), &res);
    return true;
  }
  bool OnAcquire(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    Publish(logic_->Acquire(::ros::Time::now().toSec()), &res);
    return true;
  }

  void Publish(const verge::ros::FixOutput& fix, std_srvs::Trigger::Response* res) {
    res->success = fix.status.usable;
    res->message = fix.status_json;
    std_msgs::String status;
    status.data = fix.status_json;
    status_pub_.publish(status);
    ROS_INFO("verge_node: %s %s %s", fix.request.c_str(), fix.status.status.c_str(),
             fix.status.reason.c_str());
    if (!fix.status.usable) return;
    geometry_msgs::PoseWithCovarianceStamped pose;
    pose.header.stamp = ::ros::Time(fix.stamp_s);
    pose.header.frame_id = map_frame_;
    pose.pose.pose = verge::ros::MsgFromPose(fix.map_T_base);
    const std::array<double, 36> cov = verge::ToPoseWithCovarianceArray(fix.covariance_xyz_rpy);
    std::copy(cov.begin(), cov.end(), pose.pose.covariance.begin());
    pose_pub_.publish(pose);
    SendTf();
  }

  void SendTf() {
    Pose3 map_T_odom;
    if (!logic_->map_T_odom(&map_T_odom)) return;
    geometry_msgs::TransformStamped t;
    // Post-dated as AMCL does, so that lookups at the latest odometry succeed.
    t.header.stamp = ::ros::Time::now() + ::ros::Duration(transform_tolerance_s_);
    t.header.frame_id = map_frame_;
    t.child_frame_id = odom_frame_;
    t.transform = verge::ros::TransformFromPose(map_T_odom);
    tf_.sendTransform(t);
  }

  void OnTfTimer(const ::ros::TimerEvent&) { SendTf(); }

  ::ros::NodeHandle nh_, pnh_;
  std::string map_frame_, odom_frame_, base_frame_;
  double tf_rate_hz_ = 20.0, transform_tolerance_s_ = 0.1;
  std::shared_ptr<const cad::Model> model_;
  std::unique_ptr<verge::ros::RosHeadDriver> head_;
  std::unique_ptr<localization::Localizer> localizer_;
  std::unique_ptr<NodeLogic> logic_;
  ::ros::Publisher pose_pub_, status_pub_;
  ::ros::Subscriber odom_sub_, initial_sub_;
  ::ros::ServiceServer localize_srv_, acquire_srv_;
  ::ros::Timer tf_timer_;
  tf2_ros::TransformBroadcaster tf_;
};

}  // namespace

int main(int argc, char** argv) {
  ::ros::init(argc, argv, "verge_node");
  ::ros::NodeHandle nh, pnh("~");
  try {
    VergeNode node(nh, pnh);
    // Two threads: a fix (a service call) blocks one while odometry, /initialpose and the TF
    // timer run on the other; the head driver has its own queue.
    ::ros::AsyncSpinner spinner(2);
    spinner.start();
    ::ros::waitForShutdown();
  } catch (const std::exception& e) {
    ROS_FATAL("verge_node: %s", e.what());
    return 1;
  }
  return 0;
}
