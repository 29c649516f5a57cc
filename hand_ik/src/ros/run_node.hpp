#pragma once
// The process wrapper the node executables share: --help, ros::init, the node built once
// (its constructor reads and checks every parameter) and spun; a start-up error is printed
// with the node's name and gives exit status 1.
#include <ros/ros.h>

#include <cstring>
#include <exception>

namespace hand_ik::node {

template <class Node>
int runNode(int argc, char** argv, const char* name, void (*print_help)()) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
      print_help();
      return 0;
    }
  }
  ros::init(argc, argv, name);
  // Held here so that a failed start-up does not shut ROS (and its logging) down with the
  // node's last handle before the error is printed.
  ros::NodeHandle nh, pnh("~");
  try {
    Node node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("%s: cannot start: %s", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace hand_ik::node
