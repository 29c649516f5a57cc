# hand_ik_node parameters (loaded into the node's private namespace by the launch
# files). Units: metres, radians, seconds (REP-103). See README.md, "Parameters".

# Input positions are multiplied by this: 1.0 for metres, 0.001 for millimetres.
units_scale: 1.0
# Message type on `markers`: hand_ik_msgs or visualization_msgs.
input_type: hand_ik_msgs
# Run the tracker in roscpp's receiving thread (no hand-over to a spinner thread). Then
# frames arriving faster than they are solved wait in the socket and the sender's queue.
inline_callbacks: true
# 1..99: the thread that runs the callback is SCHED_FIFO at this priority (needs
# CAP_SYS_NICE, as root normally has, or an rtprio limit; otherwise one warning and normal
# scheduling). 0: off.
realtime_priority: 0
# CPUs the node runs on: [2], [2, 3] or "2-3" (taskset -c's form); [] or "": any. Best the
# CPU of the driver that publishes the markers (README, ~cpu_affinity). In the nodelet: the
# manager's threads that run the callback.
cpu_affinity: []
# Subscriber queue (with inline_callbacks: false): frames arriving faster than they are
# solved are dropped, oldest first.
queue_size: 4
# tf: all (every URDF link from the node), root (mocap -> hand_root only, with
# robot_state_publisher doing the rest) or none.
publish_tf: all
# visualization_msgs/MarkerArray of the solved joints, bones and input markers on ~skeleton.
publish_skeleton: true

# The tracker's parameters: the groups solver, constraints, continuity and input below are
# hand_ik::hand::TrackerParams' groups of the same names (docs/method.md, "Parameters"),
# checked once by TrackerParams::validate() at start-up; an error names the parameter as
# ~group/name with its rule, unit and value. The internal settings of the solver, the branch
# rules (the claw prior too), the finger planes' rate cap and the occlusion predictor are
# TrackerParams fields, not parameters (docs/method.md, "Internal settings"): the node warns
# about one set here and ignores it.

# The per-finger fit, and what a converged finger claims.
solver:
  converged_residual: 0.001 # m: CONVERGED only with the published tip this near its marker
  # true: every marker the map fixes to a finger bone besides the tip (the glove's *_middle)
  # is fitted with the tip (docs/method.md, "Bone markers"); false: they are ignored.
  bone_markers: true
  marker_noise: 0.0005         # m: a tip marker's position about its model point (noise, skin)
  bone_marker_noise: 0.005     # m: a bone marker's (*_middle) about its bone (noise, skin sliding, placement)

# Constraints beyond the seed (each can be switched on and off). All on: on the real
# Qualisys recording they cost no tip accuracy once the subject is calibrated with the
# finger roll and rest-posture fit (hand_ik_calibrate; docs/method.md). A model that is
# not calibrated to the subject can put the data outside the URDF's limits.
constraints:
  joint_limits: true           # URDF limits on every joint
  intradigital_coupling: true  # DIP = dip_pip_ratio * PIP when a finger is under-determined
  dip_pip_ratio: 0.6667
  coupling_spread: 0.3         # rad: with bone markers, the prior's spread of DIP - ratio * PIP
  thumb_ip_mcp_ratio: 0.5
  transdigital_limits: true    # abduction difference between neighbouring fingers
  min_adjacent_spread: -0.10   # rad
  max_adjacent_spread: 0.70    # rad
  self_collision: true         # no interpenetration of neighbouring fingers' capsules
  phalanx_radius: 0.0075       # m

# Continuity of the output.
continuity:
  max_joint_speed: 5.0         # m/s relative to the palm: a faster step is spread over frames
  palm_acceleration: 0.5       # m/s^2 at the finger roots: the palm pose filter's process noise (docs/method.md, "Palm filter"); 0: off
  prediction_time_constant: 0.05 # s: an occluded finger's tip rates relax with this time constant towards its seen neighbours' coupled rate (none seen: 0)

# Bad input.
input:
  max_marker_speed: 5.0        # m/s: a faster jump is an outlier (label swap)
  max_frame_gap: 0.5           # s: a larger gap, or time going backwards, resets the tracker
  reacquire_time_constant: 0.02 # s: a finger whose tip marker is back glides from its prediction to the solution with this time constant; <= 0: off
  relabel: false               # labelled input through the labeller too: swaps repaired (and reported)
  # workspace: {min: [-2.0, -2.0, 0.0], max: [2.0, 2.0, 2.5]}  # m, input frame: markers outside are occluded (absent: no bound)

# Labelling of unlabelled points (point_cloud, point_cloud2, empty labels) and ~input/relabel
# (docs/labelling.md).
labelling:
  gate_distance: 0.01          # m: largest error of a marker's constant-velocity prediction over a frame
  max_relative_speed: 2.0      # m/s: a finger marker relative to the palm, for one unseen for a while
  reach_tolerance: 0.015       # m: a finger marker's point at most this far from its reachable set
  palm_tolerance: 0.004        # m: the palm triangle's side lengths match the model's within this
  min_acquired_fraction: 0.7   # of the finger markers found, to acquire a hand
  max_acquisition_cost: 1.0    # per finger marker: the acquisition score's bound
  max_marker_speed: 10.0       # m/s: velocity estimates clamped to this

# /diagnostics: the expected input rate window.
diagnostics:
  min_rate: 50.0
  max_rate: 2000.0
