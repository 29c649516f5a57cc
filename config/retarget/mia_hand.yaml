# Retargeting the human right hand onto the Prensilia Mia hand (right), URDF
# mia_hand_description/urdf/mia_hand.urdf (not shipped with hand_ik; BSD 3-Clause,
# Prensilia s.r.l.). Four actuated joints: j_index_fle, j_mrl_fle (ring and little are its
# <mimic> joints), j_thumb_opp, j_thumb_fle. Keys: docs/retargeting.md.
robot: mia_hand
root_link: palm
# The palm frame in `palm` (m): x towards the fingers (+y of `palm`), z dorsal (-z of `palm`:
# the fingers flex towards +z), so y points to the thumb (+x of `palm`): a right hand.
# Origin: in the plane of the extended fingertips (z = -0.015: the middle tip at j_mrl_fle = 0;
# the human hand_root lies in the plane of its extended tips and MCPs) and 0.064 m proximal of the middle
# MCP axis, so that palm length : finger length is the human's (0.087 : 0.103 m in
# config/urdf/hand_right.urdf; Mia's middle finger reaches 0.0755 m from its axis).
palm_frame:
  origin: [0.005, 0.050, -0.015]
  x_axis: [0.0, 1.0, 0.0]
  z_axis: [0.0, 0.0, -1.0]
# Robot length per human length: Mia's middle finger (0.0755 m) over the human's (0.103 m).
scale: 0.73
# Fingertip points: the centroid of each finger's tip cover mesh (index_tip.stl, ...) and
# of the thumb cover's distal 8 mm, in the link frames (computed from the STL files).
fingers:
  thumb:  {link: thumb_fle, offset: [0.0178, 0.0802, 0.0006], weight: 1.0}
  index:  {link: index_sensor, offset: [-0.0080, 0.0520, 0.0002], weight: 1.0}
  middle: {link: middle_sensor, offset: [-0.0163, 0.0489, 0.0001], weight: 1.0}
  ring:   {link: ring_fle, offset: [-0.0155, 0.0712, 0.0001], weight: 0.5}
  little: {link: little_fle, offset: [-0.0155, 0.0583, 0.0000], weight: 0.5}
pinch:
  fingers: [index, middle]
  contact_distance: 0.02
  release_distance: 0.05
  robot_distance: 0.0
  weight: 10.0
solver:
  continuity: 0.1
  max_iterations: 20
