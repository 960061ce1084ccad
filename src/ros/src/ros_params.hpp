// Parameter and message helpers shared by verge_node and verge_sim_node. Internal.
#pragma once

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/Transform.h>
#include <ros/ros.h>

#include <string>

#include "verge/common/geometry.hpp"
#include "verge/ros/ros_head_driver.hpp"

namespace verge::ros {

inline Pose3 PoseFromMsg(const geometry_msgs::Pose& p) {
  const Eigen::Quaterniond q(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z);
  return PoseFromTranslationQuaternion(Vec3(p.position.x, p.position.y, p.position.z),
                                       q.normalized());
}

inline geometry_msgs::Pose MsgFromPose(const Pose3& pose) {
  geometry_msgs::Pose p;
  p.position.x = pose.translation().x();
  p.position.y = pose.translation().y();
  p.position.z = pose.translation().z();
  const Eigen::Quaterniond q(pose.linear());
  p.orientation.w = q.w();
  p.orientation.x = q.x();
  p.orientation.y = q.y();
  p.orientation.z = q.z();
  return p;
}

inline geometry_msgs::Transform TransformFromPose(const Pose3& pose) {
  const geometry_msgs::Pose p = MsgFromPose(pose);
  geometry_msgs::Transform t;
  t.translation.x = p.position.x;
  t.translation.y = p.position.y;
  t.translation.z = p.position.z;
  t.rotation = p.orientation;
  return t;
}

// The head driver's topics and timeouts from ~head/* parameters (defaults: RosHeadDriverOptions).
inline RosHeadDriverOptions ReadHeadDriverOptions(const ::ros::NodeHandle& pnh) {
  RosHeadDriverOptions o;
  pnh.param("head/joint_states_topic", o.joint_states_topic, o.joint_states_topic);
  pnh.param("head/joint_command_topic", o.joint_command_topic, o.joint_command_topic);
  pnh.param("head/left_image_topic", o.left_image_topic, o.left_image_topic);
  pnh.param("head/left_info_topic", o.left_info_topic, o.left_info_topic);
  pnh.param("head/right_image_topic", o.right_image_topic, o.right_image_topic);
  pnh.param("head/right_info_topic", o.right_info_topic, o.right_info_topic);
  pnh.param("head/trigger_topic", o.trigger_topic, o.trigger_topic);
  pnh.param("head/encoder_counts", o.encoder_counts, o.encoder_counts);
  pnh.param("head/move_timeout_s", o.move_timeout_s, o.move_timeout_s);
  pnh.param("head/frame_timeout_s", o.frame_timeout_s, o.frame_timeout_s);
  pnh.param("head/sync_slop_s", o.sync_slop_s, o.sync_slop_s);
  static const char* kJoint[4] = {"pan", "tilt", "verge_left", "verge_right"};
  for (int j = 0; j < 4; ++j) {
    pnh.param(std::string("head/joint_name_") + kJoint[j], o.joint_names[j], o.joint_names[j]);
  }
  o.Validate();
  return o;
}

}  // namespace verge::ros
