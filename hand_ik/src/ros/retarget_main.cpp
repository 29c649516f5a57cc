// rosrun hand_ik hand_ik_retarget: the RetargetNode class in its own process.
#include <cstdio>

#include "hand_ik/version.hpp"
#include "retarget_node.hpp"
#include "run_node.hpp"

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
  return hand_ik::node::runNode<hand_ik::node::RetargetNode>(argc, argv, "hand_ik_retarget",
                                                             printHelp);
}
