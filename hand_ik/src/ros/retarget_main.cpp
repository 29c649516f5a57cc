// rosrun hand_ik hand_ik_retarget: the RetargetNode class in its own process.
#include <ros/ros.h>

#include <cstdio>
#include <cstring>

#include "hand_ik/version.hpp"
#include "retarget_node.hpp"

namespace {

void printHelp() {
  std::printf(
      "hand_ik_retarget %s: the tracked human hand -> joint positions of a robot hand\n"
      "(FABRIK on the robot's finger chains, then Gauss-Newton on fingertip vectors, pinch\n"
      "and continuity within the joint limits; docs/retargeting.md).\n\n"
      "Usage: rosrun hand_ik hand_ik_retarget _mapping_file:=config/retarget/mia_hand.yaml\n"
      "       (normally: roslaunch hand_ik retarget.launch)\n\n"
      "Subscribes: human_joint_states (sensor_msgs/JointState) + tf of the human hand\n"
      "            (as a nodelet beside hand_ik's: its pose in-process instead)\n"
      "Publishes:  joint_states (robot), command (~command_type), /tf (hand_root -> robot\n"
      "            root, for display), /diagnostics\n"
      "Parameters: ~mapping_file, robot_description (~robot_description_param), ~input,\n"
      "            ~hand_ik_node, ~human_tf_prefix, ~command_type, ~command_joints,\n"
      "            ~trajectory_time_from_start, ~publish_tf, ~display_offset, ~tf_timeout,\n"
      "            ~diagnostics_period; see README.md.\n",
      hand_ik::version());
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
      printHelp();
      return 0;
    }
  }
  ros::init(argc, argv, "hand_ik_retarget");
  ros::NodeHandle nh, pnh("~");
  try {
    hand_ik::node::RetargetNode node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("hand_ik_retarget: cannot start: %s", e.what());
    return 1;
  }
  return 0;
}
