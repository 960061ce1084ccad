// verge_sim_node: the simulated Euro-Head (verge::simulation::SimulatedHead, rendering the
// CAD model with the scene's imperfections) and a legged robot walking a sequence's stops,
// behind the topics a real robot offers (docs/ros.md):
//   subscribes head/joint_command (sensor_msgs/JointState), head/trigger (std_msgs/Header)
//   publishes  head/joint_states (encoder angles), head/{left,right}/image_raw (mono8) and
//              head/{left,right}/camera_info (the true intrinsics), odom (nav_msgs/Odometry
//              with the sequence's drift, seeded) and TF odom -> base_link, and the ground
//              truth on TF map -> base_link_truth (and ~truth, geometry_msgs/PoseStamped)
//   services   ~next_stop (std_srvs/Trigger): the robot walks to the next stop of the walk
//   parameters ~sequence (walk file; its scene gives the model and the head),
//              ~stops (how many stops to walk, 0 = all), ~encoder_counts, ~rate_hz,
//              ~true_head_calibration (a path: the simulated head's TRUE calibration is
//              written there as a calibrated-head file, with <stem>_left.yaml and
//              <stem>_right.yaml beside it, before the node serves; "" = none).
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Header.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/transform_broadcaster.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <string>

#include "image_convert.hpp"
#include "ros_params.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/localization/sequence.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/simulation/scene.hpp"
#include "verge/simulation/simulated_head.hpp"

namespace {

using namespace verge;  // NOLINT

sensor_msgs::CameraInfo InfoFromIntrinsics(const CameraIntrinsics& c) {
  sensor_msgs::CameraInfo info;
  info.width = static_cast<std::uint32_t>(c.width);
  info.height = static_cast<std::uint32_t>(c.height);
  info.distortion_model = "plumb_bob";
  info.D.assign(c.distortion.begin(), c.distortion.end());
  info.K = {c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0};
  info.R = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
  info.P = {c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0};
  return info;
}

// Writes the scene's true head as a calibrated-head file (docs/measurement.md), the file a
// perfect `verge calibrate` would give; the JSON appears whole (renamed into place), so a
// process waiting for it never reads half of it.
void WriteTrueHeadCalibration(const std::string& path, const simulation::Scene& scene) {
  namespace fs = std::filesystem;
  const fs::path head(path);
  const std::string stem = head.stem().string();
  const std::string left = stem + "_left.yaml", right = stem + "_right.yaml";
  WriteCameraYaml((head.parent_path() / left).string(), scene.truth.left);
  WriteCameraYaml((head.parent_path() / right).string(), scene.truth.right);
  const std::string partial = path + ".partial";
  measurement::WriteHeadCalibration(partial, scene.truth, left, right);
  std::error_code ec;
  fs::rename(partial, head, ec);
  if (ec) throw Error(path + ": cannot write: " + ec.message());
}

class SimNode {
 public:
  SimNode(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh) {
    std::string sequence_path;
    if (!pnh.getParam("sequence", sequence_path)) {
      throw Error("verge_sim_node: parameter ~sequence is required");
    }
    int stops = 0;
    pnh.param("stops", stops, 0);
    pnh.param("encoder_counts", encoder_counts_, false);
    double rate_hz = 20.0;
    pnh.param("rate_hz", rate_hz, rate_hz);
    pnh.param<std::string>("map_frame", map_frame_, "map");
    pnh.param<std::string>("odom_frame", odom_frame_, "odom");
    pnh.param<std::string>("base_frame", base_frame_, "base_link");
    pnh.param<std::string>("truth_frame", truth_frame_, "base_link_truth");
    seq_ = localization::LoadSequence(sequence_path);
    if (stops > 0 && static_cast<size_t>(stops) < seq_.stops.size()) seq_.stops.resize(stops);
    scene_ = simulation::LoadScene(seq_.scene_path);
    cad::ImportOptions import;
    import.unit = scene_.unit;
    model_ = std::make_shared<const cad::Model>(cad::Model::Load(scene_.model_path, import));
    head_ = std::make_unique<simulation::SimulatedHead>(model_, scene_);
    std::string true_head_path;
    pnh.param<std::string>("true_head_calibration", true_head_path, "");
    if (!true_head_path.empty()) {
      WriteTrueHeadCalibration(true_head_path, scene_);
      ROS_INFO("verge_sim_node: true head calibration in %s", true_head_path.c_str());
    }
    rng_.seed(DeriveSeed(seq_.seed, 1001));
    static const char* kJoint[4] = {"pan", "tilt", "verge_left", "verge_right"};
    for (int j = 0; j < 4; ++j) {
      joint_names_[j] = kJoint[j];
      pnh.param(std::string("joint_name_") + kJoint[j], joint_names_[j], joint_names_[j]);
    }
    left_info_ = InfoFromIntrinsics(scene_.truth.left);
    right_info_ = InfoFromIntrinsics(scene_.truth.right);

    joints_pub_ = nh.advertise<sensor_msgs::JointState>("head/joint_states", 10);
    left_pub_ = nh.advertise<sensor_msgs::Image>("head/left/image_raw", 2);
    right_pub_ = nh.advertise<sensor_msgs::Image>("head/right/image_raw", 2);
    left_info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("head/left/camera_info", 2);
    right_info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("head/right/camera_info", 2);
    odom_pub_ = nh.advertise<nav_msgs::Odometry>("odom", 10);
    truth_pub_ = pnh.advertise<geometry_msgs::PoseStamped>("truth", 10, true);
    command_sub_ = nh.subscribe("head/joint_command", 10, &SimNode::OnCommand, this);
    // Queue of one: triggers re-sent while a frame renders are answered by that frame.
    trigger_sub_ = nh.subscribe("head/trigger", 1, &SimNode::OnTrigger, this);
    next_srv_ = pnh.advertiseService("next_stop", &SimNode::OnNextStop, this);
    timer_ = nh.createTimer(::ros::Duration(1.0 / rate_hz), &SimNode::OnTimer, this);
    ROS_INFO("verge_sim_node: %zu stops of %s", seq_.stops.size(), sequence_path.c_str());
  }

