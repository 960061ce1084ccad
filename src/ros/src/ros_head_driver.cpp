#include "verge/ros/ros_head_driver.hpp"

#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/synchronizer.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Header.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "image_convert.hpp"
#include "verge/common/error.hpp"

namespace verge::ros {

using measurement::HeadStatus;
using measurement::JointVector;

void RosHeadDriverOptions::Validate() const {
  for (const std::string* t : {&joint_states_topic, &joint_command_topic, &left_image_topic,
                               &left_info_topic, &right_image_topic, &right_info_topic}) {
    if (t->empty()) throw Error("head driver: a topic name is empty");
  }
  for (const std::string& n : joint_names) {
    if (n.empty()) throw Error("head driver: a joint name is empty");
  }
  if (!(move_timeout_s > 0.0) || !(frame_timeout_s > 0.0) || !(resend_period_s > 0.0) ||
      !(sync_slop_s >= 0.0) || !(position_tolerance_counts > 0.0)) {
    throw Error("head driver: timeouts, slop and tolerance must be positive");
  }
}

namespace {
std::chrono::steady_clock::duration Seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(s));
}
using SyncPolicy =
    message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo,
                                                    sensor_msgs::Image, sensor_msgs::CameraInfo>;
}  // namespace

struct RosHeadDriver::Impl {
  measurement::HeadSpec spec;
  RosHeadDriverOptions options;
  ::ros::NodeHandle nh;  // on its own callback queue
  ::ros::CallbackQueue queue;
  std::unique_ptr<::ros::AsyncSpinner> spinner;
  ::ros::Publisher command_pub, trigger_pub;
  ::ros::Subscriber joint_sub;
  message_filters::Subscriber<sensor_msgs::Image> left_image_sub, right_image_sub;
  message_filters::Subscriber<sensor_msgs::CameraInfo> left_info_sub, right_info_sub;
  std::unique_ptr<message_filters::Synchronizer<SyncPolicy>> sync;

  mutable std::mutex mutex;
  std::condition_variable changed;
  bool has_joints = false;
  bool joints_fault = false;
  ::ros::Time joints_stamp;
  JointVector encoders = JointVector::Zero();
  bool has_pair = false;
  ::ros::Time pair_stamp;
  sensor_msgs::ImageConstPtr left, right;
  sensor_msgs::CameraInfoConstPtr left_info, right_info;
  ::ros::Time motion_end;  // frames must be newer than this
  double head_time_s = 0.0;
  std::string last_error;
  std::uint32_t trigger_seq = 0;

  Impl(::ros::NodeHandle& parent, measurement::HeadSpec s, RosHeadDriverOptions o)
      : spec(std::move(s)), options(std::move(o)), nh(parent) {
    nh.setCallbackQueue(&queue);
    command_pub = nh.advertise<sensor_msgs::JointState>(options.joint_command_topic, 10);
    if (!options.trigger_topic.empty()) {
      trigger_pub = nh.advertise<std_msgs::Header>(options.trigger_topic, 10);
    }
    joint_sub = nh.subscribe(options.joint_states_topic, 50, &Impl::OnJoints, this);
    left_image_sub.subscribe(nh, options.left_image_topic, 5);
    left_info_sub.subscribe(nh, options.left_info_topic, 5);
    right_image_sub.subscribe(nh, options.right_image_topic, 5);
    right_info_sub.subscribe(nh, options.right_info_topic, 5);
    SyncPolicy policy(10);
    policy.setMaxIntervalDuration(::ros::Duration(options.sync_slop_s));
    sync = std::make_unique<message_filters::Synchronizer<SyncPolicy>>(
        static_cast<const SyncPolicy&>(policy), left_image_sub, left_info_sub, right_image_sub,
        right_info_sub);
    sync->registerCallback(&Impl::OnPair, this);
    spinner = std::make_unique<::ros::AsyncSpinner>(1, &queue);
    spinner->start();
  }
  ~Impl() {
    spinner->stop();
    sync.reset();
  }

