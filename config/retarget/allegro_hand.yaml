# Retargeting the human right hand onto the Allegro hand (right, v4): four fully actuated
# fingers (thumb, index, middle, ring; joint_0.0 .. joint_15.0), allegro_hand_description's
# names. The robot's URDF comes from the user's description package (robot_description);
# hand_ik's tests run this mapping on a kinematic stand-in with the same names
# (test/data/retarget/allegro_hand_stand_in.urdf). The human little finger has no robot
# finger. Keys: docs/retargeting.md.
robot: allegro_hand
root_link: palm_link
# The palm frame in palm_link (m): x towards the fingers (+z), z dorsal (-x: the fingers flex
# towards +x), y towards the index and thumb (+y): a right hand. Origin: on the middle
# finger's line, in the plane of the extended fingertips (x = 0), 0.100 m proximal of the
# middle finger's flexion axis (z = 0.017), so that palm length : finger length is the
# human's (0.087 : 0.103).
palm_frame:
  origin: [0.0, 0.0, -0.083]
  x_axis: [0.0, 0.0, 1.0]
  z_axis: [-1.0, 0.0, 0.0]
# Robot finger (0.119 m from the flexion axis to the tip) per human finger (0.103 m).
scale: 1.16
fingers:
  thumb:  {link: link_15.0_tip, weight: 1.0}
  index:  {link: link_3.0_tip, weight: 1.0, middle: {link: link_2.0, keypoint: pip, weight: 0.5}}
  middle: {link: link_7.0_tip, weight: 1.0, middle: {link: link_6.0, keypoint: pip, weight: 0.5}}
  ring:   {link: link_11.0_tip, weight: 1.0, middle: {link: link_10.0, keypoint: pip, weight: 0.5}}
pinch:
  fingers: [index, middle, ring]
  contact_distance: 0.02
  release_distance: 0.05
  robot_distance: 0.0
  weight: 10.0
solver:
  continuity: 0.1
  max_iterations: 20
