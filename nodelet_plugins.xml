<class_libraries>
  <library path="lib/libhand_ik_ros">
    <class name="hand_ik/HandIkNodelet" type="hand_ik::node::HandIkNodelet"
           base_class_type="nodelet::Nodelet">
      <description>
        The hand_ik tracker as a nodelet: mocap markers in, joint states, tf, status,
        diagnostics and an rviz skeleton out. Same parameters as hand_ik_node.
      </description>
    </class>
  </library>
  <library path="lib/libhand_ik_retarget_ros">
    <class name="hand_ik/RetargetNodelet" type="hand_ik::node::RetargetNodelet"
           base_class_type="nodelet::Nodelet">
      <description>
        hand_ik_retarget as a nodelet: beside hand_ik/HandIkNodelet in the same manager it
        takes the tracked pose by pointer; robot joint states, command, tf and diagnostics
        out. Same parameters as hand_ik_retarget.
      </description>
    </class>
  </library>
</class_libraries>
