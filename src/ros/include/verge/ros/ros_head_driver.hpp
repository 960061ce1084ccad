// A stereo head behind ROS 1 topics, as a measurement::HeadDriver:
//   joint states in   sensor_msgs/JointState  (joint_states_topic; encoder angles in radians,
//                     or encoder counts when encoder_counts is set: rad = counts * resolution)
//   joint commands out sensor_msgs/JointState (joint_command_topic; same units, positions only)
//   images in         two sensor_msgs/Image + sensor_msgs/CameraInfo streams (left, right),
//                     time-synchronised (message_filters, approximate time within sync_slop_s)
//   trigger out       std_msgs/Header on trigger_topic for software-triggered cameras (""
//                     for free-running cameras)
// Faults map onto the HeadStatus values the verging loop knows: a target outside the spec's
// range is kJointLimit (nothing sent); joints that do not reach the target within
// move_timeout_s (or no joint states at all) kTimeout; no synchronised pair newer than the
// end of the last motion within frame_timeout_s (stale or missing images) kNoFrame; joint
// states without the named joints, or images in an unsupported encoding, kFault.
// SeekHardStop is not available over these topics (kFault): calibrate the head offline.
// The driver's subscriptions run on their own callback queue and spinner thread, so the
// calls below may block inside a ROS callback of another queue (a service).
// Thread safety: one caller at a time (as every HeadDriver).
#pragma once

#include <array>
#include <memory>
#include <string>

#include "verge/measurement/head_driver.hpp"

namespace ros {
class NodeHandle;
}

namespace verge::ros {

struct RosHeadDriverOptions {
  std::string joint_states_topic = "head/joint_states";
  std::string joint_command_topic = "head/joint_command";
  std::string left_image_topic = "head/left/image_raw";
  std::string left_info_topic = "head/left/camera_info";
  std::string right_image_topic = "head/right/image_raw";
  std::string right_info_topic = "head/right/camera_info";
  std::string trigger_topic = "head/trigger";
  // Joint names in the JointState messages, in verge's order (pan, tilt, verge_left,
  // verge_right).
  std::array<std::string, 4> joint_names{"pan", "tilt", "verge_left", "verge_right"};
  bool encoder_counts = false;
  double move_timeout_s = 5.0;
  double frame_timeout_s = 2.0;
  double sync_slop_s = 0.005;
  double resend_period_s = 0.5;  // commands and triggers are re-sent while waiting
  double position_tolerance_counts = 1.5;
  void Validate() const;  // throws verge::Error naming the field
};

class RosHeadDriver : public measurement::HeadDriver {
 public:
  // Subscribes and advertises under `nh`. `spec`: the head's range, resolution and limits.
  RosHeadDriver(::ros::NodeHandle& nh, measurement::HeadSpec spec,
                RosHeadDriverOptions options = {});
  ~RosHeadDriver() override;

  const measurement::HeadSpec& spec() const override;
  measurement::HeadStatus MoveTo(const measurement::JointVector& target) override;
  measurement::JointVector ReadEncoders() const override;
  measurement::HeadStatus Grab(measurement::StereoFrame* frame) override;
  measurement::HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override;
  // Wall-clock seconds spent in MoveTo and Grab.
  double HeadTime() const override;
  // What the last call that did not return kOk found (for logs).
  std::string last_error() const;
  // Waits until joint states and the command subscriber are present (false on timeout).
  bool WaitForHead(double timeout_s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace verge::ros