 private:
  // The odometry increment between two true poses with the sequence's drift (seeded).
  Pose3 NoisyIncrement(const Pose3& previous, const Pose3& current) {
    const Pose3 truth = previous.inverse() * current;
    const double d = truth.translation().head<2>().norm();
    const localization::OdometryNoise& n = seq_.odometry;
    Vec6 e;
    e << n.translation_sigma_per_m * d * StandardNormal(rng_),
        n.translation_sigma_per_m * d * StandardNormal(rng_),
        n.height_sigma_m * StandardNormal(rng_), n.tilt_sigma_rad * StandardNormal(rng_),
        n.tilt_sigma_rad * StandardNormal(rng_), n.yaw_sigma_rad_per_m * d * StandardNormal(rng_);
    Pose3 noisy = truth;
    noisy.translation() += e.head<3>();
    noisy.linear() = truth.linear() * ExpSO3(e.tail<3>());
    return noisy;
  }

  bool OnNextStop(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    if (next_ >= seq_.stops.size()) {
      res.success = false;
      res.message = "walk finished";
      return true;
    }
    const Pose3 truth = seq_.stops[next_].world_T_robot;
    if (next_ == 0) {
      odom_T_base_ = Pose3::Identity();
    } else {
      odom_T_base_ = odom_T_base_ * NoisyIncrement(world_T_robot_, truth);
    }
    world_T_robot_ = truth;
    head_->SetRobotPose(truth);
    res.success = true;
    res.message = "stop " + std::to_string(next_) + " " + FormatPose(truth);
    ++next_;
    stamp_ = ::ros::Time::now();
    Publish(stamp_);
    return true;
  }

  void Publish(const ::ros::Time& stamp) {
    if (next_ == 0) return;  // not on the walk yet
    nav_msgs::Odometry odom;
    odom.header.stamp = stamp;
    odom.header.frame_id = odom_frame_;
    odom.child_frame_id = base_frame_;
    odom.pose.pose = verge::ros::MsgFromPose(odom_T_base_);
    odom_pub_.publish(odom);
    geometry_msgs::TransformStamped t;
    t.header.stamp = stamp;
    t.header.frame_id = odom_frame_;
    t.child_frame_id = base_frame_;
    t.transform = verge::ros::TransformFromPose(odom_T_base_);
    tf_.sendTransform(t);
    t.header.frame_id = map_frame_;
    t.child_frame_id = truth_frame_;
    t.transform = verge::ros::TransformFromPose(world_T_robot_);
    tf_.sendTransform(t);
    geometry_msgs::PoseStamped truth;
    truth.header.stamp = stamp;
    truth.header.frame_id = map_frame_;
    truth.pose = verge::ros::MsgFromPose(world_T_robot_);
    truth_pub_.publish(truth);
  }

