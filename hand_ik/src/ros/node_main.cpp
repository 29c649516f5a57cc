// rosrun hand_ik hand_ik_node: the HandIkNode class in its own process.
#include <cstdio>

#include "hand_ik/version.hpp"
#include "hand_ik_node.hpp"
#include "run_node.hpp"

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
      "            ~solver/*, ~constraints/*, ~continuity/*, ~input/*, ~labelling/*,\n"
      "            ~diagnostics/*;\n"
      "            see README.md and config/hand_ik.yaml.\n",
      hand_ik::version());
}

}  // namespace

int main(int argc, char** argv) {
  return hand_ik::node::runNode<hand_ik::node::HandIkNode>(argc, argv, "hand_ik", printHelp);
}
