// rosrun hand_ik hand_ik_node: the HandIkNode class in its own process.
#include <ros/ros.h>

#include <cstdio>
#include <cstring>

#include "hand_ik/version.hpp"
#include "hand_ik_node.hpp"

namespace {

void printHelp() {
  std::printf(
      "hand_ik_node %s: mocap markers -> joint states and tf of a URDF hand\n"
      "(Aristidou & Lasenby: CGA palm and finger planes, FABRIK fingers).\n\n"
      "Usage: rosrun hand_ik hand_ik_node [ROS remappings, e.g. markers:=/mocap/markers]\n"
      "       (normally: roslaunch hand_ik hand_ik.launch)\n\n"
      "Subscribes: markers (hand_ik_msgs/MarkerArray, or visualization_msgs/MarkerArray\n"
      "            with ~input_type:=visualization_msgs)\n"
      "Publishes:  joint_states, /tf, ~status (hand_ik_msgs/HandStatus), ~skeleton,\n"
      "            /diagnostics\n"
      "Parameters: robot_description (URDF), ~markers or ~marker_map_file (marker map),\n"
      "            ~units_scale, ~publish_tf (all|root|none), ~input_type, ~queue_size,\n"
      "            ~inline_callbacks, ~realtime_priority, ~cpu_affinity, ~publish_skeleton,\n"
      "            ~solver/*, ~constraints/*, ~input/*, ~diagnostics/*;\n"
      "            see README.md and config/hand_ik.yaml.\n",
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
  ros::init(argc, argv, "hand_ik");
  // Held here so that a failed start-up does not shut ROS (and its logging) down with the
  // node's last handle before the error is printed.
  ros::NodeHandle nh, pnh("~");
  try {
    hand_ik::node::HandIkNode node(nh, pnh);
    ros::spin();
  } catch (const hand_ik::node::ConfigError& e) {
    ROS_FATAL("hand_ik: cannot start: %s", e.what());
    return 1;
  } catch (const std::exception& e) {
    ROS_FATAL("hand_ik: cannot start: unexpected error: %s", e.what());
    return 1;
  }
  return 0;
}
