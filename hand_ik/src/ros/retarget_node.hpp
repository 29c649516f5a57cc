#pragma once
// hand_ik_retarget: the tracked human hand onto a robot hand (hand_ik::retarget). A thin
// layer: it reads its parameters, builds the robot model and the retargeter, takes the human
// hand in, calls the core and publishes. The executable (retarget_main.cpp) and the nodelet
// (retarget_nodelet.cpp) both construct this one class.
//
// Input, `~input`:
//   channel  the hand_ik nodelet's pose by pointer (PoseChannel of `~hand_ik_node`), in the
//            same nodelet manager: no serialisation, solved in hand_ik's callback thread;
//   topics   `human_joint_states` (sensor_msgs/JointState, the trigger and the stamp) and tf:
//            hand_root and the human links of the joint centres, looked up at that stamp;
//   auto     (default) channel in a nodelet manager, topics as a node.
// Output: `joint_states` (every robot joint), optionally `command` (std_msgs/
// Float64MultiArray or trajectory_msgs/JointTrajectory of `~command_joints`), tf hand_root ->
// the robot's root link (the robot beside the human hand, for display), /diagnostics.

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <trajectory_msgs/JointTrajectory.h>

#include <array>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hand_ik/retarget/retargeter.hpp"
#include "pose_channel.hpp"

namespace hand_ik::node {

class RetargetNode {
 public:
  enum class Host { kOwnProcess, kNodeletManager };
  enum class Input { kChannel, kTopics };
  enum class Command { kNone, kFloat64MultiArray, kJointTrajectory };

  /// Throws ConfigError naming the bad parameter, or retarget::RetargetError naming the
  /// link, joint or mapping key.
  RetargetNode(ros::NodeHandle nh, ros::NodeHandle pnh, Host host = Host::kOwnProcess);
  ~RetargetNode();
  RetargetNode(const RetargetNode&) = delete;
  RetargetNode& operator=(const RetargetNode&) = delete;

  /// One human hand (the channel's callback; public for tests).
  void onPose(const std_msgs::Header& header, const hand::HandPose& pose);
  /// Topics input: one joint_states message of the human hand; keypoints from tf.
  void onHumanJointStates(const sensor_msgs::JointState& msg);

  [[nodiscard]] const retarget::RobotModel& robot() const noexcept { return *robot_; }
  [[nodiscard]] Input input() const noexcept { return input_; }

 private:
  void process(const std_msgs::Header& header, const retarget::HumanHand& human);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);

  ros::NodeHandle nh_, pnh_;
  std::unique_ptr<retarget::Mapping> mapping_;
  std::unique_ptr<retarget::RobotModel> robot_;
  std::unique_ptr<retarget::Retargeter> retargeter_;
  Input input_{Input::kTopics};
  Command command_{Command::kNone};
  std::vector<int> command_joints_;
  double trajectory_time_{0.05};
  bool publish_tf_{true};
  Eigen::Isometry3d display_{Eigen::Isometry3d::Identity()};  // hand_root -> robot root
  std::string hand_root_frame_{"hand_root"};
  std::string tf_prefix_;
  double tf_timeout_{0.05};  // s: how long a joint_states message waits for its tf
  std::array<std::array<std::string, 4>, retarget::kFingers> keypoint_frames_;

  std::mutex mutex_;
  ros::Publisher joint_pub_, command_pub_, tf_pub_;
  ros::Subscriber sub_;
  std::shared_ptr<PoseChannel> channel_;
  std::unique_ptr<PoseChannel::Subscription> channel_sub_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;

  sensor_msgs::JointState joint_msg_;
  std_msgs::Float64MultiArray array_msg_;
  trajectory_msgs::JointTrajectory trajectory_msg_;
  tf2_msgs::TFMessage tf_msg_;

  diagnostic_updater::Updater updater_;
  ros::Timer diag_timer_;
  struct Window {
    long frames = 0, holds = 0, tf_failures = 0;
    std::array<double, retarget::kFingers> error_sum{}, error_max{};
    double pinch_error_max = 0.0;
    long pinch_frames = 0;
    long saturated_frames = 0;
    std::uint32_t saturated_any = 0;
    double solve_sum = 0.0, solve_max = 0.0;
    int iterations_max = 0;
  } window_;
};

}  // namespace hand_ik::node
