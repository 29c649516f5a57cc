<?xml version="1.0"?>
<package format="3">
  <name>hand_ik</name>
  <version>0.1.0</version>
  <description>
    Real-time hand tracking from optical motion-capture markers: Aristidou and
    Lasenby's method, conformal geometric algebra for the palm and the finger
    planes and FABRIK for each finger, turning 8 markers into the joint states
    and tf frames of a URDF hand.
  </description>
  <maintainer email="dev@hand-ik.invalid">hand_ik developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>hand_ik_msgs</depend>
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_msgs</depend>
  <depend>tf2_eigen</depend>
  <depend>urdf</depend>
  <depend>rosbag</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>kdl_parser</depend>
  <depend>eigen</depend>
  <depend>orocos_kdl</depend>
  <depend>urdfdom</depend>
  <depend>tinyxml2</depend>
  <depend>yaml-cpp</depend>

  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>benchmark</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