  void OnJoints(const sensor_msgs::JointState::ConstPtr& msg) {
    JointVector q = JointVector::Zero();
    bool complete = msg->position.size() == msg->name.size();
    for (int j = 0; j < 4 && complete; ++j) {
      bool found = false;
      for (size_t k = 0; k < msg->name.size(); ++k) {
        if (msg->name[k] == options.joint_names[j]) {
          q[j] =
              options.encoder_counts ? msg->position[k] * spec.resolution_rad[j] : msg->position[k];
          found = std::isfinite(q[j]);
          break;
        }
      }
      complete = found;
    }
    std::lock_guard<std::mutex> lock(mutex);
    joints_fault = !complete;
    if (complete) {
      has_joints = true;
      encoders = q;
      joints_stamp = msg->header.stamp.isZero() ? ::ros::Time::now() : msg->header.stamp;
    }
    changed.notify_all();
  }

  void OnPair(const sensor_msgs::ImageConstPtr& l, const sensor_msgs::CameraInfoConstPtr& li,
              const sensor_msgs::ImageConstPtr& r, const sensor_msgs::CameraInfoConstPtr& ri) {
    std::lock_guard<std::mutex> lock(mutex);
    has_pair = true;
    left = l;
    right = r;
    left_info = li;
    right_info = ri;
    pair_stamp = std::max(l->header.stamp, r->header.stamp);
    changed.notify_all();
  }

  void SendCommand(const JointVector& target) {
    sensor_msgs::JointState cmd;
    cmd.header.stamp = ::ros::Time::now();
    for (int j = 0; j < 4; ++j) {
      cmd.name.push_back(options.joint_names[j]);
      cmd.position.push_back(options.encoder_counts ? std::round(target[j] / spec.resolution_rad[j])
                                                    : target[j]);
    }
    command_pub.publish(cmd);
  }

  void SendTrigger() {
    if (options.trigger_topic.empty()) return;
    std_msgs::Header h;
    h.seq = ++trigger_seq;
    h.stamp = ::ros::Time::now();
    trigger_pub.publish(h);
  }
};

RosHeadDriver::RosHeadDriver(::ros::NodeHandle& nh, measurement::HeadSpec spec,
                             RosHeadDriverOptions options) {
  options.Validate();
  impl_ = std::make_unique<Impl>(nh, std::move(spec), std::move(options));
}

RosHeadDriver::~RosHeadDriver() = default;

const measurement::HeadSpec& RosHeadDriver::spec() const { return impl_->spec; }

