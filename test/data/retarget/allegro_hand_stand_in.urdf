<?xml version="1.0"?>
<!-- A KINEMATIC STAND-IN for the Wonik Allegro hand (right, v4), written for hand_ik's tests:
     allegro_hand_description's link and joint names (joint_0.0 .. joint_15.0, link_3.0_tip
     ...), joint axes, limits and origins as we know them (approximate, not checked against the
     vendor's URDF). No meshes, no inertia. Users retarget onto their own Allegro URDF with
     config/retarget/allegro_hand.yaml. -->
<robot name="allegro_hand_stand_in">
  <link name="palm_link"/>
  <link name="link_0.0"/>
  <link name="link_1.0"/>
  <link name="link_2.0"/>
  <link name="link_3.0"/>
  <link name="link_3.0_tip"/>
  <link name="link_4.0"/>
  <link name="link_5.0"/>
  <link name="link_6.0"/>
  <link name="link_7.0"/>
  <link name="link_7.0_tip"/>
  <link name="link_8.0"/>
  <link name="link_9.0"/>
  <link name="link_10.0"/>
  <link name="link_11.0"/>
  <link name="link_11.0_tip"/>
  <link name="link_12.0"/>
  <link name="link_13.0"/>
  <link name="link_14.0"/>
  <link name="link_15.0"/>
  <link name="link_15.0_tip"/>
  <joint name="joint_0.0" type="revolute">
    <parent link="palm_link"/>
    <child link="link_0.0"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.0872665 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_1.0" type="revolute">
    <parent link="link_0.0"/>
    <child link="link_1.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_2.0" type="revolute">
    <parent link="link_1.0"/>
    <child link="link_2.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_3.0" type="revolute">
    <parent link="link_2.0"/>
    <child link="link_3.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_3.0_tip" type="fixed">
    <parent link="link_3.0"/>
    <child link="link_3.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="joint_4.0" type="revolute">
    <parent link="palm_link"/>
    <child link="link_4.0"/>
    <origin xyz="0 0.0 0.0007" rpy="0.0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_5.0" type="revolute">
    <parent link="link_4.0"/>
    <child link="link_5.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_6.0" type="revolute">
    <parent link="link_5.0"/>
    <child link="link_6.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_7.0" type="revolute">
    <parent link="link_6.0"/>
    <child link="link_7.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_7.0_tip" type="fixed">
    <parent link="link_7.0"/>
    <child link="link_7.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="joint_8.0" type="revolute">
    <parent link="palm_link"/>
    <child link="link_8.0"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.0872665 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_9.0" type="revolute">
    <parent link="link_8.0"/>
    <child link="link_9.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_10.0" type="revolute">
    <parent link="link_9.0"/>
    <child link="link_10.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_11.0" type="revolute">
    <parent link="link_10.0"/>
    <child link="link_11.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_11.0_tip" type="fixed">
    <parent link="link_11.0"/>
    <child link="link_11.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="joint_12.0" type="revolute">
    <parent link="palm_link"/>
    <child link="link_12.0"/>
    <origin xyz="-0.0182 0.019333 -0.045987" rpy="0 -1.65806 -1.5708"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.263" upper="1.396" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_13.0" type="revolute">
    <parent link="link_12.0"/>
    <child link="link_13.0"/>
    <origin xyz="-0.027 0.005 0.0399" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.105" upper="1.163" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_14.0" type="revolute">
    <parent link="link_13.0"/>
    <child link="link_14.0"/>
    <origin xyz="0 0 0.0177" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_15.0" type="revolute">
    <parent link="link_14.0"/>
    <child link="link_15.0"/>
    <origin xyz="0 0 0.0514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" effort="2" velocity="2"/>
  </joint>
  <joint name="joint_15.0_tip" type="fixed">
    <parent link="link_15.0"/>
    <child link="link_15.0_tip"/>
    <origin xyz="0 0 0.0423" rpy="0 0 0"/>
  </joint>
</robot>
