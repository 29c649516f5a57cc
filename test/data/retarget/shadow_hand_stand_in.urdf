<?xml version="1.0"?>
<!-- A KINEMATIC STAND-IN for the Shadow Dexterous Hand (hand E, right), written for hand_ik's
     tests: sr_description's link and joint names (rh_ prefix), its joint axes and limits as we
     know them, and approximate origins (hand-measured figures of the published drawings, a few
     mm off). Not Shadow's URDF: no meshes, no inertia, no exact geometry. Users retarget onto
     their own sr_description URDF with config/retarget/shadow_hand.yaml. -->
<robot name="shadow_hand_stand_in">
  <link name="rh_forearm"/>
  <link name="rh_wrist"/>
  <link name="rh_palm"/>
  <link name="rh_ffknuckle"/>
  <link name="rh_ffproximal"/>
  <link name="rh_ffmiddle"/>
  <link name="rh_ffdistal"/>
  <link name="rh_fftip"/>
  <link name="rh_mfknuckle"/>
  <link name="rh_mfproximal"/>
  <link name="rh_mfmiddle"/>
  <link name="rh_mfdistal"/>
  <link name="rh_mftip"/>
  <link name="rh_rfknuckle"/>
  <link name="rh_rfproximal"/>
  <link name="rh_rfmiddle"/>
  <link name="rh_rfdistal"/>
  <link name="rh_rftip"/>
  <link name="rh_lfmetacarpal"/>
  <link name="rh_lfknuckle"/>
  <link name="rh_lfproximal"/>
  <link name="rh_lfmiddle"/>
  <link name="rh_lfdistal"/>
  <link name="rh_lftip"/>
  <link name="rh_thbase"/>
  <link name="rh_thproximal"/>
  <link name="rh_thhub"/>
  <link name="rh_thmiddle"/>
  <link name="rh_thdistal"/>
  <link name="rh_thtip"/>
  <joint name="rh_WRJ2" type="revolute">
    <parent link="rh_forearm"/>
    <child link="rh_wrist"/>
    <origin xyz="0 -0.01 0.213" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.524" upper="0.175" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_WRJ1" type="revolute">
    <parent link="rh_wrist"/>
    <child link="rh_palm"/>
    <origin xyz="0 0 0.034" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.698" upper="0.489" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_FFJ4" type="revolute">
    <parent link="rh_palm"/>
    <child link="rh_ffknuckle"/>
    <origin xyz="0.033 0 0.095" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.349" upper="0.349" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_FFJ3" type="revolute">
    <parent link="rh_ffknuckle"/>
    <child link="rh_ffproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.262" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_FFJ2" type="revolute">
    <parent link="rh_ffproximal"/>
    <child link="rh_ffmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_FFJ1" type="revolute">
    <parent link="rh_ffmiddle"/>
    <child link="rh_ffdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_fftip" type="fixed">
    <parent link="rh_ffdistal"/>
    <child link="rh_fftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <joint name="rh_MFJ4" type="revolute">
    <parent link="rh_palm"/>
    <child link="rh_mfknuckle"/>
    <origin xyz="0.011 0 0.099" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.349" upper="0.349" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_MFJ3" type="revolute">
    <parent link="rh_mfknuckle"/>
    <child link="rh_mfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.262" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_MFJ2" type="revolute">
    <parent link="rh_mfproximal"/>
    <child link="rh_mfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_MFJ1" type="revolute">
    <parent link="rh_mfmiddle"/>
    <child link="rh_mfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_mftip" type="fixed">
    <parent link="rh_mfdistal"/>
    <child link="rh_mftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <joint name="rh_RFJ4" type="revolute">
    <parent link="rh_palm"/>
    <child link="rh_rfknuckle"/>
    <origin xyz="-0.011 0 0.095" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349" upper="0.349" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_RFJ3" type="revolute">
    <parent link="rh_rfknuckle"/>
    <child link="rh_rfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.262" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_RFJ2" type="revolute">
    <parent link="rh_rfproximal"/>
    <child link="rh_rfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_RFJ1" type="revolute">
    <parent link="rh_rfmiddle"/>
    <child link="rh_rfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_rftip" type="fixed">
    <parent link="rh_rfdistal"/>
    <child link="rh_rftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <joint name="rh_LFJ5" type="revolute">
    <parent link="rh_palm"/>
    <child link="rh_lfmetacarpal"/>
    <origin xyz="-0.033 0 0.02071" rpy="0 0 0"/>
    <axis xyz="0.573576 0 0.819152"/>
    <limit lower="0" upper="0.785" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_LFJ4" type="revolute">
    <parent link="rh_lfmetacarpal"/>
    <child link="rh_lfknuckle"/>
    <origin xyz="0 0 0.06579" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349" upper="0.349" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_LFJ3" type="revolute">
    <parent link="rh_lfknuckle"/>
    <child link="rh_lfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.262" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_LFJ2" type="revolute">
    <parent link="rh_lfproximal"/>
    <child link="rh_lfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_LFJ1" type="revolute">
    <parent link="rh_lfmiddle"/>
    <child link="rh_lfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_lftip" type="fixed">
    <parent link="rh_lfdistal"/>
    <child link="rh_lftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <joint name="rh_THJ5" type="revolute">
    <parent link="rh_palm"/>
    <child link="rh_thbase"/>
    <origin xyz="0.034 -0.0085 0.029" rpy="0 0.785398 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_THJ4" type="revolute">
    <parent link="rh_thbase"/>
    <child link="rh_thproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.222" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_THJ3" type="revolute">
    <parent link="rh_thproximal"/>
    <child link="rh_thhub"/>
    <origin xyz="0 0 0.038" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.209" upper="0.209" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_THJ2" type="revolute">
    <parent link="rh_thhub"/>
    <child link="rh_thmiddle"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.698" upper="0.698" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_THJ1" type="revolute">
    <parent link="rh_thmiddle"/>
    <child link="rh_thdistal"/>
    <origin xyz="0 0 0.032" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.262" upper="1.571" effort="2" velocity="2"/>
  </joint>
  <joint name="rh_thtip" type="fixed">
    <parent link="rh_thdistal"/>
    <child link="rh_thtip"/>
    <origin xyz="0 0 0.0275" rpy="0 0 0"/>
  </joint>
</robot>