bool RosHeadDriver::WaitForHead(double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + Seconds(timeout_s);
  while (std::chrono::steady_clock::now() < deadline && ::ros::ok()) {
    {
      std::lock_guard<std::mutex> lock(impl_->mutex);
      if (impl_->has_joints && impl_->command_pub.getNumSubscribers() > 0 &&
          (impl_->options.trigger_topic.empty() || impl_->trigger_pub.getNumSubscribers() > 0)) {
        return true;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

namespace {

// Sends with `send` at once and again every `resend` (the lock released while sending:
// a silent or slow peer misses nothing) and waits on `changed` until `done` (called with the
// lock held) is true or `deadline` passes. Both waits of the driver (joints reaching a
// target, a fresh stereo pair) are this loop.
template <class Send, class Done>
void ResendUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& changed,
                 std::chrono::steady_clock::time_point start,
                 std::chrono::steady_clock::time_point deadline,
                 std::chrono::steady_clock::duration resend, Send send, Done done) {
  auto next_send = start;
  while (::ros::ok()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return;
    if (now >= next_send) {
      lock.unlock();
      send();
      lock.lock();
      next_send = now + resend;
    }
    if (done()) return;
    changed.wait_until(lock, std::min(deadline, next_send));
  }
}

}  // namespace

HeadStatus RosHeadDriver::MoveTo(const JointVector& target) {
  Impl& d = *impl_;
  for (int j = 0; j < 4; ++j) {
    if (!std::isfinite(target[j]) || target[j] < d.spec.min_rad[j] ||
        target[j] > d.spec.max_rad[j]) {
      std::lock_guard<std::mutex> lock(d.mutex);
      d.last_error = "target of joint " + d.options.joint_names[j] + " outside its range";
      return HeadStatus::kJointLimit;
    }
  }
  JointVector rounded;
  for (int j = 0; j < 4; ++j) {
    rounded[j] = std::round(target[j] / d.spec.resolution_rad[j]) * d.spec.resolution_rad[j];
  }
  const auto start = std::chrono::steady_clock::now();
  const ::ros::Time sent = ::ros::Time::now();
  const auto deadline = start + Seconds(d.options.move_timeout_s);
  const auto resend = Seconds(d.options.resend_period_s);
  std::unique_lock<std::mutex> lock(d.mutex);
  HeadStatus status = HeadStatus::kTimeout;
  ResendUntil(
      lock, d.changed, start, deadline, resend, [&] { d.SendCommand(rounded); },
      [&] {
        if (d.joints_fault) {
          status = HeadStatus::kFault;
          d.last_error = "joint states without the joints " + d.options.joint_names[0] + ", ...";
          return true;
        }
        if (!d.has_joints || d.joints_stamp < sent) return false;
        for (int j = 0; j < 4; ++j) {
          if (std::abs(d.encoders[j] - rounded[j]) >
              d.options.position_tolerance_counts * d.spec.resolution_rad[j])
            return false;
        }
        status = HeadStatus::kOk;
        d.motion_end = d.joints_stamp;
        return true;
      });
  if (status == HeadStatus::kTimeout) d.last_error = "joints did not reach the target in time";
  d.head_time_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return status;
}

JointVector RosHeadDriver::ReadEncoders() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->encoders;
}

HeadStatus RosHeadDriver::Grab(measurement::StereoFrame* frame) {
  Impl& d = *impl_;
  if (frame == nullptr) return HeadStatus::kFault;
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + Seconds(d.options.frame_timeout_s);
  const auto resend = Seconds(d.options.resend_period_s);
  std::unique_lock<std::mutex> lock(d.mutex);
  // A frame must be exposed after the last motion ended and after this request.
  const ::ros::Time request = std::max(d.motion_end, ::ros::Time::now());
  HeadStatus status = HeadStatus::kNoFrame;
  d.last_error =
      "no synchronised stereo pair newer than the last motion in time (stale or "
      "missing images)";
  ResendUntil(
      lock, d.changed, start, deadline, resend, [&] { d.SendTrigger(); },
      [&] {
        if (!d.has_pair || d.pair_stamp < request) return false;
        {
          std::string why;
          if (!ImageToGrey(*d.left, &frame->left, &why) ||
              !ImageToGrey(*d.right, &frame->right, &why)) {
            status = HeadStatus::kFault;
            d.last_error = why;
          } else if (d.left_info->width != d.left->width || d.left_info->height != d.left->height ||
                     d.right_info->width != d.right->width ||
                     d.right_info->height != d.right->height) {
            status = HeadStatus::kFault;
            d.last_error = "camera_info size differs from the image size";
          } else {
            frame->timestamp_s = d.pair_stamp.toSec();
            frame->encoders = d.encoders;
            status = HeadStatus::kOk;
            d.last_error.clear();
          }
          return true;
        }
      });
  d.head_time_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return status;
}

HeadStatus RosHeadDriver::SeekHardStop(int, int, double*) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->last_error = "SeekHardStop is not available over ROS topics (calibrate offline)";
  return HeadStatus::kFault;
}

double RosHeadDriver::HeadTime() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->head_time_s;
}

std::string RosHeadDriver::last_error() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->last_error;
}

}  // namespace verge::ros
