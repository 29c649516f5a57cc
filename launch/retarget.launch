<launch>
  <!-- The human hand tracked by hand_ik and retargeted onto a robot hand by hand_ik_retarget.
       roslaunch hand_ik retarget.launch robot_urdf:=/path/to/mia_hand.urdf robot:=mia_hand
         [markers:=/mocap/markers] [nodelet:=true] [rviz:=true]
       nodelet:=true (default): one nodelet manager runs hand_ik/HandIkNodelet and
       hand_ik/RetargetNodelet; the pose passes by pointer, no serialisation.
       nodelet:=false: hand_ik_node, robot_state_publisher and hand_ik_retarget as nodes;
       the retargeter reads /joint_states and tf.
       The robot's URDF goes to /robot/robot_description, its joint states to
       /robot/joint_states (robot_state_publisher in /robot publishes its tf).
       frame_prefix (e.g. right/, for two hands): hand_ik's ~frame_prefix and
       hand_ik_retarget's ~human_tf_prefix, one argument for both. -->
  <arg name="robot" default="mia_hand" doc="mapping config/retarget/ROBOT.yaml: mia_hand, shadow_hand, allegro_hand"/>
  <arg name="mapping" default="$(find hand_ik)/config/retarget/$(arg robot).yaml"/>
  <arg name="robot_urdf" doc="the robot hand's URDF file (Mia: mia_hand_description/urdf/mia_hand.urdf)"/>
  <arg name="nodelet" default="true"/>
  <arg name="command_type" default="none" doc="none, float64_multi_array or joint_trajectory on /robot/command"/>
  <arg name="display_offset" default="[0.0, -0.15, 0.0]" doc="robot palm frame in hand_root (m), for display"/>
  <arg name="markers" default="/markers"/>
  <arg name="side" default="right"/>
  <arg name="urdf" default="$(find hand_ik)/config/urdf/hand_$(arg side).urdf" doc="human hand URDF"/>
  <arg name="layout" default="seed"/>
  <arg name="marker_map" default="$(find hand_ik)/config/markers_$(arg layout).yaml"/>
  <arg name="config" default="$(find hand_ik)/config/hand_ik.yaml"/>
  <arg name="units_scale" default="1.0"/>
  <arg name="frame_prefix" default="" doc="prefix of the human hand's tf frames, e.g. right/: hand_ik's ~frame_prefix and hand_ik_retarget's ~human_tf_prefix"/>
  <arg name="publish_tf" default="all" doc="hand_ik's tf: all, root (robot_state_publisher does the links) or none"/>
  <arg name="queue_size" default="4"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find hand_ik)/config/retarget.rviz"/>

  <param name="robot_description" textfile="$(arg urdf)"/>
  <param name="robot/robot_description" textfile="$(arg robot_urdf)"/>
  <!-- For rviz only: the same URDF with its colours lifted (the Mia's near-black materials
       vanish on rviz's dark background); kinematics read robot/robot_description. -->
  <param name="robot/robot_description_display"
         command="$(find hand_ik)/hand_ik_display_urdf $(arg robot_urdf)"/>

  <group if="$(arg nodelet)">
    <node pkg="nodelet" type="nodelet" name="hand_ik_manager" args="manager" output="screen" required="true"/>
    <node pkg="nodelet" type="nodelet" name="hand_ik" args="load hand_ik/HandIkNodelet hand_ik_manager"
          output="screen" required="true">
      <rosparam command="load" file="$(arg config)"/>
      <rosparam command="load" file="$(arg marker_map)"/>
      <param name="units_scale" value="$(arg units_scale)"/>
      <param name="publish_tf" value="$(arg publish_tf)"/>
      <param name="queue_size" value="$(arg queue_size)"/>
      <param name="frame_prefix" value="$(arg frame_prefix)"/>
      <remap from="markers" to="$(arg markers)"/>
    </node>
    <node pkg="nodelet" type="nodelet" name="hand_ik_retarget" ns="robot"
          args="load hand_ik/RetargetNodelet /hand_ik_manager" output="screen" required="true">
      <param name="mapping_file" value="$(arg mapping)"/>
      <param name="input" value="channel"/>
      <param name="hand_ik_node" value="/hand_ik"/>
      <param name="command_type" value="$(arg command_type)"/>
      <param name="human_tf_prefix" value="$(arg frame_prefix)"/>
      <rosparam param="display_offset" subst_value="true">$(arg display_offset)</rosparam>
    </node>
  </group>

  <group unless="$(arg nodelet)">
    <node pkg="hand_ik" type="hand_ik_node" name="hand_ik" output="screen" required="true">
      <rosparam command="load" file="$(arg config)"/>
      <rosparam command="load" file="$(arg marker_map)"/>
      <param name="units_scale" value="$(arg units_scale)"/>
      <param name="publish_tf" value="$(arg publish_tf)"/>
      <param name="queue_size" value="$(arg queue_size)"/>
      <param name="frame_prefix" value="$(arg frame_prefix)"/>
      <remap from="markers" to="$(arg markers)"/>
    </node>
    <node pkg="hand_ik" type="hand_ik_retarget" name="hand_ik_retarget" ns="robot" output="screen" required="true">
      <param name="mapping_file" value="$(arg mapping)"/>
      <param name="input" value="topics"/>
      <param name="command_type" value="$(arg command_type)"/>
      <param name="human_tf_prefix" value="$(arg frame_prefix)"/>
      <rosparam param="display_offset" subst_value="true">$(arg display_offset)</rosparam>
      <remap from="human_joint_states" to="/joint_states"/>
    </node>
  </group>

  <!-- ROS 1's robot_state_publisher prefixes with ~tf_prefix + "/" (right -> right/hand_root). -->
  <node if="$(eval publish_tf == 'root')" pkg="robot_state_publisher" type="robot_state_publisher"
        name="robot_state_publisher">
    <param name="tf_prefix" value="$(eval frame_prefix.rstrip('/'))"/>
  </node>
  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher" ns="robot"/>

  <!-- rviz on the config with the human hand's displays under frame_prefix (hand_ik_rviz). -->
  <node if="$(arg rviz)" pkg="hand_ik" type="hand_ik_rviz" name="rviz"
        args="$(arg rviz_config) --prefix=$(arg frame_prefix)"/>
</launch>
