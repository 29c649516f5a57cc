# Retargeting the human right hand onto the Shadow Dexterous Hand (hand E, right), with
# sr_description's link and joint names (rh_ prefix). The robot's URDF comes from the user's
# own sr_description (robot_description); hand_ik's tests run this mapping on a kinematic
# stand-in with the same names (test/data/retarget/shadow_hand_stand_in.urdf). Keys:
# docs/retargeting.md.
robot: shadow_hand
# The wrist joints (rh_WRJ1, rh_WRJ2) stay out: the human palm frame drives the robot palm.
root_link: rh_palm
# The palm frame in rh_palm (m): x towards the fingers (+z), z dorsal (+y: the fingers flex
# towards -y), y towards the thumb (+x): a right hand. Origin: on the middle finger's line
# (x = 0.011), in the plane of the extended fingertips (y = 0), and 0.081 m proximal of the
# middle knuckle (z = 0.099), so that palm length : finger length is the human's (0.087 : 0.103).
palm_frame:
  origin: [0.011, 0.0, 0.018]
  x_axis: [0.0, 0.0, 1.0]
  z_axis: [0.0, 1.0, 0.0]
# Robot finger (0.096 m from knuckle to tip) per human finger (0.103 m).
scale: 0.93
fingers:
  thumb:  {link: rh_thtip, weight: 1.0}
  index:  {link: rh_fftip, weight: 1.0, middle: {link: rh_ffmiddle, keypoint: pip, weight: 0.5}}
  middle: {link: rh_mftip, weight: 1.0, middle: {link: rh_mfmiddle, keypoint: pip, weight: 0.5}}
  ring:   {link: rh_rftip, weight: 1.0, middle: {link: rh_rfmiddle, keypoint: pip, weight: 0.5}}
  little: {link: rh_lftip, weight: 1.0, middle: {link: rh_lfmiddle, keypoint: pip, weight: 0.5}}
pinch:
  fingers: [index, middle, ring, little]
  contact_distance: 0.02
  release_distance: 0.05
  robot_distance: 0.0
  weight: 10.0
solver:
  continuity: 0.1
  max_iterations: 20
# The hand's under-actuated distal joints: one tendon drives J1 and J2 of each finger; the
# linear coupling J1 = J2 is the usual kinematic approximation (sr_description states them
# as two joints).
couplings:
  - {joint: rh_FFJ1, master: rh_FFJ2, multiplier: 1.0}
  - {joint: rh_MFJ1, master: rh_MFJ2, multiplier: 1.0}
  - {joint: rh_RFJ1, master: rh_RFJ2, multiplier: 1.0}
  - {joint: rh_LFJ1, master: rh_LFJ2, multiplier: 1.0}
