<launch>
  <!-- Live use beside a mocap driver: the hand_ik node, robot_state_publisher, optional rviz.
       roslaunch hand_ik hand_ik.launch markers:=/mocap/markers side:=right layout:=seed -->
  <arg name="markers" default="/markers" doc="hand_ik_msgs/MarkerArray topic of the mocap driver"/>
  <arg name="side" default="right" doc="right or left: which shipped URDF (config/urdf/hand_SIDE.urdf)"/>
  <arg name="urdf" default="$(find hand_ik)/config/urdf/hand_$(arg side).urdf" doc="hand URDF file"/>
  <arg name="layout" default="seed" doc="marker map config/markers_LAYOUT.yaml: seed or glove"/>
  <arg name="marker_map" default="$(find hand_ik)/config/markers_$(arg layout).yaml"/>
  <arg name="config" default="$(find hand_ik)/config/hand_ik.yaml" doc="node parameters"/>
  <arg name="units_scale" default="1.0" doc="1.0 for metres, 0.001 for millimetre data"/>
  <arg name="publish_tf" default="root" doc="root (robot_state_publisher does the links), all or none"/>
  <arg name="queue_size" default="4" doc="subscriber queue: small for live data (drop the oldest), large for bag replay"/>
  <arg name="cpu_affinity" default="" doc="CPUs of the node and of robot_state_publisher, e.g. 2 or 2-3: the driver's too (README, ~cpu_affinity); empty: any"/>
  <arg name="frame_prefix" default="" doc="prefix of every published link name, e.g. right/ (the node's ~frame_prefix; robot_state_publisher's tf_prefix without the trailing /)"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find hand_ik)/config/hand_ik.rviz"/>

  <param name="robot_description" textfile="$(arg urdf)"/>

  <node pkg="hand_ik" type="hand_ik_node" name="hand_ik" output="screen" required="true">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(arg marker_map)"/>
    <param name="units_scale" value="$(arg units_scale)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="queue_size" value="$(arg queue_size)"/>
    <param name="frame_prefix" value="$(arg frame_prefix)"/>
    <param name="cpu_affinity" type="str" value="$(arg cpu_affinity)" if="$(eval cpu_affinity != '')"/>
    <remap from="markers" to="$(arg markers)"/>
  </node>

  <!-- The consumer of joint_states on the node's CPUs too, when they are given
       (docs/benchmarks.md: the node and its driver pinned with the consumer free is worse). -->
  <!-- ROS 1's robot_state_publisher prefixes with ~tf_prefix + "/" (right -> right/hand_root). -->
  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"
        if="$(eval publish_tf == 'root' and cpu_affinity == '')">
    <param name="tf_prefix" value="$(eval frame_prefix.rstrip('/'))"/>
  </node>
  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"
        if="$(eval publish_tf == 'root' and cpu_affinity != '')"
        launch-prefix="taskset -c $(arg cpu_affinity)">
    <param name="tf_prefix" value="$(eval frame_prefix.rstrip('/'))"/>
  </node>

  <!-- rviz on the config with its hand displays under frame_prefix (hand_ik_rviz). -->
  <node if="$(arg rviz)" pkg="hand_ik" type="hand_ik_rviz" name="rviz"
        args="$(arg rviz_config) --prefix=$(arg frame_prefix)"/>
</launch>
