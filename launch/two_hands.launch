<launch>
  <!-- Both hands from one stream of unlabelled markers (or of labelled ones with empty
       labels for the rest): a hand_ik node per hand in its own namespace (right/, left/),
       each finding its own hand by the palm triangle's calibrated sides and chirality, each
       publishing its links with its own frame prefix (right/hand_root, left/hand_root, ...).
       roslaunch hand_ik two_hands.launch markers:=/mocap/points input_type:=point_cloud rviz:=true -->
  <arg name="markers" default="/markers" doc="the one topic with both hands' markers"/>
  <arg name="input_type" default="point_cloud" doc="point_cloud, point_cloud2, hand_ik_msgs (empty labels, or relabel:=true) or visualization_msgs"/>
  <arg name="relabel" default="false" doc="labelled input through the labeller too (swaps repaired)"/>
  <arg name="layout" default="seed" doc="marker map config/markers_LAYOUT.yaml: seed or glove"/>
  <arg name="right_urdf" default="$(find hand_ik)/config/urdf/hand_right.urdf"/>
  <arg name="left_urdf" default="$(find hand_ik)/config/urdf/hand_left.urdf"/>
  <arg name="right_marker_map" default="$(find hand_ik)/config/markers_$(arg layout).yaml"/>
  <arg name="left_marker_map" default="$(find hand_ik)/config/markers_$(arg layout).yaml"/>
  <arg name="config" default="$(find hand_ik)/config/hand_ik.yaml" doc="node parameters (both nodes)"/>
  <arg name="units_scale" default="1.0" doc="1.0 for metres, 0.001 for millimetre data"/>
  <arg name="queue_size" default="4"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find hand_ik)/config/two_hands.rviz"/>

  <group ns="right">
    <param name="robot_description" textfile="$(arg right_urdf)"/>
    <node pkg="hand_ik" type="hand_ik_node" name="hand_ik" output="screen" required="true">
      <rosparam command="load" file="$(arg config)"/>
      <rosparam command="load" file="$(arg right_marker_map)"/>
      <param name="input_type" value="$(arg input_type)"/>
      <param name="input/relabel" value="$(arg relabel)"/>
      <param name="units_scale" value="$(arg units_scale)"/>
      <param name="queue_size" value="$(arg queue_size)"/>
      <param name="frame_prefix" value="right/"/>
      <param name="publish_tf" value="all"/>
      <remap from="markers" to="$(arg markers)"/>
    </node>
  </group>

  <group ns="left">
    <param name="robot_description" textfile="$(arg left_urdf)"/>
    <node pkg="hand_ik" type="hand_ik_node" name="hand_ik" output="screen" required="true">
      <rosparam command="load" file="$(arg config)"/>
      <rosparam command="load" file="$(arg left_marker_map)"/>
      <param name="input_type" value="$(arg input_type)"/>
      <param name="input/relabel" value="$(arg relabel)"/>
      <param name="units_scale" value="$(arg units_scale)"/>
      <param name="queue_size" value="$(arg queue_size)"/>
      <param name="frame_prefix" value="left/"/>
      <param name="publish_tf" value="all"/>
      <remap from="markers" to="$(arg markers)"/>
    </node>
  </group>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
</launch>