  void OnTimer(const ::ros::TimerEvent&) {
    Publish(::ros::Time::now());
    PublishJoints();
  }

  void PublishJoints() {
    const measurement::JointVector q = head_->ReadEncoders();
    sensor_msgs::JointState js;
    js.header.stamp = ::ros::Time::now();
    for (int j = 0; j < 4; ++j) {
      js.name.push_back(joint_names_[j]);
      js.position.push_back(encoder_counts_ ? std::round(q[j] / scene_.spec.resolution_rad[j])
                                            : q[j]);
    }
    joints_pub_.publish(js);
  }

  void OnCommand(const sensor_msgs::JointState::ConstPtr& msg) {
    measurement::JointVector target = head_->ReadEncoders();
    for (int j = 0; j < 4; ++j) {
      for (size_t k = 0; k < msg->name.size() && k < msg->position.size(); ++k) {
        if (msg->name[k] == joint_names_[j]) {
          target[j] =
              encoder_counts_ ? msg->position[k] * scene_.spec.resolution_rad[j] : msg->position[k];
        }
      }
    }
    const measurement::HeadStatus s = head_->MoveTo(target);
    if (s != measurement::HeadStatus::kOk) {
      ROS_WARN("verge_sim_node: move refused: %s", measurement::HeadStatusName(s));
    }
    PublishJoints();
  }

  void OnTrigger(const std_msgs::Header::ConstPtr& trigger) {
    // A trigger sent before the last frame was published is answered by that frame.
    if (trigger->stamp <= last_frame_stamp_) return;
    measurement::StereoFrame frame;
    const measurement::HeadStatus s = head_->Grab(&frame);
    if (s != measurement::HeadStatus::kOk) {
      ROS_WARN("verge_sim_node: grab failed: %s", measurement::HeadStatusName(s));
      return;
    }
    const ::ros::Time stamp = ::ros::Time::now();
    last_frame_stamp_ = stamp;
    sensor_msgs::Image left, right;
    verge::ros::GreyToImage(frame.left, &left);
    verge::ros::GreyToImage(frame.right, &right);
    left.header.stamp = right.header.stamp = stamp;
    left.header.frame_id = "head_left_optical";
    right.header.frame_id = "head_right_optical";
    sensor_msgs::CameraInfo li = left_info_, ri = right_info_;
    li.header = left.header;
    ri.header = right.header;
    left_info_pub_.publish(li);
    right_info_pub_.publish(ri);
    left_pub_.publish(left);
    right_pub_.publish(right);
  }

  localization::Sequence seq_;
  simulation::Scene scene_;
  std::shared_ptr<const cad::Model> model_;
  std::unique_ptr<simulation::SimulatedHead> head_;
  Rng rng_;
  bool encoder_counts_ = false;
  std::string map_frame_, odom_frame_, base_frame_, truth_frame_;
  std::string joint_names_[4];
  sensor_msgs::CameraInfo left_info_, right_info_;
  size_t next_ = 0;
  Pose3 world_T_robot_ = Pose3::Identity();
  Pose3 odom_T_base_ = Pose3::Identity();
  ::ros::Time stamp_;
  ::ros::Time last_frame_stamp_;
  ::ros::Publisher joints_pub_, left_pub_, right_pub_, left_info_pub_, right_info_pub_, odom_pub_,
      truth_pub_;
  ::ros::Subscriber command_sub_, trigger_sub_;
  ::ros::ServiceServer next_srv_;
  ::ros::Timer timer_;
  tf2_ros::TransformBroadcaster tf_;
};

}  // namespace

int main(int argc, char** argv) {
  ::ros::init(argc, argv, "verge_sim_node");
  ::ros::NodeHandle nh, pnh("~");
  try {
    SimNode node(nh, pnh);
    ::ros::spin();  // one thread: the head executes one command at a time
  } catch (const std::exception& e) {
    ROS_FATAL("verge_sim_node: %s", e.what());
    return 1;
  }
  return 0;
}
